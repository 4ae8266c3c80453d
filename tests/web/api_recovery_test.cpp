// Recovery end to end through the REST API and the real binary: the daemon (SimHal at 8x
// robot time) runs the knee-swinging genome; POST /api/faults locks knee_l; the
// diagnosis shows in /api/faults, a recover run in /api/runs, and any deployment in
// /api/status a genome that covers more distance on the damaged model than the one that
// ran when the fault came; DELETE /api/faults/{id} and the intact-body genome returns.
#include <gtest/gtest.h>

#include <iostream>

#include "tests/web/api_test_util.hpp"

namespace {

using namespace api_test;

// The distance of `hash` on `condition`, from its archived evaluations (via the API).
std::optional<double> distance_on(int port, const std::string& hash, const std::string& condition) {
  const Reply r = get(port, "/api/genomes/" + hash);
  if (r.status != 200) return std::nullopt;
  for (const json& e : r.field("evaluations"))
    if (e["faults"] == condition) return e["distance_m"].get<double>();
  return std::nullopt;
}

TEST(ApiRecovery, LockedKneeInjectedDiagnosedRecoveredAndClearedThroughTheApi) {
  const fs::path dir = scratch("recovery");
  Daemon daemon(dir, test_config(dir, 8.0));
  const int port = daemon.wait_for_port();
  ASSERT_NE(port, 0) << daemon.log();
  const std::string token = daemon.token();
  ASSERT_TRUE(wait_for([&] { return get(port, "/api/status").as_json()["ticks"].get<int>() > 125 * 4; }, 60s))
      << daemon.log();
  const json before = get(port, "/api/status").as_json();
  const std::string swinger = before["genome"]["hash"];
  ASSERT_EQ(before["condition"], "");

  const Reply injected = request(port, http::verb::post, "/api/faults", R"({"joint": "knee_l", "kind": "locked"})", token);
  ASSERT_EQ(injected.status, 201) << injected.body;
  const std::int64_t injection = injected.as_json()["id"];

  // the diagnosis: a detected knee_l:locked, active. It comes from frames: within robot
  // seconds of the daemon's own tick counter, however loaded the machine (its loop ticks
  // slower then), with the clock only as a backstop
  const auto ticks = [&] { return get(port, "/api/status").as_json()["ticks"].get<std::uint64_t>(); };
  json diagnosis;
  ASSERT_TRUE(test_support::wait_until_within(
      [&] {
        for (const json& f : get(port, "/api/faults").field("faults"))
          if (f["source"] == "detected" && f["target"] == "knee_l" && f["kind"] == "locked" && f["active"])
            diagnosis = f;
        return !diagnosis.is_null();
      },
      ticks, ticks() + 125 * 60, 180s))
      << "no diagnosis within 60 robot seconds\n" << daemon.log();
  EXPECT_GT(diagnosis["confidence"].get<double>(), 0.4);
  EXPECT_TRUE(diagnosis["evidence"].is_object());

  // a recover run for the diagnosed condition
  std::string condition;
  ASSERT_TRUE(wait_for([&] {
    // newest first: the latest recover run is the status's condition
    for (const json& r : get(port, "/api/runs").field("runs"))
      if (r["kind"] == "recover" && r["body_condition"].is_object()) {
        condition = r["body_condition"]["faults"];
        break;
      }
    return !condition.empty();
  }, 60s)) << daemon.log();
  EXPECT_NE(condition.find("knee_l:locked"), std::string::npos) << condition;
  EXPECT_EQ(get(port, "/api/status").as_json()["condition"], condition);

  // A deployment for the damaged body only if it serves that body better than the swinger
  // (RecoveryPolicy: no fall, then distance; the evolution child's work at the test's nice,
  // 30 s of it on a machine that may be loaded: it may find nothing farther in 2-s
  // evaluations, and then the swinger stays). Either way the recover run ends.
  json recovered;
  ASSERT_TRUE(wait_for([&] {
    const json s = get(port, "/api/status").as_json();
    if (s["condition"] == condition && s["genome"]["hash"] != swinger) recovered = s;
    return !recovered.is_null() || s["recovery"].is_null();
  }, 150s)) << daemon.log();
  if (!recovered.is_null()) {
    const std::string deployed = recovered["genome"]["hash"];
    const auto swinger_damaged = distance_on(port, swinger, condition);
    const auto deployed_damaged = distance_on(port, deployed, condition);
    ASSERT_TRUE(swinger_damaged && deployed_damaged);
    std::cerr << "on " << condition << ": swinger " << *swinger_damaged << " m, deployed " << deployed.substr(0, 12)
              << " " << *deployed_damaged << " m\n";
    EXPECT_GT(*deployed_damaged, *swinger_damaged);
    EXPECT_DOUBLE_EQ(recovered["genome"]["distance_m"].get<double>(), *deployed_damaged);
    EXPECT_NE(recovered["last_deployment"]["reason"].get<std::string>().find("fault"), std::string::npos);
  } else {
    std::cerr << "on " << condition << ": nothing farther than the swinger found; it stays\n";
  }

  // the repair: the injection cleared, the intact body's best genome back (the
  // supervisor evaluates the candidates on the intact body again: the top of its list)
  const Reply cleared = request(port, http::verb::delete_, "/api/faults/" + std::to_string(injection), "", token);
  ASSERT_EQ(cleared.status, 200) << cleared.body;
  json intact;
  ASSERT_TRUE(wait_for([&] {
    const json s = get(port, "/api/status").as_json();
    const json best = get(port, "/api/genomes?faults=&limit=1").as_json()["genomes"];
    if (s["condition"] == "" && s["recovery"].is_null() && !best.empty() && s["genome"]["hash"] == best[0]["hash"])
      intact = s;
    return !intact.is_null();
  }, 90s)) << daemon.log();
  EXPECT_EQ(intact["genome"]["condition"], "");
  for (const json& f : get(port, "/api/faults").field("faults"))
    if (f["target"] == "knee_l") {
      EXPECT_FALSE(f["active"].get<bool>()) << f.dump();
    }
  for (const json& r : get(port, "/api/runs").field("runs"))
    if (r["kind"] == "recover") {
      EXPECT_NE(r["status"], "running") << r.dump();
    }
  EXPECT_EQ(daemon.stop(), 0) << daemon.log();
}

}  // namespace
