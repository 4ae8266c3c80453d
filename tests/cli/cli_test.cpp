// The regait binary end to end: real child processes, real files.
#include <gtest/gtest.h>

#include <algorithm>
#include <csignal>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_test_util.hpp"
#include "tests/common/deadline.hpp"

namespace {

using namespace cli_test;

constexpr const char* kPaperExample =
    "8, 22, 3, 12,\n19, 11, 2, 16,\n15, 12, 3, 12,\n8, 3, 4, 19,\n12, 12, 4, 21,\n1, 6, 5, 12,\n"
    "20, 3, 1, 19,\n9, 12, 2, 21,\n23, 5, 3, 19,\n16, 9, 3, 14,\n13, 21, 5, 19,\n6, 13, 5, 14,\n"
    "16, 22, 3, 16,\n16, 3, 4, 18,\n8, 19, 2, 13,\n20, 5, 3, 20,\n13, 6, 1, 14,\n";

TEST(Cli, ShowPrintsThePapersListing) {
  const fs::path dir = scratch("show");
  std::ofstream(dir / "paper.genome") << kPaperExample;
  const Result r = regait("show " + (dir / "paper.genome").string());
  ASSERT_EQ(r.status, 0) << r.err;
  // The paper's listing, line for line; its third line prints '/' for the genome's op 3
  // (MUL), an erratum in the paper (docs/decisions.md): the genome decides.
  EXPECT_EQ(r.out,
            "Reg12 = Reg8 * Reg22;\nReg16 = Reg19 - Reg11;\nReg12 = Reg15 * Reg12;\nReg19 = Reg8 / Reg3;\n"
            "Reg21 = Reg12 / Reg12;\nReg12 = sin(Reg1);\nReg19 = Reg20 + Reg3;\nReg21 = Reg9 - Reg12;\n"
            "Reg19 = Reg23 * Reg5;\nReg14 = Reg16 * Reg9;\nReg19 = sin(Reg13);\nReg14 = sin(Reg6);\n"
            "Reg16 = Reg16 * Reg22;\nReg18 = Reg16 / Reg3;\nReg13 = Reg8 - Reg19;\nReg20 = Reg20 * Reg5;\n"
            "Reg14 = Reg13 + Reg6;\n");
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const char* command : {"evolve", "evolve-gait", "replay", "show", "archive"}) {
    const Result r = regait(std::string(command) + " --help");
    EXPECT_EQ(r.status, 0) << command;
    EXPECT_NE(r.out.find("usage: regait " + std::string(command)), std::string::npos) << r.out;
  }
  EXPECT_EQ(regait("--help").status, 0);
}

TEST(Cli, BadFlagsAndBadFilesExitTwoWithAMessage) {
  Result r = regait("evolve --no-such-flag");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown option --no-such-flag"), std::string::npos) << r.err;
  r = regait("replay /no/such.genome");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("/no/such.genome"), std::string::npos) << r.err;
  const fs::path dir = scratch("bad");
  std::ofstream(dir / "bad.genome") << "8, 22, 3, 12,\n8, 22, 9, 12,\n";
  r = regait("show " + (dir / "bad.genome").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("line 2"), std::string::npos) << r.err;
  r = regait("evolve --tournaments 3 --minutes 1");
  EXPECT_EQ(r.status, 2);
  r = regait("evolve --threads zero");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--threads"), std::string::npos) << r.err;
  std::ofstream(dir / "typo.json") << R"({"evaluation": {"tiks": 5}})";
  r = regait("evolve --config " + (dir / "typo.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("evaluation.tiks"), std::string::npos) << r.err;
  // a number no double holds is the file's invalid JSON, named (out_of_range 406, not parse_error)
  std::ofstream(dir / "huge.json") << R"({"evaluation": {"ticks": 1e999}})";
  r = regait("evolve --config " + (dir / "huge.json").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find((dir / "huge.json").string() + ": invalid JSON"), std::string::npos) << r.err;
  r = regait("frobnicate");
  EXPECT_EQ(r.status, 2);
}

TEST(Cli, ReplayPrintsTheOutcomeAsJson) {
  const fs::path dir = scratch("replay");
  std::ofstream(dir / "empty.genome") << "";
  const Result r = regait("replay " + (dir / "empty.genome").string() + " --ticks 300 --json --trajectory " +
                          (dir / "t.csv").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"fitness", "distance_m", "lateral_m", "heading_deg", "survived_ticks", "fell",
                          "steps", "slip_m"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["survived_ticks"], 300);
  EXPECT_EQ(j["fell"], false);
  const std::string csv = read(dir / "t.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 301);  // header + one row per tick
  EXPECT_EQ(csv.rfind("tick,time_s,torso_x", 0), 0u);
}

TEST(Cli, EvolveWritesItsFilesAndTheBestGenomeReplays) {
  const fs::path dir = scratch("evolve");
  const Result r = regait("evolve --config " + small_config(dir).string() + " --seed 3 --tournaments 20 --out " +
                          (dir / "run").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("tournament "), std::string::npos) << "a progress line";
  const std::string stats = read(dir / "run/stats.csv");
  EXPECT_EQ(stats.rfind("tournament,best_fitness,tournament_best_fitness,mean_length,best_distance_m,evaluations\n", 0), 0u);
  EXPECT_EQ(std::count(stats.begin(), stats.end(), '\n'), 21);
  const auto config = nlohmann::json::parse(read(dir / "run/config.json"));
  EXPECT_EQ(config["evolution"]["population_size"], 16);
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["tournaments"], 20);
  // For people: no JSON on stdout, one closing line naming the best genome by its hash
  // prefix (what `regait archive show` takes) and where it is
  EXPECT_EQ(r.out.find("{\"event\""), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  EXPECT_EQ(r.out.rfind("stopped by tournaments after 20 tournaments in ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("best genome " + summary["best"]["genome"].get<std::string>().substr(0, 12) + " "),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find((dir / "run/best.genome").string()), std::string::npos) << r.out;
  // The best genome replays (with the run's config.json) to the fitness evolution saw.
  const Result replay = regait("replay " + (dir / "run/best.genome").string() + " --json");
  ASSERT_EQ(replay.status, 0) << replay.err;
  EXPECT_EQ(nlohmann::json::parse(replay.out)["fitness"], summary["best"]["outcome"]["fitness"]);
}

// For programs (the daemon's recovery): one JSON event per line on stdout, a "best" at each
// new best (the last one the summary's best), "finished" with the summary last; nothing else.
TEST(Cli, EvolveWithJsonEventsPrintsOneEventPerLine) {
  const fs::path dir = scratch("evolve-json");
  const Result r = regait("evolve --json-events --quiet --config " + small_config(dir).string() +
                          " --seed 3 --tournaments 20 --no-archive --out " + (dir / "run").string());
  ASSERT_EQ(r.status, 0) << r.err;
  std::vector<nlohmann::json> events;
  std::istringstream lines(r.out);
  for (std::string line; std::getline(lines, line);) events.push_back(nlohmann::json::parse(line));
  ASSERT_GE(events.size(), 2u) << r.out;
  for (std::size_t i = 0; i + 1 < events.size(); ++i) {
    EXPECT_EQ(events[i]["event"], "best") << events[i].dump();
    EXPECT_EQ(events[i]["genome"].get<std::string>().size(), 64u);
    EXPECT_TRUE(events[i]["outcome"]["fitness"].is_number());
  }
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(events.back()["event"], "finished");
  EXPECT_EQ(events.back()["summary"], summary);
  EXPECT_EQ(events[events.size() - 2]["genome"], summary["best"]["genome"]);
  EXPECT_NE(regait("evolve --help").out.find("--json-events"), std::string::npos);
}

TEST(Cli, EvolveIsBitIdenticalForOneAndTwoThreads) {
  const fs::path dir = scratch("threads");
  const std::string common = "evolve --quiet --config " + small_config(dir).string() + " --seed 7 --tournaments 24";
  ASSERT_EQ(regait(common + " --threads 1 --out " + (dir / "one").string()).status, 0);
  ASSERT_EQ(regait(common + " --threads 2 --out " + (dir / "two").string()).status, 0);
  EXPECT_EQ(read(dir / "one/stats.csv"), read(dir / "two/stats.csv"));
  EXPECT_EQ(read(dir / "one/best.genome"), read(dir / "two/best.genome"));
  ASSERT_EQ(regait(common + " --seed 8 --threads 2 --out " + (dir / "other").string()).status, 0);
  EXPECT_NE(read(dir / "one/stats.csv"), read(dir / "other/stats.csv"));
}

// A run whose budget ends before its first generation keeps the start table as best.gait
// and as the run's best, which the archive must hold (it once ended "genome '...' is not
// archived", exit 2, when the README tour's 3-s run met a loaded machine).
TEST(Cli, EvolveGaitStoppedBeforeItsFirstGenerationArchivesTheStartTableAsItsBest) {
  const fs::path dir = scratch("evolve-gait-at-once");
  const std::string archive = (dir / "a.db").string();
  const Result r = regait("evolve-gait --minutes 0.0001 --ticks 250 --endurance-ticks 250 --quiet --out " +
                          (dir / "run").string() + " --archive " + archive);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["stopped_by"], "minutes");
  EXPECT_EQ(summary["generations"], 0);
  const Result show = regait("archive show " + summary["best"]["hash"].get<std::string>().substr(0, 12) + " --archive " + archive);
  EXPECT_EQ(show.status, 0) << show.err;
}

// The paper's section 2: the evolution strategy over gait tables, from the hand-made gait.
TEST(Cli, EvolveGaitWritesItsFilesArchivesTheTablesAndTheBestReplays) {
  const fs::path dir = scratch("evolve-gait");
  const std::string archive = (dir / "a.db").string();
  const std::string common = "evolve-gait --generations 16 --ticks 250 --endurance-ticks 500 --seed 2";
  const Result r = regait(common + " --out " + (dir / "run").string() + " --archive " + archive);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("generation "), std::string::npos) << "a progress line";
  EXPECT_NE(r.err.find("symmetric=yes"), std::string::npos) << "the hand-made gait is evolved as its first half";
  const std::string stats = read(dir / "run/stats.csv");
  EXPECT_EQ(stats.rfind("generation,best_fitness,generation_best_fitness,best_distance_m,mean_sigma,best_cycle_s,evaluations\n", 0), 0u);
  EXPECT_EQ(std::count(stats.begin(), stats.end(), '\n'), 17);
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["generations"], 16);
  EXPECT_EQ(summary["config"]["strategy"]["population_size"], 30);
  // the start table measured the same way is the baseline; best.gait walked the endurance test
  EXPECT_GT(summary["start"]["outcome"]["distance_m"].get<double>(), 0.0) << summary.dump();
  EXPECT_EQ(summary["best"]["endurance"]["fell"], false) << summary.dump();
  EXPECT_GE(summary["best"]["outcome"]["fitness"].get<double>(), summary["start"]["outcome"]["fitness"].get<double>());
  EXPECT_DOUBLE_EQ(summary["distance_ratio"].get<double>(), summary["best"]["outcome"]["distance_m"].get<double>() /
                                                                summary["start"]["outcome"]["distance_m"].get<double>());
  EXPECT_EQ(r.out.rfind("stopped by generations after 16 generations", 0), 0u) << r.out;
  // best.gait is a gait file that replays to what evolution measured
  const Result replay = regait("replay --gait " + (dir / "run/best.gait").string() + " --ticks 250 --json");
  ASSERT_EQ(replay.status, 0) << replay.err;
  EXPECT_EQ(nlohmann::json::parse(replay.out)["fitness"], summary["best"]["outcome"]["fitness"]);
  // archived as kind gait, ranked apart from the programs
  const Result best = regait("archive best --kind gait --json --archive " + archive);
  ASSERT_EQ(best.status, 0) << best.err;
  const auto ranked = nlohmann::json::parse(best.out);
  ASSERT_FALSE(ranked.empty());
  EXPECT_EQ(ranked[0]["hash"], summary["best"]["hash"]) << ranked.dump();
  EXPECT_EQ(ranked[0]["kind"], "gait");
  const Result programs = regait("archive best --json --archive " + archive);
  EXPECT_EQ(programs.out.find(summary["best"]["hash"].get<std::string>()), std::string::npos) << programs.out;
  const Result show = regait("archive show " + summary["best"]["hash"].get<std::string>().substr(0, 12) + " --archive " + archive);
  ASSERT_EQ(show.status, 0) << show.err;
  EXPECT_NE(show.out.find("kind     gait"), std::string::npos) << show.out;
  // the same seed, the same run, on one thread or two
  ASSERT_EQ(regait(common + " --quiet --no-archive --threads 1 --out " + (dir / "one").string()).status, 0);
  ASSERT_EQ(regait(common + " --quiet --no-archive --threads 2 --out " + (dir / "two").string()).status, 0);
  EXPECT_EQ(read(dir / "one/stats.csv"), read(dir / "two/stats.csv"));
  EXPECT_EQ(read(dir / "one/best.gait"), read(dir / "two/best.gait"));
  EXPECT_EQ(read(dir / "one/stats.csv"), stats);
}

TEST(Cli, EvolveGaitOnTheRobotTriesEachCandidateOnTheSimHalAndMeasuresItByOdometry) {
  const fs::path dir = scratch("evolve-gait-robot");
  const std::string archive = (dir / "a.db").string();
  const Result r = regait("evolve-gait --on robot --trials 8 --ticks 500 --endurance-ticks 750 --seed 3 --out " +
                          (dir / "run").string() + " --archive " + archive);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("event=robot.trial"), std::string::npos) << "a line per trial";
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["on"], "robot");
  EXPECT_EQ(summary["stopped_by"], "trials");
  EXPECT_GE(summary["evaluations"].get<int>(), 8);
  EXPECT_EQ(summary["config"]["strategy"]["batch_tournaments"], 1) << "one robot: one tournament at a time";
  EXPECT_EQ(summary["config"]["fitness"], "odometry");
  // every trial in trials.csv: the start table (4 s and 6 s), then the candidates
  const std::string trials = read(dir / "run/trials.csv");
  EXPECT_EQ(trials.rfind("trial,phase,walk_s,hash,distance_m,truth_distance_m,fell,", 0), 0u) << trials;
  const int rows = static_cast<int>(std::count(trials.begin(), trials.end(), '\n')) - 1;
  EXPECT_EQ(rows, summary["robot"]["trials"].get<int>());
  EXPECT_GE(rows, 2 + summary["evaluations"].get<int>());
  EXPECT_NE(trials.find("\n1,start,4,"), std::string::npos) << trials;
  EXPECT_NE(trials.find("\n2,start,6,"), std::string::npos) << trials;
  EXPECT_NE(trials.find(",evolution,4,"), std::string::npos) << trials;
  // the robot's own estimate against the SimHal's ground truth
  const double start_odometry = summary["start"]["outcome"]["distance_m"];
  const double start_truth = summary["start"]["truth_distance_m"];
  EXPECT_GT(start_truth, 0.1) << summary.dump();
  EXPECT_NEAR(start_odometry, start_truth, 0.2 * start_truth);
  ASSERT_TRUE(summary["robot"]["odometry"].contains("median_error")) << summary.dump();
  EXPECT_LT(summary["robot"]["odometry"]["median_error"].get<double>(), 0.2);
  EXPECT_NE(r.out.find("trials on the robot"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ground truth"), std::string::npos) << r.out;
  // archived as measured by the robot, apart from the simulator's evaluations
  const Result robot_best = regait("archive best --kind gait --json --sim-version robot-trials:sim --archive " + archive);
  ASSERT_EQ(robot_best.status, 0) << robot_best.err;
  EXPECT_FALSE(nlohmann::json::parse(robot_best.out).empty()) << robot_best.out;
  const Result sim_best = regait("archive best --kind gait --json --archive " + archive);
  ASSERT_EQ(sim_best.status, 0) << sim_best.err;
  EXPECT_TRUE(nlohmann::json::parse(sim_best.out).empty()) << sim_best.out;
  // the robot of the daemon's configuration: its hal section, here a SimHal of another body
  std::ofstream(dir / "daemon.json") << R"({"hal": {"sim_model": ")" REGAIT_SOURCE_DIR R"(/models/elvina-real.json"}})";
  const Result configured = regait("evolve-gait --on robot --trials 1 --ticks 250 --endurance-ticks 250 --no-archive "
                                   "--robot-config " + (dir / "daemon.json").string() + " --out " + (dir / "cfg").string());
  ASSERT_EQ(configured.status, 0) << configured.err;
  EXPECT_EQ(nlohmann::json::parse(read(dir / "cfg/summary.json"))["robot"]["model"], "elvina-real");
  // the robot is one: no threads; robot flags need the robot
  EXPECT_EQ(regait("evolve-gait --on robot --threads 2 --trials 1 --no-archive").status, 2);
  const Result sim_flag = regait("evolve-gait --trials 3 --no-archive");
  EXPECT_EQ(sim_flag.status, 2);
  EXPECT_NE(sim_flag.err.find("--trials is for --on robot"), std::string::npos) << sim_flag.err;
}

TEST(Cli, CtrlCDuringATrialOnTheRobotStopsItAtOnceAndKeepsEverything) {
  using namespace std::chrono_literals;
  // trials at real time: a walk takes its seconds; Ctrl-C must not wait for them
  const fs::path dir = scratch("evolve-gait-robot-sigint");
  test_support::ChildGuard child({{REGAIT_BINARY, "evolve-gait", "--on", "robot", "--time-scale", "1", "--ticks", "625",
                                   "--endurance-ticks", "125", "--trials", "30", "--no-archive", "--out",
                                   (dir / "run").string()},
                                  {},
                                  test_support::Output::null(),
                                  test_support::Output::file(dir / "err.log")});
  // the first walk of the evolution has begun when the start table's two are in trials.csv
  ASSERT_TRUE(test_support::wait_until([&] { return read(dir / "err.log").find("phase=start walk_s=1 ") != std::string::npos; },
                                       60s))
      << read(dir / "err.log");
  std::this_thread::sleep_for(2s);  // into the next trial: 1 s standing, a 5-s walk
  const auto signalled = std::chrono::steady_clock::now();
  child.signal(SIGINT);
  const auto status = child.wait(30s);
  ASSERT_TRUE(status) << "did not stop on SIGINT\n" << read(dir / "err.log");
  EXPECT_EQ(test_support::exit_code(*status), 0) << read(dir / "err.log");
  std::cout << "stopped " << std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count()
            << " s after SIGINT\n";
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["stopped_by"], "interrupted");
  EXPECT_EQ(summary["robot"]["trials"].get<int>(), 3) << "the start table's two and the one interrupted";
  const std::string trials = read(dir / "run/trials.csv");
  EXPECT_EQ(std::count(trials.begin(), trials.end(), '\n'), 1 + 2) << "the interrupted walk did not go on: " << trials;
  EXPECT_TRUE(fs::exists(dir / "run/stats.csv"));
}

TEST(Cli, EvolveOnTheRobotContinuesFromTheShippedWalkerMeasuredByOdometry) {
  // the paper's phase 2: a population of variants of the shipped walker, tried on a
  // SimHal of the perturbed stand-in for the real robot
  const fs::path dir = scratch("evolve-robot");
  const std::string archive = (dir / "a.db").string();
  const Result r = regait("evolve --on robot --trials 5 --population 8 --robot-model " REGAIT_SOURCE_DIR
                          "/models/elvina-real.json --out " + (dir / "run").string() + " --archive " + archive);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["on"], "robot");
  EXPECT_EQ(summary["stopped_by"], "trials");
  EXPECT_EQ(summary["robot"]["model"], "elvina-real");
  // the seed (models/genomes/start.genome) walked first, and the robot measured it
  const double start_odometry = summary["start"]["outcome"]["distance_m"];
  const double start_truth = summary["start"]["truth_distance_m"];
  EXPECT_GT(start_truth, 0.5) << summary.dump();
  EXPECT_NEAR(start_odometry, start_truth, 0.2 * start_truth);
  EXPECT_TRUE(fs::exists(dir / "run/best.genome"));
  const std::string trials = read(dir / "run/trials.csv");
  EXPECT_EQ(static_cast<int>(std::count(trials.begin(), trials.end(), '\n')) - 1, summary["robot"]["trials"].get<int>());
  EXPECT_NE(trials.find("\n1,start,20,"), std::string::npos) << trials;
  EXPECT_NE(r.out.find("trials on the robot"), std::string::npos) << r.out;
  const Result robot_best = regait("archive best --json --sim-version robot-trials:sim --archive " + archive);
  ASSERT_EQ(robot_best.status, 0) << robot_best.err;
  EXPECT_FALSE(nlohmann::json::parse(robot_best.out).empty()) << robot_best.out;
  EXPECT_EQ(regait("evolve --on robot --trials 3 --minutes 1 --no-archive").status, 2);
}

TEST(Cli, EvolveGaitRefusesWhatItCannotDoWithAClearMessage) {
  const Result moon = regait("evolve-gait --on moon --no-archive");
  EXPECT_EQ(moon.status, 2);
  EXPECT_NE(moon.err.find("expected sim or robot"), std::string::npos) << moon.err;
  const fs::path dir = scratch("evolve-gait-bad");
  std::ofstream(dir / "bad.gait") << "40: 1 2 3\n";
  const Result bad = regait("evolve-gait --no-archive --generations 1 --gait " + (dir / "bad.gait").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("bad.gait"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("line 1"), std::string::npos) << bad.err;
  EXPECT_EQ(regait("evolve-gait --generations 1 --minutes 1 --no-archive").status, 2);
}

}  // namespace
