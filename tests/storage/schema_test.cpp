#include "storage/schema.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "sqlite_raw.hpp"
#include "storage/archive.hpp"
#include "storage_test_util.hpp"

namespace regait::storage {
namespace {

using testing::RawDb;
using testing::error_of;
using testing::TempDir;
using Kind = StorageError::Kind;

TEST(Schema, NewFileGetsTheLatestSchemaInWalMode) {
  TempDir dir;
  const std::string path = dir.file("a.db");
  {
    Archive archive(path);
    EXPECT_EQ(archive.schema_version(), latest_schema_version());
  }
  RawDb db(path);
  EXPECT_EQ(db.integer("PRAGMA user_version"), latest_schema_version());
  EXPECT_EQ(db.integer("PRAGMA application_id"), kApplicationId);
  EXPECT_EQ(db.text("PRAGMA journal_mode"), "wal");
  for (const char* table : {"genomes", "body_conditions", "evaluations", "runs", "run_stats",
                            "deployments", "fault_events"}) {
    EXPECT_EQ(db.integer(std::string("SELECT count(*) FROM sqlite_schema WHERE type = 'table' AND name = '") +
                         table + "'"),
              1)
        << table;
  }
  EXPECT_EQ(db.integer("SELECT count(*) FROM sqlite_schema WHERE type = 'index' AND name LIKE 'evaluations_best_%'"), 2);
}

TEST(Schema, EmptyFileAndVersionZeroDatabaseAreMigrated) {
  TempDir dir;
  const std::string empty = dir.file("empty.db");
  std::ofstream(empty).close();  // 0 bytes: SQLite treats it as a new database
  EXPECT_EQ(Archive(empty).schema_version(), latest_schema_version());

  const std::string v0 = dir.file("v0.db");
  {
    RawDb db(v0);
    db.exec("CREATE TABLE scratch (x); DROP TABLE scratch;");  // a real file at user_version 0
  }
  EXPECT_EQ(Archive(v0).schema_version(), latest_schema_version());
}

TEST(Schema, ReopeningChangesNothing) {
  TempDir dir;
  const std::string path = dir.file("a.db");
  { Archive archive(path); }
  const auto before = RawDb(path).text("SELECT group_concat(sql, ';') FROM sqlite_schema");
  { Archive archive(path); }
  EXPECT_EQ(RawDb(path).text("SELECT group_concat(sql, ';') FROM sqlite_schema"), before);
}

TEST(Schema, NewerVersionIsRefusedNamingFileAndBothVersionsAndDataIsKept) {
  TempDir dir;
  const std::string path = dir.file("future.db");
  {
    Archive archive(path);
    archive.put_genome(testing::genome_of(1));
  }
  const int newer = latest_schema_version() + 1;
  RawDb(path).exec("PRAGMA user_version = " + std::to_string(newer));
  for (auto mode : {Archive::Mode::read_write, Archive::Mode::read_only}) {
    Archive::Options options;
    options.mode = mode;
    const StorageError e = error_of([&] { Archive archive(path, options); });
    EXPECT_EQ(e.kind(), Kind::newer_schema);
    const std::string message = e.what();
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("version " + std::to_string(newer)), std::string::npos) << message;
    EXPECT_NE(message.find(std::to_string(latest_schema_version())), std::string::npos) << message;
  }
  EXPECT_EQ(RawDb(path).integer("SELECT count(*) FROM genomes"), 1);
}

TEST(Schema, ForeignDatabasesAreRefused) {
  TempDir dir;
  const std::string tables = dir.file("other.db");
  RawDb(tables).exec("CREATE TABLE customers (name TEXT)");
  EXPECT_EQ(error_of([&] { Archive archive(tables); }).kind(), Kind::not_a_database);
  EXPECT_EQ(RawDb(tables).integer("SELECT count(*) FROM sqlite_schema"), 1);  // untouched

  const std::string foreign = dir.file("foreign.db");
  RawDb(foreign).exec("PRAGMA application_id = 1234");
  const StorageError e = error_of([&] { Archive archive(foreign); });
  EXPECT_EQ(e.kind(), Kind::not_a_database);
  EXPECT_NE(std::string(e.what()).find("another application"), std::string::npos);
}

TEST(Schema, ReadOnlyOpenOfAnOldVersionAsksForAMigration) {
  TempDir dir;
  const std::string path = dir.file("v0.db");
  RawDb(path).exec("CREATE TABLE scratch (x); DROP TABLE scratch;");
  Archive::Options options;
  options.mode = Archive::Mode::read_only;
  const StorageError e = error_of([&] { Archive archive(path, options); });
  EXPECT_EQ(e.kind(), Kind::old_schema);
  EXPECT_NE(std::string(e.what()).find("open it for writing"), std::string::npos);
}

// The migration runner itself, with steps of our own.
constexpr Migration kStepOne{1, "table a", "CREATE TABLE a (x INTEGER); INSERT INTO a VALUES (7);"};
constexpr Migration kStepTwo{2, "column y", "ALTER TABLE a ADD COLUMN y TEXT DEFAULT 'new';"};
constexpr Migration kBrokenTwo{2, "broken", "ALTER TABLE a ADD COLUMN z; SELECT * FROM missing;"};

detail::Connection connect(const std::string& path) {
  return detail::Connection(path, detail::OpenMode::read_write, "", std::chrono::milliseconds(1000),
                            std::chrono::milliseconds(5000));
}

TEST(Migrations, StepByStepFromEmptyAndFromAnOlderVersion) {
  TempDir dir;
  const std::string path = dir.file("m.db");
  {
    auto connection = connect(path);
    const Migration one[] = {kStepOne};
    const auto result = detail::migrate(connection, one);
    EXPECT_EQ(result.from_version, 0);
    EXPECT_EQ(result.to_version, 1);
  }
  {
    auto connection = connect(path);
    const Migration both[] = {kStepOne, kStepTwo};
    const auto result = detail::migrate(connection, both);
    EXPECT_EQ(result.from_version, 1);
    EXPECT_EQ(result.to_version, 2);
  }
  RawDb db(path);
  EXPECT_EQ(db.integer("PRAGMA user_version"), 2);
  EXPECT_EQ(db.text("SELECT x || y FROM a"), "7new");

  const std::string fresh = dir.file("fresh.db");
  auto connection = connect(fresh);
  const Migration both[] = {kStepOne, kStepTwo};
  const auto result = detail::migrate(connection, both);
  EXPECT_EQ(result.from_version, 0);
  EXPECT_EQ(result.to_version, 2);
}

// The archive's own step 2: an archive written before gait tables keeps its rows, all
// of them programs (kind lgp), and takes gait tables afterwards.
TEST(Migrations, AVersionOneArchiveKeepsItsGenomesAsProgramsAndTakesGaitTables) {
  TempDir dir;
  const std::string path = dir.file("v1.db");
  {
    auto connection = connect(path);
    const auto result = detail::migrate(connection, archive_migrations().first(1));
    ASSERT_EQ(result.to_version, 1);
    RawDb(path).exec("INSERT INTO genomes (hash, text, length) VALUES ('" + std::string(64, 'a') + "', '1, 2, 3, 14,', 1)");
  }
  Archive archive(path);
  EXPECT_EQ(archive.schema_version(), latest_schema_version());
  EXPECT_EQ(archive.genome(std::string(64, 'a')).kind, GenomeKind::lgp);
  GenomeRecord gait{std::string(64, 'b'), "40: 1 2 3 4 5 6 7 8 9 10 11 12\n", 1, std::nullopt, std::nullopt,
                    std::nullopt, GenomeKind::gait};
  archive.put_genome(gait);
  EXPECT_EQ(archive.genome(gait.hash).kind, GenomeKind::gait);
  RawDb db(path);
  EXPECT_EQ(db.text("SELECT group_concat(kind) FROM genomes ORDER BY id"), "lgp,gait");
  EXPECT_THROW(db.exec("UPDATE genomes SET kind = 'other'"), std::exception) << "the kind is CHECKed";
}

TEST(Migrations, AFailedStepIsUndoneAndLeavesThePreviousVersion) {
  TempDir dir;
  const std::string path = dir.file("m.db");
  auto connection = connect(path);
  const Migration steps[] = {kStepOne, kBrokenTwo};
  EXPECT_THROW(detail::migrate(connection, steps), StorageError);
  RawDb db(path);
  EXPECT_EQ(db.integer("PRAGMA user_version"), 1);
  EXPECT_EQ(db.integer("SELECT count(*) FROM pragma_table_info('a') WHERE name = 'z'"), 0);
  EXPECT_EQ(db.integer("SELECT x FROM a"), 7);
}

TEST(Migrations, BadNumberingIsAProgrammingError) {
  TempDir dir;
  auto connection = connect(dir.file("m.db"));
  const Migration skipped[] = {kStepTwo};
  EXPECT_THROW(detail::migrate(connection, skipped), std::invalid_argument);
}

}  // namespace
}  // namespace regait::storage
