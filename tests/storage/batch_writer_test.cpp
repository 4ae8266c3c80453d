#include "storage/batch_writer.hpp"

#include <gtest/gtest.h>

#include <csignal>
#include <optional>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "storage_test_util.hpp"
#include "tests/common/child_guard.hpp"

namespace regait::storage {
namespace {

using testing::genome_of;
using testing::hash_of;
using testing::numbers_of;
using Kind = StorageError::Kind;
using namespace std::chrono_literals;

template <typename Predicate>
bool eventually(Predicate&& predicate, std::chrono::milliseconds limit = 5000ms) {
  return test_support::wait_until(std::forward<Predicate>(predicate), limit, 2ms);
}

class BatchWriterTest : public ::testing::Test {
 protected:
  testing::TempDir dir;
  Archive archive{dir.file("archive.db")};
  std::int64_t condition = archive.ensure_body_condition("model", "elvina", "");
  std::int64_t run = archive.start_run({RunKind::evolve, "{}", condition, 1});
};

TEST_F(BatchWriterTest, WritesWhenMaxRowsAreQueued) {
  BatchWriter writer(archive, {10, 1h});
  for (int i = 0; i < 4; ++i) writer.add_evaluation(genome_of(i), condition, "sim", numbers_of(i));
  EXPECT_EQ(writer.queued_rows(), 8u);
  EXPECT_EQ(archive.counts().evaluations, 0);  // queued, not written
  writer.add_evaluation(genome_of(4), condition, "sim", numbers_of(4));  // the 10th row
  EXPECT_TRUE(eventually([&] { return writer.rows_written() == 10; }));
  EXPECT_EQ(archive.counts().evaluations, 5);
  EXPECT_EQ(writer.batches_written(), 1u);
}

TEST_F(BatchWriterTest, WritesAfterMaxDelayWithoutMoreRows) {
  BatchWriter writer(archive, {100000, 30ms});
  writer.add_stats(run, {0, 1.0, 1.0, 20.0, 0.1, 4});
  EXPECT_TRUE(eventually([&] { return archive.run_stats(run).size() == 1; }));
  writer.add_stats(run, {1, 2.0, 2.0, 20.0, 0.1, 8});  // the flusher wakes again
  EXPECT_TRUE(eventually([&] { return archive.run_stats(run).size() == 2; }));
}

TEST_F(BatchWriterTest, CloseWritesTheRestAndRefusesMore) {
  BatchWriter writer(archive, {100000, 1h});
  for (int i = 0; i < 100; ++i) {
    writer.add_evaluation(genome_of(i), condition, "sim", numbers_of(i));
    writer.add_stats(run, {i, double(i), double(i), 3.0, 0.0, 4 * i});
  }
  writer.add_genome(genome_of(1000));
  writer.close();
  writer.close();  // twice is harmless
  const ArchiveCounts counts = archive.counts();
  EXPECT_EQ(counts.genomes, 101);
  EXPECT_EQ(counts.evaluations, 100);
  EXPECT_EQ(counts.run_stats, 100);
  EXPECT_EQ(writer.rows_written(), 301u);
  EXPECT_EQ(writer.batches_written(), 1u);
  try {
    writer.add_genome(genome_of(1001));
    ADD_FAILURE();
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("closed"), std::string::npos);
  }
}

TEST_F(BatchWriterTest, DestructorWritesTheRest) {
  {
    BatchWriter writer(archive, {100000, 1h});
    writer.add_evaluation(genome_of(1), condition, "sim", numbers_of(1));
  }
  EXPECT_EQ(archive.counts().evaluations, 1);
}

TEST_F(BatchWriterTest, BadRowsAreRefusedAtOnceAndDoNotBlockGoodOnes) {
  BatchWriter writer(archive, {4, 1h});
  auto bad = genome_of(1);
  bad.length = 7;
  EXPECT_THROW(writer.add_genome(bad), StorageError);
  EXPECT_THROW(writer.add_evaluation(genome_of(1), 999, "sim", numbers_of(1)), StorageError);
  EXPECT_THROW(writer.add_evaluation(genome_of(1), condition, "", numbers_of(1)), StorageError);
  EXPECT_THROW(writer.add_stats(999, {0, 0, 0, 0, 0, 0}), StorageError);
  EXPECT_THROW(writer.add_stats(run, {-1, 0, 0, 0, 0, 0}), StorageError);
  EXPECT_EQ(writer.queued_rows(), 0u);
  writer.add_evaluation(genome_of(1), condition, "sim", numbers_of(1));
  writer.flush();
  EXPECT_EQ(archive.counts().evaluations, 1);
}

TEST_F(BatchWriterTest, ABatchTheArchiveRefusesIsDroppedAndReported) {
  archive.put_genome(genome_of(1));
  BatchWriter writer(archive, {100000, 1h});
  auto impostor = genome_of(2);
  impostor.hash = hash_of(1);  // same hash, other text: only the archive can tell
  writer.add_genome(impostor);
  try {
    writer.flush();
    ADD_FAILURE();
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), Kind::invalid_input);
    EXPECT_NE(std::string(e.what()).find("rows was dropped"), std::string::npos) << e.what();
  }
  EXPECT_EQ(writer.queued_rows(), 0u);
  writer.add_genome(genome_of(3));
  writer.close();
  EXPECT_EQ(archive.counts().genomes, 2);
}

TEST_F(BatchWriterTest, ManyProducersKeepEveryRow) {
  BatchWriter writer(archive, {16, 5ms});
  std::vector<std::thread> producers;
  for (int p = 0; p < 4; ++p) {
    producers.emplace_back([&, p] {
      for (int i = 0; i < 250; ++i) {
        writer.add_evaluation(genome_of(i, 3, static_cast<unsigned>(p + 1)), condition, "sim", numbers_of(i));
      }
    });
  }
  for (auto& producer : producers) producer.join();
  writer.close();
  EXPECT_EQ(archive.counts().evaluations, 1000);
  EXPECT_GT(writer.batches_written(), 1u);
}

TEST_F(BatchWriterTest, AForkChildIsRefusedAndItsDestructorDoesNotHang) {
  std::optional<BatchWriter> writer(std::in_place, archive, BatchWriter::Options{100000, 1h});
  writer->add_genome(genome_of(1));
  test_support::ChildGuard child([&] {
    ::alarm(5);  // a hang is a failure (SIGALRM), not a stuck test
    int code = 0;
    try {
      writer->add_genome(genome_of(2));
      code = 1;
    } catch (const StorageError& e) {
      if (e.kind() != Kind::forked) code = 2;
    }
    writer.reset();  // must neither write the parent's rows nor join a missing thread
    return code;
  });
  const auto status = child.wait(30s);
  ASSERT_TRUE(status) << "the child hangs";
  ASSERT_TRUE(WIFEXITED(*status)) << "child killed by signal " << WTERMSIG(*status);
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  EXPECT_EQ(archive.counts().genomes, 0);  // the child wrote nothing
  writer->close();
  EXPECT_EQ(archive.counts().genomes, 1);
}

TEST(BatchWriterOptions, ZeroRowsIsRefused) {
  testing::TempDir dir;
  Archive archive(dir.file("a.db"));
  EXPECT_THROW(BatchWriter(archive, {0, 1ms}), std::invalid_argument);
}

}  // namespace
}  // namespace regait::storage
