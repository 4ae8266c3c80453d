// regait over MPI ranks (docs/cluster.md), end to end through the binary under the real
// mpirun: the island model (`evolve --islands`) and the repertoire build over ranks.
// Built only when CMake found MPI. mpirun runs as a ChildGuard (tests/common): killing
// it takes its ranks down with it, and the ranks' own children die with them.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "storage/archive.hpp"
#include "tests/cli/cli_test_util.hpp"
#include "tests/common/child_guard.hpp"

namespace {

using namespace cli_test;
using namespace std::chrono_literals;
using json = nlohmann::json;

// mpirun with two ranks on this machine (however many cores it has), as root too.
std::string mpirun(int ranks = 2) {
  // no cross-memory attach between the ranks: containers often forbid the ptrace it needs
  std::string command = std::string(REGAIT_MPIEXEC) + " -np " + std::to_string(ranks) +
                        " --oversubscribe --mca btl_vader_single_copy_mechanism none";
  if (::geteuid() == 0) command += " --allow-run-as-root";
  return command + " " + REGAIT_BINARY + " ";
}

Result run_mpi(const std::string& args, std::chrono::seconds timeout = kCommandTimeout) {
  isolate_default_archive();
  const auto r = test_support::run_shell("exec " + mpirun() + args, timeout);
  return {r.status, r.out, r.err};
}

std::vector<std::string> words_of(const std::string& command) {
  std::vector<std::string> argv;
  std::istringstream words(command);
  for (std::string w; words >> w;) argv.push_back(w);
  return argv;
}

int lines(const fs::path& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

// The pid of the rank `rank` among mpirun's children (its environment says which).
std::optional<pid_t> rank_pid(pid_t mpirun_pid, int rank) {
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(entry.path() / "stat");
    std::string text((std::istreambuf_iterator<char>(stat)), {});
    const auto close = text.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(text.substr(close + 2));
    char state;
    pid_t parent = 0;
    rest >> state >> parent;
    if (parent != mpirun_pid) continue;
    std::ifstream environ(entry.path() / "environ");
    std::string env((std::istreambuf_iterator<char>(environ)), {});
    if (env.find(std::string("OMPI_COMM_WORLD_RANK=") + std::to_string(rank) + '\0') != std::string::npos)
      return static_cast<pid_t>(std::stoi(name));
  }
  return std::nullopt;
}

std::string integrity(const fs::path& db) {
  regait::storage::Archive::Options options;
  options.mode = regait::storage::Archive::Mode::read_only;
  return regait::storage::Archive(db.string(), options).check(true);
}

// A two-minute island run under mpirun, archiving in DIR/a.db, writing DIR/run.
test_support::Spawn long_island_run(const fs::path& dir) {
  return {words_of(mpirun() + "evolve --islands --config " + small_config(dir).string() +
                   " --minutes 2 --migration-interval 5 --threads 1 --archive " + (dir / "a.db").string() +
                   " --out " + (dir / "run").string()),
          {}, test_support::Output::pipe(), test_support::Output::pipe()};
}

// Rounds have reached rank 0: its merged stats.csv has more than 30 rows (at most 90 s).
bool rounds_reached(test_support::ChildGuard& job, const fs::path& dir) {
  return test_support::wait_until(
      [&] {
        job.try_reap();
        return fs::exists(dir / "run/stats.csv") && lines(dir / "run/stats.csv") > 30;
      },
      90s, 100ms);
}

TEST(Cluster, IslandOptionsNeedIslandsAndTheSimulator) {
  Result r = cli_test::regait("evolve --migrants 3 --tournaments 1 --no-archive");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--migration-interval and --migrants need --islands"), std::string::npos) << r.err;
  r = cli_test::regait("evolve --islands --on robot --trials 1 --no-archive");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--islands evolves in simulation"), std::string::npos) << r.err;
  r = cli_test::regait("evolve --help");
  EXPECT_NE(r.out.find("--migration-interval"), std::string::npos);
}

// Under mpirun, a plain evolve would be N copies of one run writing the same files.
TEST(Cluster, EvolveUnderMpirunWithoutIslandsIsRefused) {
  const fs::path dir = scratch("no-islands");
  const Result r = run_mpi("evolve --tournaments 4 --no-archive --out " + (dir / "run").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("started by mpirun with 2 ranks: give --islands"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "run"));
}

// Without mpirun, --islands is one island: the plain run, row for row.
TEST(Cluster, OneIslandIsThePlainRun) {
  const fs::path dir = scratch("one-island");
  const std::string common = "evolve --config " + small_config(dir).string() + " --tournaments 40 --no-archive --quiet ";
  Result r = cli_test::regait(common + "--threads 1 --out " + (dir / "plain").string());
  ASSERT_EQ(r.status, 0) << r.err;
  r = cli_test::regait(common + "--islands --threads 2 --out " + (dir / "island").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read(dir / "island/stats.csv"), read(dir / "plain/stats.csv"));
  EXPECT_EQ(read(dir / "island/island-0/stats.csv"), read(dir / "plain/stats.csv"));
  EXPECT_EQ(json::parse(read(dir / "island/summary.json"))["islands"]["ranks"], 1);
}

TEST(Cluster, TwoIslandsAreDeterministicMergedAndArchivedByRankZero) {
  const fs::path dir = scratch("two-islands");
  const auto run = [&](const std::string& name, const std::string& archive) {
    return run_mpi("evolve --islands --config " + small_config(dir).string() +
                   " --tournaments 101 --migration-interval 10 --migrants 3 --threads 1 --seed 7 " + archive +
                   " --out " + (dir / name).string());
  };
  Result r = run("a", "--archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("stopped by tournaments after 101 tournaments on 2 islands"), std::string::npos) << r.out;
  r = run("b", "--no-archive");
  ASSERT_EQ(r.status, 0) << r.err;
  // bit-identical: the same seed and rank count, twice (one with the archive, one without)
  EXPECT_EQ(read(dir / "a/stats.csv"), read(dir / "b/stats.csv"));
  EXPECT_EQ(read(dir / "a/best.genome"), read(dir / "b/best.genome"));
  EXPECT_EQ(read(dir / "a/island-1/stats.csv"), read(dir / "b/island-1/stats.csv"));
  // the merged series has the run's 101 tournaments; each island its 51 (ceil(101 / 2))
  EXPECT_EQ(lines(dir / "a/stats.csv"), 1 + 101);
  EXPECT_EQ(lines(dir / "a/island-0/stats.csv"), 1 + 51);
  EXPECT_EQ(lines(dir / "a/island-1/stats.csv"), 1 + 51);
  // the islands differ (their own seeds), and migration reaches island 1 from island 0
  EXPECT_NE(read(dir / "a/island-0/stats.csv"), read(dir / "a/island-1/stats.csv"));
  const json summary = json::parse(read(dir / "a/summary.json"));
  EXPECT_EQ(summary["islands"]["ranks"], 2);
  EXPECT_EQ(summary["islands"]["island_population"], 8);
  EXPECT_EQ(summary["tournaments"], 101);
  EXPECT_EQ(summary["stopped_by"], "tournaments");
  // the merged evaluations column sums the islands' own: the last row has nearly all of
  // the summary's (which also counts the tournaments of the islands' last batches that
  // fall beyond the run's 101)
  const auto last_evaluations = [](const fs::path& path) {
    std::ifstream in(path);
    std::string line, last;
    while (std::getline(in, line)) last = line;
    return std::stoi(last.substr(last.rfind(',') + 1));
  };
  const int merged = last_evaluations(dir / "a/stats.csv");
  EXPECT_GE(merged, last_evaluations(dir / "a/island-0/stats.csv") + 95) << merged;
  EXPECT_LE(merged, summary["evaluations"].get<int>());
  EXPECT_GE(merged + 16, summary["evaluations"].get<int>());

  // one writer: rank 0's run, finished, with the merged statistics and the best genome
  r = cli_test::regait("archive runs --json --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const json runs = json::parse(r.out);
  ASSERT_EQ(runs.size(), 1u) << r.out;
  EXPECT_EQ(runs[0]["status"], "finished");
  r = cli_test::regait("archive stats " + std::to_string(runs[0]["id"].get<int>()) + " --csv --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1 + 101) << r.out;
  r = cli_test::regait("archive show " + summary["best"]["genome"].get<std::string>() + " --archive " + (dir / "a.db").string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(integrity(dir / "a.db"), "ok");
}

TEST(Cluster, AKilledRankEndsTheJobWithAMessageAndTheArchiveStaysIntact) {
  const fs::path dir = scratch("killed-rank");
  isolate_default_archive();
  test_support::ChildGuard job(long_island_run(dir));
  ASSERT_TRUE(rounds_reached(job, dir)) << job.err();
  const auto victim = rank_pid(job.pid(), 1);
  ASSERT_TRUE(victim) << "no rank 1 among mpirun's children";
  ASSERT_EQ(::kill(*victim, SIGKILL), 0);
  const auto status = job.wait(60s);
  ASSERT_TRUE(status) << job.err();
  EXPECT_NE(test_support::exit_code(*status), 0);
  // mpirun says which rank died; rank 0 says it stopped with what it had
  EXPECT_NE(job.err().find("rank 1"), std::string::npos) << job.err();
  EXPECT_NE(job.err().find("signal 9"), std::string::npos) << job.err();
  EXPECT_EQ(integrity(dir / "a.db"), "ok");
  const Result r = cli_test::regait("archive runs --json --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  for (const json& run : json::parse(r.out)) EXPECT_NE(run["status"], "finished") << run.dump();
}

// SIGTERM to one rank alone (not through mpirun): the others would wait for it at the next
// round; the job ends instead, and rank 0's archive is intact.
TEST(Cluster, ASignalToOneRankAloneEndsTheJob) {
  const fs::path dir = scratch("one-rank-signal");
  isolate_default_archive();
  test_support::ChildGuard job(long_island_run(dir));
  ASSERT_TRUE(rounds_reached(job, dir)) << job.err();
  const auto rank1 = rank_pid(job.pid(), 1);
  ASSERT_TRUE(rank1);
  ASSERT_EQ(::kill(*rank1, SIGTERM), 0);
  const auto status = job.wait(60s);
  ASSERT_TRUE(status) << "the job hangs\n" << job.err();
  EXPECT_NE(test_support::exit_code(*status), 0);
  EXPECT_EQ(integrity(dir / "a.db"), "ok");
}

constexpr const char* kThree = "knee_l:limp\nankle_roll_r:weak@0.3\nhip_roll_l:offset@20\n";

std::string tiny_build(const fs::path& dir, const std::string& minutes) {
  std::ofstream(dir / "three.txt") << kThree;
  return "repertoire build --conditions " + (dir / "three.txt").string() + " --minutes-per-condition " + minutes +
         " --population 16 --threads 1 --archive " + (dir / "a.db").string() + " --out " + (dir / "runs").string();
}

TEST(Cluster, RepertoireBuildHandsConditionsToTheRanksAndRankZeroArchives) {
  const fs::path dir = scratch("rep-ranks");
  Result r = run_mpi(tiny_build(dir, "0.05"), 180s);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("3 conditions done (3 built now, 0 before)"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("event=repertoire.assign"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rank=1"), std::string::npos) << r.err;
  for (const char* k : {"1/3", "2/3", "3/3"})
    EXPECT_NE(r.err.find(std::string("repertoire ") + k + " "), std::string::npos) << k << r.err;
  r = cli_test::regait("repertoire list --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n') >= 3, true);
  int done = 0;
  for (auto at = r.out.find("yes (0.05 min)"); at != std::string::npos; at = r.out.find("yes (0.05 min)", at + 1)) ++done;
  EXPECT_EQ(done, 3) << r.out;
  EXPECT_EQ(integrity(dir / "a.db"), "ok");
  // done is done: the same command over ranks again builds nothing
  r = run_mpi(tiny_build(dir, "0.05"), 120s);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("3 of 3 conditions already done"), std::string::npos) << r.err;
}

TEST(Cluster, ARepertoireBuildWhoseRankDiesResumes) {
  const fs::path dir = scratch("rep-rank-dies");
  isolate_default_archive();
  {
    test_support::ChildGuard job(
        {words_of(mpirun() + tiny_build(dir, "0.25")), {}, test_support::Output::pipe(), test_support::Output::pipe()});
    // one condition done, the next ones under way on both ranks
    ASSERT_TRUE(test_support::wait_until(
        [&] {
          job.try_reap();
          return job.err().find("repertoire 1/3 ") != std::string::npos ||
                 job.err().find("repertoire 2/3 ") != std::string::npos;
        },
        150s, 100ms))
        << job.err();
    const auto victim = rank_pid(job.pid(), 1);
    ASSERT_TRUE(victim) << job.err();
    ASSERT_EQ(::kill(*victim, SIGKILL), 0);
    const auto status = job.wait(60s);
    ASSERT_TRUE(status) << job.err();
    EXPECT_NE(test_support::exit_code(*status), 0) << job.err();
  }
  EXPECT_EQ(integrity(dir / "a.db"), "ok");
  const Result r = run_mpi(tiny_build(dir, "0.25"), 180s);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("of 3 conditions already done"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("3 conditions done"), std::string::npos) << r.out;
}

}  // namespace
