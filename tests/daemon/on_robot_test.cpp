// Evolution continued on the robot by the daemon (recovery.on_robot, daemon/on_robot.hpp):
// the real binary on the SimHal, as fast as it goes. The loop lends its HAL, the running
// walker and variants of it walk trials measured by the robot's own odometry, the best
// goes on the robot if it walked farther, and the loop walks on; /api/status says so.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

#include "storage/archive.hpp"
#include "tests/daemon/daemon_process.hpp"
#include "tests/web/api_test_util.hpp"  // its HTTP client

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

fs::path write_config(const fs::path& dir, const std::string& on_robot) {
  const fs::path path = dir / "config.json";
  std::ofstream(path) << R"({"time_scale": 0, "realtime": false, "summary_interval_s": 1, "api": {"port": 0},
    "archive": ")" << (dir / "archive.db").string()
                      << R"(", "recovery": {"nice": )" << daemon_test::own_nice() << R"(, "work_dir": ")"
                      << (dir / "recovery").string() << R"(", "on_robot": )" << on_robot << "}}";
  return path;
}

TEST(OnRobotDaemon, TrialsBetweenWalksDeployWhatTheRobotMeasuredBest) {
  const fs::path dir = daemon_test::scratch_dir("on-robot");
  const fs::path config = write_config(dir, R"({"trials": 6, "after_s": 3, "walk_s": 5, "seed": 2})");
  daemon_test::DaemonProcess daemon(dir / "daemon.log", {"--config", config.string(), "--run-for", "90"});
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("event=on_robot.done"); }, 80s)) << daemon.log();
  const std::string log = daemon.log();
  // the session: the walker that runs walks first, then its variants, all measured by the robot
  EXPECT_NE(log.find("event=on_robot.session session=1 trials=6 running=c0a96a309712"), std::string::npos) << log;
  EXPECT_NE(log.find("event=on_robot.trial session=1 trial=1 genome=c0a96a309712"), std::string::npos) << log;
  EXPECT_GE(daemon_test::occurrences(log, "event=on_robot.trial "), 6) << log;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, std::regex("event=on_robot.done session=1 trials=([0-9]+) baseline_m=(\\S+) "
                                                   "best_m=(\\S+) best=(\\S+) deployed=(yes|no)")))
      << log;
  EXPECT_GE(std::stoi(m[1]), 6);
  const double baseline = std::stod(m[2]), best = std::stod(m[3]);
  EXPECT_GT(baseline, 0.1) << "the shipped walker walks its 5-s trial (0.2 m)";
  if (m[5] == "yes") {
    EXPECT_GT(best, baseline + 0.02);
    // the deployment follows the session's line: wait for it, do not read it from the same snapshot
    EXPECT_TRUE(daemon_test::wait_until(
        [&] { return daemon.log_has("reason=\"on the robot: walked farther in its trial\""); }, 10s))
        << daemon.log();
  }
  // the loop ticks on: summaries after the session, the loop running again
  const int summaries = daemon.count("event=summary ");
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.count("event=summary ") >= summaries + 2; }, 30s));
  // the daemon's own odometry saw the trials' frames too: it still agrees with the SimHal
  {
    const std::string now = daemon.log();
    const std::string last = now.substr(now.rfind("event=summary "));
    std::smatch d;
    ASSERT_TRUE(std::regex_search(last, d, std::regex("walked_m=(\\S+) estimated_m=(\\S+)"))) << last;
    const double walked = std::stod(d[1]), estimated = std::stod(d[2]);
    EXPECT_GT(walked, 1.0) << last;
    EXPECT_NEAR(estimated, walked, 0.2 * walked) << last;
  }
  ASSERT_TRUE(std::regex_search(log, m, std::regex("event=api\\.listening address=\\S+ port=([0-9]+)"))) << log;
  const auto status = api_test::request(std::stoi(m[1]), api_test::http::verb::get, "/api/status", "", "");
  ASSERT_EQ(status.status, 200) << status.body;
  nlohmann::json s = nlohmann::json::parse(status.body);
  // "done" once the deployment (archive rows, the HAL given back) is over: poll for it
  for (int i = 0; i < 100 && s["on_robot"]["state"] != "done"; ++i) {
    std::this_thread::sleep_for(100ms);
    s = nlohmann::json::parse(api_test::request(std::stoi(m[1]), api_test::http::verb::get, "/api/status", "", "").body);
  }
  EXPECT_EQ(s["on_robot"]["state"], "done") << s.dump();
  EXPECT_GE(s["on_robot"]["trials"].get<int>(), 6);
  EXPECT_EQ(s["on_robot"]["sessions"], 1);
  EXPECT_NE(s["state"], "trials");
  EXPECT_EQ(daemon.count("event=on_robot.failed"), 0) << daemon.log();
  // the trials are archived as the robot measured them, apart from the simulator's
  regait::storage::Archive::Options options;
  options.mode = regait::storage::Archive::Mode::read_only;
  const regait::storage::Archive archive((dir / "archive.db").string(), options);
  int on_robot = 0;
  for (const auto& e : archive.evaluations("c0a96a309712")) on_robot += e.sim_version == "robot-trials:sim" ? 1 : 0;
  EXPECT_GE(on_robot, 1);
}

TEST(OnRobotDaemon, ABadSettingIsRefusedWithItsField) {
  const fs::path dir = daemon_test::scratch_dir("on-robot-bad");
  const fs::path config = write_config(dir, R"({"trials": 4, "population": 3})");
  daemon_test::DaemonProcess daemon(dir / "daemon.log", {"--config", config.string(), "--run-for", "20"});
  const auto status = daemon.wait(60s);
  ASSERT_TRUE(status);
  EXPECT_EQ(test_support::exit_code(*status), 2);
  EXPECT_TRUE(daemon.log_has("recovery.on_robot.population")) << daemon.log();
}

}  // namespace
