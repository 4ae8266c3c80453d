// The archive's schema and its forward migrations (docs/archive.md documents every
// table and column). PRAGMA user_version is the schema version: 0 is an empty file,
// migration i takes an archive from version i to version i + 1.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "storage/connection.hpp"

namespace regait::storage {

// PRAGMA application_id of every archive ("rgai"), so `file` and we can tell an
// archive from another program's SQLite database.
inline constexpr std::int32_t kApplicationId = 0x72676169;

struct Migration {
  int to_version;           // user_version after this step
  std::string_view what;    // one line, for logs
  const char* sql;          // a script of statements, run with sqlite3_exec
};

// The archive's migrations, oldest first; the last one's to_version is the
// schema version this code writes.
std::span<const Migration> archive_migrations();
int latest_schema_version();

struct MigrationResult {
  int from_version = 0;
  int to_version = 0;
};

namespace detail {

// Brings the archive to the last version of `steps`, one BEGIN IMMEDIATE transaction
// per step (a failed step leaves the archive at the version before it). Refuses,
// with StorageError naming the file: a newer user_version than `steps` knows
// (newer_schema), another program's database (application_id set, or tables at
// version 0: not_a_database). Throws std::invalid_argument if `steps` is not
// numbered 1, 2, 3 ...
MigrationResult migrate(Connection& connection, std::span<const Migration> steps);

// For a read-only connection: the archive must already be at the last version of
// `steps` (old_schema or newer_schema otherwise). Returns that version.
int check_schema_for_reading(Connection& connection, std::span<const Migration> steps);

}  // namespace detail
}  // namespace regait::storage
