// Concurrency: writer processes record evolution runs through BatchWriters while this
// process queries the best genomes through its own Archive. No SQLITE_BUSY may escape
// (a writer exits 2 on any error, the reader would throw) and every snapshot the reader
// sees must be consistent and never go back in time.
#include <gtest/gtest.h>

#include <csignal>
#include <fstream>

#include "storage/archive.hpp"
#include "storage_test_util.hpp"
#include "tests/common/child_guard.hpp"

namespace regait::storage {
namespace {

using namespace std::chrono_literals;

constexpr long long kTournaments = 3000;

TEST(Concurrency, TwoWritersAndAReaderNeverSeeBusyOrTornSnapshots) {
  testing::TempDir dir;
  const std::string path = dir.file("shared.db");
  { Archive create(path); }  // so the writers race on writes, not on creating the schema
  const auto writer = [&](const char* rows) {
    return test_support::Spawn{{REGAIT_ARCHIVE_WRITER, "evolve", path, std::to_string(kTournaments), rows},
                               {},
                               test_support::Output::pipe(),
                               test_support::Output::pipe()};
  };
  test_support::ChildGuard first(writer("64")), second(writer("200"));
  ASSERT_EQ(first.read_line(30s).value_or("").rfind("run ", 0), 0u) << first.err();
  ASSERT_EQ(second.read_line(30s).value_or("").rfind("run ", 0), 0u) << second.err();

  Archive reader(path);
  EXPECT_EQ(reader.crashed_runs_marked(), 0);  // live writers' runs are left alone
  const std::int64_t condition = reader.find_body_condition("model", "")->id;
  // Both writers wait half way (their runs flushed, not ended) until the reader has seen
  // them so: a snapshot of runs being written, whatever the machine's load
  ASSERT_EQ(first.read_line(60s).value_or(""), "half") << first.err();
  ASSERT_EQ(second.read_line(60s).value_or(""), "half") << second.err();
  ArchiveCounts last = reader.counts();
  EXPECT_EQ(last.evaluations, 2 * (kTournaments / 2));
  EXPECT_EQ(last.run_stats, 2 * (kTournaments / 2));
  std::ofstream(path + ".go").put('\n');
  double last_best = -1.0;
  int snapshots = 0;
  // the writers take a few seconds (2 s on a loaded machine), minutes under ThreadSanitizer:
  // a bound for the loop, beyond the test's TIMEOUT in a plain build
  const auto deadline = test_support::Clock::now() + 300s;
  while (test_support::Clock::now() < deadline) {
    const ArchiveCounts now = reader.counts();
    // A genome and its evaluation are queued by one call, so land in one batch.
    EXPECT_EQ(now.genomes, now.evaluations);
    // Per run, the stats row of the last tournament may be in the next batch.
    EXPECT_GE(now.run_stats, now.evaluations - 2);
    EXPECT_LE(now.run_stats, now.evaluations);
    EXPECT_GE(now.evaluations, last.evaluations);
    EXPECT_GE(now.run_stats, last.run_stats);
    const auto best = reader.best({condition, RankBy::fitness, 5, std::nullopt});
    if (!best.empty()) {
      EXPECT_GE(best.front().evaluation.numbers.fitness, last_best);
      last_best = best.front().evaluation.numbers.fitness;
      for (std::size_t i = 1; i < best.size(); ++i) {
        EXPECT_GE(best[i - 1].evaluation.numbers.fitness, best[i].evaluation.numbers.fitness);
      }
    }
    last = now;
    ++snapshots;
    const bool first_running = first.running();
    const bool second_running = second.running();
    if (!first_running && !second_running) break;
  }
  for (test_support::ChildGuard* child : {&first, &second}) {
    const auto status = child->try_reap();
    ASSERT_TRUE(status) << "a writer still runs after 300 s";
    EXPECT_EQ(test_support::exit_code(*status), 0) << "a writer failed: status " << *status << "; " << child->err();
  }
  const auto runs = reader.runs();
  ASSERT_EQ(runs.size(), 2u);
  for (const auto& run : runs) {
    EXPECT_EQ(run.status, RunStatus::finished) << "run " << run.id << ": a writer failed";
    EXPECT_EQ(reader.run_stats(run.id).size(), static_cast<std::size_t>(kTournaments));
  }
  const ArchiveCounts end = reader.counts();
  EXPECT_EQ(end.evaluations, 2 * kTournaments);
  EXPECT_EQ(end.run_stats, 2 * kTournaments);
  EXPECT_GE(snapshots, 1);
  EXPECT_EQ(reader.check(), "ok");
}

}  // namespace
}  // namespace regait::storage
