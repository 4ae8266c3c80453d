// Bad files and bad conditions: each gives a StorageError naming the file and the
// cause, and nothing already stored is lost.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "full_disk_vfs.hpp"
#include "sqlite_raw.hpp"
#include "storage/archive.hpp"
#include "storage/batch_writer.hpp"
#include "storage_test_util.hpp"

namespace regait::storage {
namespace {

using testing::genome_of;
using testing::numbers_of;
using testing::error_of;
using testing::TempDir;
using Kind = StorageError::Kind;

std::string contents(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

void expect_names(const StorageError& e, const std::string& path, const std::string& cause) {
  const std::string message = e.what();
  EXPECT_NE(message.find("'" + path + "'"), std::string::npos) << message;
  EXPECT_NE(message.find(cause), std::string::npos) << message;
}

// An archive of `genomes` genomes, closed (so checkpointed into the database file).
void fill(const std::string& path, int genomes) {
  Archive archive(path);
  Batch batch;
  for (int i = 0; i < genomes; ++i) batch.genomes.push_back(genome_of(i, 20));
  archive.write_batch(batch);
}

TEST(BadInput, ATextFileIsNotADatabaseAndIsLeftAlone) {
  TempDir dir;
  const std::string path = dir.file("notes.db");
  const std::string text = "these are my notes, not a database\n" + std::string(5000, 'x');
  std::ofstream(path) << text;
  for (auto mode : {Archive::Mode::read_write, Archive::Mode::read_only}) {
    Archive::Options options;
    options.mode = mode;
    const StorageError e = error_of([&] { Archive archive(path, options); });
    EXPECT_EQ(e.kind(), Kind::not_a_database);
    expect_names(e, path, "not a SQLite database");
  }
  EXPECT_EQ(contents(path), text);
  EXPECT_FALSE(std::filesystem::exists(path + "-wal"));
}

TEST(BadInput, ADirectoryIsNotADatabase) {
  TempDir dir;
  const StorageError e = error_of([&] { Archive archive(dir.path()); });
  EXPECT_EQ(e.kind(), Kind::not_a_database);
  expect_names(e, dir.path(), "not a regular file");
}

TEST(BadInput, CorruptedPagesAreReportedAsCorruption) {
  TempDir dir;
  const std::string path = dir.file("corrupt.db");
  fill(path, 3000);
  const auto size = std::filesystem::file_size(path);
  ASSERT_GT(size, 20u * 4096);
  {
    // Garbage over every page but the first (header and schema): the tables' b-trees.
    const int fd = ::open(path.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    const std::string garbage(4096, '\x5a');
    for (off_t page = 1; static_cast<std::uintmax_t>(page * 4096) < size; ++page) {
      ASSERT_EQ(::pwrite(fd, garbage.data(), garbage.size(), page * 4096), 4096);
    }
    ::close(fd);
  }
  Archive::Options checked;
  checked.quick_check = true;
  const StorageError at_open = error_of([&] { Archive archive(path, checked); });
  EXPECT_EQ(at_open.kind(), Kind::corrupt);
  expect_names(at_open, path, "corrupted");

  // Without the check at open, the first query that reads a bad page says the same.
  const StorageError at_query = error_of([&] {
    Archive archive(path);
    archive.genome(testing::hash_of(5));
  });
  EXPECT_EQ(at_query.kind(), Kind::corrupt);
  expect_names(at_query, path, "corrupted");
}

TEST(BadInput, AnOverwrittenSchemaPageIsCorruption) {
  TempDir dir;
  const std::string path = dir.file("corrupt.db");
  fill(path, 10);
  {
    const int fd = ::open(path.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    const std::string garbage(3000, '\x7f');
    ASSERT_EQ(::pwrite(fd, garbage.data(), garbage.size(), 100), 3000);  // after the header
    ::close(fd);
  }
  const StorageError e = error_of([&] { Archive archive(path); });
  EXPECT_TRUE(e.kind() == Kind::corrupt || e.kind() == Kind::not_a_database) << e.what();
  expect_names(e, path, "corrupted");
}

TEST(BadInput, AReadOnlyFileIsRefusedForWritingAndReadableReadOnly) {
  TempDir dir;
  const std::string path = dir.file("ro.db");
  fill(path, 5);
  ASSERT_EQ(::chmod(path.c_str(), 0444), 0);
  Archive::Options read_only;
  read_only.mode = Archive::Mode::read_only;
  {
    Archive reader(path, read_only);
    EXPECT_EQ(reader.counts().genomes, 5);
    const StorageError e = error_of([&] { reader.put_genome(genome_of(99)); });
    EXPECT_EQ(e.kind(), Kind::read_only);
    expect_names(e, path, "read-only");
  }
  if (::geteuid() == 0) {
    GTEST_SKIP() << "running as root: chmod 0444 does not stop root writing, so the "
                    "EACCES path cannot be shown; the read-only open mode above was checked";
  }
  const StorageError e = error_of([&] { Archive archive(path); });
  EXPECT_EQ(e.kind(), Kind::read_only);
  expect_names(e, path, "read-only");
}

TEST(BadInput, AMissingFileIsNotCreatedByAReadOnlyOpen) {
  TempDir dir;
  const std::string path = dir.file("missing.db");
  Archive::Options read_only;
  read_only.mode = Archive::Mode::read_only;
  const StorageError e = error_of([&] { Archive archive(path, read_only); });
  EXPECT_EQ(e.kind(), Kind::cannot_open);
  expect_names(e, path, "no such file");
  EXPECT_FALSE(std::filesystem::exists(path));
}

class FullDisk : public ::testing::Test {
 protected:
  void SetUp() override { testing::FullDiskVfs::install(); }
  void TearDown() override { testing::FullDiskVfs::set_budget(-1); }
  TempDir dir;
  std::string path = dir.file("full.db");
  Archive::Options on_small_disk() {
    Archive::Options options;
    options.vfs = testing::FullDiskVfs::kName;
    return options;
  }
};

TEST_F(FullDisk, AFullDiskIsNamedAndEarlierCommitsSurvive) {
  {
    Archive archive(path, on_small_disk());
    const auto condition = archive.ensure_body_condition("model", "elvina", "");
    for (int i = 0; i < 50; ++i) {
      archive.put_genome(genome_of(i));
      archive.put_evaluation({genome_of(i).hash, condition, "sim", numbers_of(i)});
    }
    testing::FullDiskVfs::set_budget(8192);  // two pages left
    Batch big;
    for (int i = 1000; i < 3000; ++i) big.genomes.push_back(genome_of(i, 30));
    const StorageError e = error_of([&] { archive.write_batch(big); });
    EXPECT_EQ(e.kind(), Kind::disk_full);
    expect_names(e, path, "disk is full");
    EXPECT_NE(std::string(e.what()).find("rolled back"), std::string::npos);
    // The connection still answers, with the committed rows and none of the failed batch.
    EXPECT_EQ(archive.counts().genomes, 50);
    EXPECT_EQ(archive.counts().evaluations, 50);
    EXPECT_EQ(error_of([&] { archive.put_genome(genome_of(5000, 200)); }).kind(), Kind::disk_full);
  }
  testing::FullDiskVfs::set_budget(-1);
  Archive reopened(path);  // the default VFS: the "disk" has room again
  EXPECT_EQ(reopened.check(), "ok");
  EXPECT_EQ(reopened.counts().genomes, 50);
  EXPECT_EQ(reopened.best({1, RankBy::fitness, 1, std::nullopt}).front().evaluation.numbers.fitness, 49.0);
  reopened.put_genome(genome_of(5000, 200));
  EXPECT_EQ(reopened.counts().genomes, 51);
}

TEST_F(FullDisk, ABatchWriterKeepsItsRowsUntilThereIsRoom) {
  Archive archive(path, on_small_disk());
  const auto condition = archive.ensure_body_condition("model", "elvina", "");
  BatchWriter writer(archive, {100000, std::chrono::hours(1)});
  testing::FullDiskVfs::set_budget(0);
  for (int i = 0; i < 300; ++i) writer.add_evaluation(genome_of(i, 20), condition, "sim", numbers_of(i));
  const StorageError e = error_of([&] { writer.flush(); });
  EXPECT_EQ(e.kind(), Kind::disk_full);
  EXPECT_EQ(writer.queued_rows(), 600u);  // nothing dropped
  testing::FullDiskVfs::set_budget(-1);
  writer.close();
  EXPECT_EQ(archive.counts().evaluations, 300);
  EXPECT_EQ(archive.check(), "ok");
}

}  // namespace
}  // namespace regait::storage
