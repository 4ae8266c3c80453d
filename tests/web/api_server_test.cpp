// ApiServer in process over the real daemon pieces (SimHal, loop, detector, supervisor,
// archive; nothing started but the server): what reload() — the daemon's SIGHUP — takes
// at run time: a new token from the token file, new limits for new connections.
#include <gtest/gtest.h>

#include "daemon/api_facade.hpp"
#include "tests/daemon/walk_harness.hpp"
#include "tests/web/api_test_util.hpp"
#include "web/api_server.hpp"
#include "web/api_token.hpp"

namespace {

using namespace regait;
using namespace api_test;

TEST(ApiServer, ReloadTakesANewTokenAndNewLimits) {
  const fs::path dir = scratch("server");
  const auto model = daemon_test::elvina();
  storage::Archive archive((dir / "archive.db").string());
  auto backend = std::make_unique<hal::SimHal>(model);
  hal::SimHal* sim = backend.get();
  hal::HardwareComponent hardware(std::move(backend));
  daemon::Detector detector(model);
  daemon::LoopConfig loop_config;
  loop_config.realtime = false;
  evolution::JointUnits stand{};
  daemon::ControlLoop loop(hardware, &detector, loop_config, stand);
  daemon::RecoveryConfig recovery;
  recovery.work_dir = (dir / "recovery").string();
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, sim::EvaluationConfig{}, recovery);
  daemon::ApiFacade facade(model, supervisor, loop, sim, archive);

  web::ApiConfig config;
  config.port = 0;
  config.token_file = (dir / "api.token").string();
  web::ApiServer server(facade, config, true);
  server.start();
  const int port = server.endpoint().port();
  ASSERT_NE(port, 0);
  const std::string first = web::load_token(config.token_file, false);
  EXPECT_EQ(first.size(), 64u);

  // authorised: the id is unknown (404), not the caller (401)
  EXPECT_EQ(request(port, http::verb::delete_, "/api/faults/999", "", first).status, 404);
  std::ofstream(config.token_file) << "second-token-0123456789\n";
  EXPECT_EQ(request(port, http::verb::delete_, "/api/faults/999", "", "second-token-0123456789").status, 401)
      << "the old token holds until the reload";
  web::ApiConfig reloaded = config;
  reloaded.token_file = "";  // the one in use
  reloaded.body_limit_bytes = 16;
  server.reload(reloaded);
  EXPECT_EQ(request(port, http::verb::delete_, "/api/faults/999", "", first).status, 401);
  EXPECT_EQ(request(port, http::verb::delete_, "/api/faults/999", "", "second-token-0123456789").status, 404);
  EXPECT_EQ(request(port, http::verb::post, "/api/faults", R"({"joint": "knee_l", "kind": "limp"})",
                    "second-token-0123456789").status,
            413);

  // a token file that became unreadable is refused and the token in use stays
  fs::remove(config.token_file);
  EXPECT_THROW(server.reload(reloaded), web::TokenError);
  EXPECT_EQ(request(port, http::verb::delete_, "/api/faults/999", "", "second-token-0123456789").status, 404);
  // before the first frame
  EXPECT_EQ(get(port, "/api/frame").status, 503);
  server.stop();
}

}  // namespace
