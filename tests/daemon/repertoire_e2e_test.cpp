// The repertoire end to end, through the binary (issue 12): an archive holding a
// two-condition repertoire (a walker for a locked right hip roll and one for a locked left
// shoulder, with what the shipped walker does there: it falls on both), `regait daemon`
// running the shipped walker on the SimHal in real time; a fault injected, diagnosed, and
// the repertoire's genome on the robot from the frame after the diagnosis, before anything
// is simulated; and the robot walks on.
#include <gtest/gtest.h>

#include <iostream>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "daemon/repertoire.hpp"
#include "models/fault_set.hpp"
#include "models/faults.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"
#include "sim/sim_version.hpp"
#include "storage/archive.hpp"
#include "tests/daemon/daemon_process.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

// The line of `log` that has every one of `parts`, "" if none (the first such).
std::string line_with(const std::string& log, std::initializer_list<std::string> parts) {
  std::istringstream in(log);
  for (std::string line; std::getline(in, line);) {
    bool all = true;
    for (const std::string& p : parts) all = all && line.find(p) != std::string::npos;
    if (all) return line;
  }
  return "";
}
// key=value in a logfmt line, as a number (NaN if absent).
double value_of(const std::string& line, const std::string& key) {
  const auto at = line.find(" " + key + "=");
  if (at == std::string::npos) return std::nan("");
  return std::strtod(line.c_str() + at + key.size() + 2, nullptr);
}
// The summary lines: ticks, the loop's mode, the SimHal's walked distance (ground truth).
struct Summary {
  double ticks = 0, walked_m = 0;
  std::string mode;
};
std::vector<Summary> summaries(const std::string& log) {
  std::vector<Summary> out;
  std::istringstream in(log);
  for (std::string line; std::getline(in, line);) {
    if (line.find("event=summary ") == std::string::npos) continue;
    const auto mode = line.find(" mode=");
    out.push_back({value_of(line, "ticks"), value_of(line, "walked_m"),
                   mode == std::string::npos ? "" : line.substr(mode + 6, line.find(' ', mode + 6) - mode - 6)});
  }
  return out;
}

TEST(RepertoireDaemon, TheRepertoiresGenomeRunsFromTheFrameAfterTheDiagnosisAndWalks) {
  const fs::path dir = daemon_test::scratch_dir("repertoire-e2e");
  const auto model = daemon_test::elvina();
  const sim::EvaluationConfig evaluation = sim::run_preset("default").evaluation;
  const evolution::Genome walker = evolution::load_genome_file(REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  const evolution::Genome lame = evolution::load_genome_file(REGAIT_SOURCE_DIR "/tests/daemon/data/edge_walker.genome");
  const std::string hip = models::FaultSet::parse("hip_roll_r:locked@128").to_string();
  const std::string shoulder = models::FaultSet::parse("shoulder_l:locked@64").to_string();
  {
    // the repertoire, as `regait repertoire build` leaves it: evaluations on each condition
    storage::Archive archive((dir / "archive.db").string());
    for (const std::string& condition : {hip, shoulder}) {
      const auto body = std::make_shared<const models::RobotModel>(models::apply(*model, models::FaultSet::parse(condition)));
      const sim::SimEvaluator on_body(body, evaluation);
      for (const evolution::Genome* g : {&walker, &lame}) {
        const evolution::Outcome o = on_body.evaluate(*g);
        if (g == &lame) {
          ASSERT_TRUE(!o.fell && o.distance_m > 0.4) << condition << ": the repertoire's genome walks there";
        } else {
          ASSERT_TRUE(o.fell) << condition << ": the walker falls there";
        }
        storage::GenomeRecord record;
        record.hash = evolution::content_hash(*g);
        record.text = evolution::to_text(*g);
        record.length = static_cast<int>(g->size());
        archive.put_genome(record);
        const auto id = archive.ensure_body_condition(models::content_hash(*model), model->name, condition);
        archive.put_evaluation({record.hash, id, std::string(sim::sim_version()), daemon::to_numbers(o)});
      }
    }
  }
  // real time (the frame counts are the robot's), the shipped walker and evaluation
  const fs::path config = dir / "config.json";
  std::ofstream(config) << R"({"time_scale": 1, "realtime": false, "summary_interval_s": 1, "api": {"port": 0},)"
                        << R"("archive": ")" << (dir / "archive.db").string() << R"(", "genome": ")"
                        << REGAIT_SOURCE_DIR "/models/genomes/start.genome"
                        << R"(", "recovery": {"population": 32, "nice": )" << daemon_test::own_nice()
                        << R"(, "work_dir": ")" << (dir / "recovery").string() << R"("}})";
  daemon_test::DaemonProcess d(dir / "daemon.log", {"--config", config.string(), "--inject", "hip_roll_r:locked@128",
                                                    "--inject-after", "4", "--run-for", "40"});
  // the test's two conditions, and the shipped repertoire the daemon imports at start
  ASSERT_TRUE(d.wait_for_log("event=repertoire.loaded conditions=", 10, 60s)) << d.log();
  ASSERT_TRUE(d.wait_for_log("event=diagnosis fault=hip_roll_r:locked", 15, 60s)) << d.log();
  ASSERT_TRUE(d.wait_for_log("repertoire genome for " + hip, 2, 30s)) << d.log();
  const std::string log = d.log();
  const std::string diagnosis = line_with(log, {"event=diagnosis", "fault=hip_roll_r:locked"});
  const std::string deployment = line_with(log, {"event=deployment", "repertoire genome for " + hip});
  EXPECT_NE(line_with(log, {"event=recovery.repertoire", "nearest=" + hip, "decision=deploy"}), "") << log;
  const double frame = value_of(diagnosis, "frame"), first = value_of(deployment, "first_frame");
  ASSERT_FALSE(std::isnan(frame) || std::isnan(first)) << diagnosis << "\n" << deployment;
  // the repertoire's genome runs from the tick after the diagnosis (one later at most, for
  // a supervisor thread the scheduler kept waiting on a loaded machine)
  EXPECT_GE(first, frame + 1) << diagnosis << "\n" << deployment;
  EXPECT_LE(first, frame + 2) << diagnosis << "\n" << deployment;
  std::cerr << "diagnosed on frame " << frame << ", the repertoire's genome ran from frame " << first << "\n";
  // no simulation came first: the deployment is the first thing after the diagnosis
  ASSERT_TRUE(d.wait_for_log("event=recovery.start", 10, 30s)) << d.log();
  EXPECT_LT(d.log().find(deployment), d.log().find("event=recovery.start")) << d.log();

  // it walks: the robot's own check of the swap (12 s upright with it: a robot that fell
  // before the diagnosis is stood up first) saw it go forward, and so did the SimHal
  ASSERT_TRUE(d.wait_for_log("event=recovery.trial", 30, 90s)) << d.log();
  const std::string trial = line_with(d.log(), {"event=recovery.trial"});
  EXPECT_NE(trial.find("verdict=keep"), std::string::npos) << trial;
  EXPECT_GT(value_of(trial, "measured_m"), 0.15) << trial;
  const std::vector<Summary> s = summaries(d.log());
  ASSERT_GE(s.size(), 2u);
  const Summary& last = s.back();
  // the last 10 s of the robot's time (1250 ticks), not of the wall's: a loaded machine drops ticks
  std::size_t from = s.size() - 1;
  while (from > 0 && s[from].ticks > last.ticks - 1250) --from;
  ASSERT_LE(s[from].ticks, last.ticks - 1250) << d.log();
  const Summary& ten_before = s[from];
  for (std::size_t i = from; i < s.size(); ++i) EXPECT_EQ(s[i].mode, "running") << d.log();
  EXPECT_GT(last.walked_m - ten_before.walked_m, 0.12)
      << "the SimHal's torso over the last " << (last.ticks - ten_before.ticks) / 125.0 << " s\n" << d.log();
  d.signal(SIGTERM);
  ASSERT_TRUE(d.wait(30s));
}

}  // namespace
