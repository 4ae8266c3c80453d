// Crash safety: a real writer process is killed with SIGKILL at random moments; after
// each kill the archive must be intact, every transaction all-or-nothing, and the
// dead writer's run marked 'crashed' at the next open.
#include <gtest/gtest.h>

#include <csignal>
#include <random>
#include <set>

#include "sqlite_raw.hpp"
#include "storage/archive.hpp"
#include "storage_test_util.hpp"
#include "tests/common/child_guard.hpp"

namespace regait::storage {
namespace {

using namespace std::chrono_literals;

constexpr int kKills = 60;

// Triples per transaction are 1, 2, 3, 4, 1, ...: a committed prefix of transactions
// leaves one of these totals, and a partial transaction leaves another number.
std::set<long long> transaction_boundaries(long long up_to) {
  std::set<long long> totals{0};
  long long total = 0;
  for (int t = 0; total <= up_to; ++t) totals.insert(total += 1 + t % 4);
  return totals;
}

TEST(CrashSafety, SigkillAtRandomMomentsLosesNoIntegrityAndNoHalfTransaction) {
  testing::TempDir dir;
  const std::string path = dir.file("crash.db");
  std::mt19937 random(20260131);
  int marked_total = 0;
  int killed_while_writing = 0;
  for (int kill = 0; kill < kKills; ++kill) {
    // the guard kills the writer (an endless loop) if an ASSERT below returns first
    test_support::ChildGuard child({{REGAIT_ARCHIVE_WRITER, "crash", path}, {}, test_support::Output::pipe(),
                                    test_support::Output::pipe()});
    long long run = 0;
    // Most kills land while transactions are being written; every fifth at any moment
    // (while opening, migrating, starting the run).
    if (kill % 5 != 0) {
      const std::string line = child.read_line(30s).value_or("");
      ASSERT_EQ(line.rfind("run ", 0), 0u) << "child said '" << line << "'; stderr: " << child.err();
      run = std::stoll(line.substr(4));
      // then kill at a random moment of writing
      ASSERT_EQ(child.read_line(30s).value_or(""), "writing") << child.err();
    }
    ::usleep(std::uniform_int_distribution<int>(0, 25000)(random));
    const int status = child.kill();
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself: status " << status << "; stderr: " << child.err();

    Archive archive(path);  // the next open: recovers the WAL and marks the dead run
    marked_total += archive.crashed_runs_marked();
    ASSERT_EQ(archive.check(), "ok") << "after kill " << kill;
    if (run > 0) {
      EXPECT_EQ(archive.run(run).status, RunStatus::crashed) << "run " << run;
      EXPECT_GE(archive.crashed_runs_marked(), 1);
    }
    testing::RawDb db(path);
    EXPECT_EQ(db.integer("SELECT count(*) FROM runs WHERE status = 'running'"), 0);
    const long long runs = db.integer("SELECT count(*) FROM runs");
    for (long long r = 1; r <= runs; ++r) {
      const std::string id = std::to_string(r);
      const long long genomes = db.integer("SELECT count(*) FROM genomes WHERE origin_run = " + id);
      const long long evaluations = db.integer(
          "SELECT count(*) FROM evaluations e JOIN genomes g ON g.id = e.genome_id WHERE g.origin_run = " + id);
      const long long stats = db.integer("SELECT count(*) FROM run_stats WHERE run_id = " + id);
      // Every stats row i has its genome and evaluation with fitness i, and back.
      const long long unmatched = db.integer(
          "SELECT count(*) FROM run_stats s WHERE s.run_id = " + id +
          " AND NOT EXISTS (SELECT 1 FROM evaluations e JOIN genomes g ON g.id = e.genome_id "
          "WHERE g.origin_run = s.run_id AND e.fitness = s.tournament)");
      EXPECT_EQ(genomes, evaluations) << "run " << r;
      EXPECT_EQ(genomes, stats) << "run " << r;
      EXPECT_EQ(unmatched, 0) << "run " << r;
      EXPECT_EQ(transaction_boundaries(stats).count(stats), 1u)
          << "run " << r << ": " << stats << " triples is not a whole number of transactions";
      if (r == run && stats > 0) ++killed_while_writing;
    }
  }
  EXPECT_GE(marked_total, kKills * 4 / 5);
  EXPECT_EQ(killed_while_writing, kKills * 4 / 5);
}

}  // namespace
}  // namespace regait::storage
