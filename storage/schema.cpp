#include "storage/schema.hpp"

#include <array>
#include <stdexcept>
#include <string>

namespace regait::storage {
namespace {

using detail::Connection;

// Times are ISO 8601 UTC text with milliseconds ("2026-01-31T12:00:00.000Z"), so
// they read well in the sqlite3 shell and sort as text. Hashes are lowercase hex
// SHA-256 (64 characters).
constexpr const char* kVersion1 = R"sql(
CREATE TABLE genomes (
  id          INTEGER PRIMARY KEY,
  hash        TEXT NOT NULL UNIQUE
              CHECK (length(hash) = 64 AND hash NOT GLOB '*[^0-9a-f]*'),
  text        TEXT NOT NULL,
  length      INTEGER NOT NULL CHECK (length >= 0),
  parent1     TEXT CHECK (parent1 IS NULL OR
                          (length(parent1) = 64 AND parent1 NOT GLOB '*[^0-9a-f]*')),
  parent2     TEXT CHECK (parent2 IS NULL OR
                          (length(parent2) = 64 AND parent2 NOT GLOB '*[^0-9a-f]*')),
  origin_run  INTEGER REFERENCES runs(id) ON DELETE SET NULL,
  created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
              CHECK (julianday(created_at) IS NOT NULL)
);
CREATE INDEX genomes_by_origin_run ON genomes (origin_run) WHERE origin_run IS NOT NULL;

CREATE TABLE body_conditions (
  id          INTEGER PRIMARY KEY,
  model_hash  TEXT NOT NULL CHECK (length(model_hash) > 0),
  model_name  TEXT NOT NULL,
  faults      TEXT NOT NULL,
  UNIQUE (model_hash, faults)
);

CREATE TABLE evaluations (
  id                 INTEGER PRIMARY KEY,
  genome_id          INTEGER NOT NULL REFERENCES genomes(id) ON DELETE CASCADE,
  body_condition_id  INTEGER NOT NULL REFERENCES body_conditions(id) ON DELETE CASCADE,
  sim_version        TEXT NOT NULL CHECK (length(sim_version) > 0),
  fitness            REAL NOT NULL,
  distance_m         REAL NOT NULL,
  lateral_m          REAL NOT NULL,
  heading_deg        REAL NOT NULL,
  survived_ticks     INTEGER NOT NULL CHECK (survived_ticks >= 0),
  fell               INTEGER NOT NULL CHECK (fell IN (0, 1)),
  steps              INTEGER NOT NULL CHECK (steps >= 0),
  slip_m             REAL NOT NULL CHECK (slip_m >= 0),
  energy_j           REAL NOT NULL CHECK (energy_j >= 0),
  diverged           INTEGER NOT NULL CHECK (diverged IN (0, 1)),
  evaluated_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
                     CHECK (julianday(evaluated_at) IS NOT NULL),
  UNIQUE (genome_id, body_condition_id, sim_version)
);
-- "Best N for a body condition": an index walk of N entries per simulator version,
-- ties broken by genome id (the older genome first) without a sort.
CREATE INDEX evaluations_best_fitness
  ON evaluations (body_condition_id, sim_version, fitness DESC, genome_id);
CREATE INDEX evaluations_best_distance
  ON evaluations (body_condition_id, sim_version, distance_m DESC, genome_id);

CREATE TABLE runs (
  id                 INTEGER PRIMARY KEY,
  kind               TEXT NOT NULL CHECK (kind IN ('evolve', 'recover', 'online')),
  config             TEXT NOT NULL CHECK (json_valid(config)),
  body_condition_id  INTEGER REFERENCES body_conditions(id),
  seed               INTEGER NOT NULL,
  status             TEXT NOT NULL
                     CHECK (status IN ('running', 'finished', 'stopped', 'crashed')),
  started_at         TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
                     CHECK (julianday(started_at) IS NOT NULL),
  ended_at           TEXT CHECK (ended_at IS NULL OR julianday(ended_at) IS NOT NULL),
  best_genome_id     INTEGER REFERENCES genomes(id),
  pid                INTEGER CHECK (pid IS NULL OR pid > 0),
  process_start      TEXT,
  CHECK ((status = 'running') = (ended_at IS NULL))
);
CREATE INDEX runs_running ON runs (status) WHERE status = 'running';

CREATE TABLE run_stats (
  run_id                   INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  tournament               INTEGER NOT NULL CHECK (tournament >= 0),
  best_fitness             REAL NOT NULL,
  tournament_best_fitness  REAL NOT NULL,
  mean_length              REAL NOT NULL CHECK (mean_length >= 0),
  best_distance_m          REAL NOT NULL,
  evaluations              INTEGER NOT NULL CHECK (evaluations >= 0),
  PRIMARY KEY (run_id, tournament)
) WITHOUT ROWID;

CREATE TABLE deployments (
  id                 INTEGER PRIMARY KEY,
  genome_id          INTEGER NOT NULL REFERENCES genomes(id),
  at                 TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
                     CHECK (julianday(at) IS NOT NULL),
  reason             TEXT NOT NULL CHECK (length(reason) > 0),
  body_condition_id  INTEGER REFERENCES body_conditions(id),
  fitness_before     REAL,
  fitness_after      REAL
);
CREATE INDEX deployments_by_time ON deployments (at);

CREATE TABLE fault_events (
  id               INTEGER PRIMARY KEY,
  joint_or_sensor  TEXT NOT NULL CHECK (length(joint_or_sensor) > 0),
  kind             TEXT NOT NULL CHECK (kind IN ('locked', 'limp', 'weak', 'offset', 'drift',
                                                 'sensor_dead', 'sensor_noise')),
  params           TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(params)),
  source           TEXT NOT NULL CHECK (source IN ('detected', 'injected')),
  confidence       REAL CHECK (confidence IS NULL OR (confidence >= 0 AND confidence <= 1)),
  evidence         TEXT CHECK (evidence IS NULL OR json_valid(evidence)),
  at               TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
                   CHECK (julianday(at) IS NOT NULL),
  cleared_at       TEXT CHECK (cleared_at IS NULL OR julianday(cleared_at) >= julianday(at))
);
CREATE INDEX fault_events_by_time ON fault_events (at);
CREATE INDEX fault_events_active ON fault_events (at) WHERE cleared_at IS NULL;
)sql";

// Gait tables (regait evolve-gait) are archived beside the register-machine programs,
// told apart by kind; every row archived before is a program.
constexpr const char* kVersion2 = R"sql(
ALTER TABLE genomes ADD COLUMN kind TEXT NOT NULL DEFAULT 'lgp' CHECK (kind IN ('lgp', 'gait'));
)sql";

constexpr std::array kMigrations{
    Migration{1, "create the archive: genomes, body conditions, evaluations, runs, "
                 "run_stats, deployments, fault_events", kVersion1},
    Migration{2, "genomes get a kind: lgp (a register-machine program) or gait (a gait table)", kVersion2},
};

std::string quoted(const Connection& connection) { return "archive '" + connection.path() + "': "; }

int pragma_int(Connection& connection, std::string_view sql, std::string_view context) {
  auto statement = connection.statement(sql);
  if (!statement.step()) {
    throw StorageError(StorageError::Kind::internal, quoted(connection) + std::string(context) +
                                                         " returned no row");
  }
  return static_cast<int>(statement.integer(0));
}

// Refuses a database that is not (and cannot become) an archive of `latest`.
int checked_version(Connection& connection, int latest) {
  const int application = pragma_int(connection, "PRAGMA application_id", "application_id");
  if (application != 0 && application != kApplicationId) {
    throw StorageError(StorageError::Kind::not_a_database,
                       quoted(connection) + "is a SQLite database of another application "
                       "(application_id " + std::to_string(application) + "), not a regait archive");
  }
  const int version = pragma_int(connection, "PRAGMA user_version", "user_version");
  if (version > latest) {
    throw StorageError(StorageError::Kind::newer_schema,
                       quoted(connection) + "schema version " + std::to_string(version) +
                           " is newer than this program's " + std::to_string(latest) +
                           "; it was written by a newer regait, upgrade to use it");
  }
  if (version < 0) {
    throw StorageError(StorageError::Kind::not_a_database,
                       quoted(connection) + "negative schema version " + std::to_string(version) +
                           ": not a regait archive");
  }
  if (version == 0) {
    const int tables = pragma_int(
        connection, "SELECT count(*) FROM sqlite_schema WHERE name NOT LIKE 'sqlite_%'",
        "counting tables");
    if (tables > 0) {
      throw StorageError(StorageError::Kind::not_a_database,
                         quoted(connection) + "is a SQLite database with " +
                             std::to_string(tables) + " tables but no regait schema "
                             "version: not a regait archive");
    }
  }
  return version;
}

void check_numbering(std::span<const Migration> steps) {
  for (std::size_t i = 0; i < steps.size(); ++i) {
    if (steps[i].to_version != static_cast<int>(i) + 1 || steps[i].sql == nullptr) {
      throw std::invalid_argument("migration " + std::to_string(i) +
                                  " must have to_version " + std::to_string(i + 1) + " and SQL");
    }
  }
}

}  // namespace

std::span<const Migration> archive_migrations() { return kMigrations; }
int latest_schema_version() { return kMigrations.back().to_version; }

namespace detail {

MigrationResult migrate(Connection& connection, std::span<const Migration> steps) {
  check_numbering(steps);
  const int latest = static_cast<int>(steps.size());
  MigrationResult result;
  bool first = true;
  for (;;) {
    const int reached = connection.write_transaction("migrating the schema", [&] {
      const int version = checked_version(connection, latest);
      if (version == latest) return version;
      const Migration& step = steps[static_cast<std::size_t>(version)];
      connection.exec(step.sql, "migrating the schema to version " +
                                    std::to_string(step.to_version));
      const std::string set_version = "PRAGMA user_version = " + std::to_string(step.to_version);
      connection.exec(set_version.c_str(), "setting the schema version");
      if (version == 0) {
        const std::string set_id = "PRAGMA application_id = " + std::to_string(kApplicationId);
        connection.exec(set_id.c_str(), "setting the application id");
      }
      return -1 - version;  // "migrated from `version`": go round again
    });
    if (reached >= 0) {
      if (first) result.from_version = reached;
      result.to_version = reached;
      return result;
    }
    if (first) result.from_version = -1 - reached;
    first = false;
  }
}

int check_schema_for_reading(Connection& connection, std::span<const Migration> steps) {
  check_numbering(steps);
  const int latest = static_cast<int>(steps.size());
  return connection.read_transaction("reading the schema version", [&] {
    const int version = checked_version(connection, latest);
    if (version < latest) {
      throw StorageError(StorageError::Kind::old_schema,
                         quoted(connection) + "schema version " + std::to_string(version) +
                             " is older than this program's " + std::to_string(latest) +
                             "; open it for writing once to migrate it");
    }
    return version;
  });
}

}  // namespace detail
}  // namespace regait::storage
