#include "storage/connection.hpp"

#include <sqlite3.h>

#include <cerrno>
#include <cstring>
#include <random>
#include <sys/stat.h>
#include <unistd.h>

namespace regait::storage::detail {
namespace {

std::string cause_of(int primary) {
  switch (primary) {
    case SQLITE_NOTADB: return "is not a SQLite database (or is encrypted)";
    case SQLITE_CORRUPT: return "the database file is corrupted";
    case SQLITE_FULL:
      return "the disk is full; the transaction was rolled back and everything "
             "committed before it is intact";
    case SQLITE_READONLY: return "the archive is read-only, cannot write";
    case SQLITE_CANTOPEN: return "cannot open the file";
    case SQLITE_PERM:
    case SQLITE_AUTH: return "permission denied";
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return "the archive is locked by another connection";
    case SQLITE_IOERR: return "I/O error";
    case SQLITE_CONSTRAINT: return "a value breaks the schema's rules";
    case SQLITE_NOMEM: return "out of memory";
    default: return "SQLite error";
  }
}

StorageError::Kind kind_of(int primary) {
  using Kind = StorageError::Kind;
  switch (primary) {
    case SQLITE_NOTADB: return Kind::not_a_database;
    case SQLITE_CORRUPT: return Kind::corrupt;
    case SQLITE_FULL: return Kind::disk_full;
    case SQLITE_READONLY: return Kind::read_only;
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
    case SQLITE_AUTH: return Kind::cannot_open;
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return Kind::busy;
    case SQLITE_IOERR: return Kind::io;
    case SQLITE_CONSTRAINT: return Kind::invalid_input;
    default: return Kind::internal;
  }
}

// The first words of a statement, to say which one failed.
std::string_view head_of(std::string_view sql) {
  while (!sql.empty() && (sql.front() == ' ' || sql.front() == '\n')) sql.remove_prefix(1);
  return sql.substr(0, std::min<std::size_t>(sql.size(), 48));
}

}  // namespace

StorageError make_error(int rc, const std::string& path, std::string_view context,
                        std::string_view sqlite_message, int system_errno) {
  const int primary = rc & 0xff;
  std::string message = "archive '" + path + "': " + cause_of(primary);
  if (!context.empty()) message += " (while " + std::string(context) + ")";
  if (!sqlite_message.empty()) message += ": " + std::string(sqlite_message);
  if (system_errno != 0 && (primary == SQLITE_IOERR || primary == SQLITE_CANTOPEN ||
                            primary == SQLITE_FULL || primary == SQLITE_READONLY)) {
    message += " [" + std::string(std::strerror(system_errno)) + "]";
  }
  return StorageError(kind_of(primary), message);
}

// --- Statement --------------------------------------------------------------------

Statement::Statement(Connection& connection, sqlite3_stmt* statement, std::string_view sql)
    : connection_(connection), statement_(statement), sql_(sql) {}

Statement::~Statement() {
  sqlite3_reset(statement_);
  sqlite3_clear_bindings(statement_);
}

namespace {
void check_bind(Connection& connection, int rc) {
  if (rc != SQLITE_OK) throw connection.error(rc, "binding a parameter");
}
}  // namespace

Statement& Statement::bind(int index, std::int64_t value) {
  check_bind(connection_, sqlite3_bind_int64(statement_, index, value));
  return *this;
}
Statement& Statement::bind(int index, double value) {
  check_bind(connection_, sqlite3_bind_double(statement_, index, value));
  return *this;
}
Statement& Statement::bind(int index, std::string_view value) {
  // SQLITE_TRANSIENT: SQLite copies, so temporaries may be bound.
  check_bind(connection_, sqlite3_bind_text64(statement_, index, value.data(), value.size(),
                                              SQLITE_TRANSIENT, SQLITE_UTF8));
  return *this;
}
Statement& Statement::bind_null(int index) {
  check_bind(connection_, sqlite3_bind_null(statement_, index));
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(statement_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  const std::string context = connection_.context_.empty()
                                  ? "running \"" + std::string(head_of(sql_)) + "...\""
                                  : std::string(connection_.context_);
  // sqlite3_reset would return the same code; the destructor resets.
  throw connection_.error(rc, context);
}

void Statement::run() {
  while (step()) {
  }
}

bool Statement::is_null(int column) const {
  return sqlite3_column_type(statement_, column) == SQLITE_NULL;
}
std::int64_t Statement::integer(int column) const {
  return sqlite3_column_int64(statement_, column);
}
double Statement::real(int column) const { return sqlite3_column_double(statement_, column); }
std::string Statement::text(int column) const {
  const auto* data = reinterpret_cast<const char*>(sqlite3_column_text(statement_, column));
  if (data == nullptr) return {};
  return std::string(data, static_cast<std::size_t>(sqlite3_column_bytes(statement_, column)));
}
std::optional<std::string> Statement::optional_text(int column) const {
  if (is_null(column)) return std::nullopt;
  return text(column);
}
std::optional<std::int64_t> Statement::optional_integer(int column) const {
  if (is_null(column)) return std::nullopt;
  return integer(column);
}
std::optional<double> Statement::optional_real(int column) const {
  if (is_null(column)) return std::nullopt;
  return real(column);
}

// --- Connection -------------------------------------------------------------------

Connection::Connection(std::string path, OpenMode mode, const std::string& vfs,
                       std::chrono::milliseconds busy_timeout,
                       std::chrono::milliseconds busy_deadline)
    : path_(std::move(path)), mode_(mode), busy_deadline_(busy_deadline) {
  if (path_.empty()) {
    throw StorageError(StorageError::Kind::invalid_input, "archive '': the path is empty");
  }
  if (busy_timeout.count() < 0 || busy_timeout.count() > 3'600'000 ||
      busy_deadline.count() < 0) {
    throw StorageError(StorageError::Kind::invalid_input,
                       "archive '" + path_ + "': busy_timeout must be 0..3600000 ms and "
                       "busy_deadline >= 0 ms");
  }
  struct stat info {};
  const bool exists = ::stat(path_.c_str(), &info) == 0;
  if (exists && !S_ISREG(info.st_mode)) {
    throw StorageError(StorageError::Kind::not_a_database,
                       "archive '" + path_ + "': is not a regular file");
  }
  if (!exists && mode == OpenMode::read_only) {
    throw StorageError(StorageError::Kind::cannot_open,
                       "archive '" + path_ + "': no such file (opened read-only, so it "
                       "is not created)");
  }
  // NOMUTEX: Archive serialises all use of the connection with its own mutex.
  int flags = SQLITE_OPEN_NOMUTEX | SQLITE_OPEN_EXRESCODE;
  flags |= mode == OpenMode::read_only ? SQLITE_OPEN_READONLY
                                       : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
  const int rc = sqlite3_open_v2(path_.c_str(), &db_, flags, vfs.empty() ? nullptr : vfs.c_str());
  if (rc != SQLITE_OK) {
    StorageError e = db_ != nullptr ? error(rc, "opening")
                                    : make_error(rc, path_, "opening", sqlite3_errstr(rc));
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw e;
  }
  try {
    // SQLite silently falls back to read-only when it cannot open for writing.
    if (mode == OpenMode::read_write && sqlite3_db_readonly(db_, "main") == 1) {
      throw StorageError(StorageError::Kind::read_only,
                         "archive '" + path_ + "': the file is read-only (no write "
                         "permission); open it read-only to query it");
    }
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, static_cast<int>(busy_timeout.count()));
    exec("PRAGMA foreign_keys = ON", "enabling foreign keys");
    // The first statement that reads the file: a non-database fails here.
    exec("PRAGMA schema_version", "reading the file header");
    if (mode == OpenMode::read_write) {
      auto journal = statement("PRAGMA journal_mode = WAL");
      if (!journal.step() || journal.text(0) != "wal") {
        throw StorageError(StorageError::Kind::internal,
                           "archive '" + path_ + "': cannot switch to WAL journal mode");
      }
    }
    // NORMAL in WAL: a commit is durable once the WAL is synced at checkpoint; a
    // power loss may lose the last commits but never corrupts (docs/archive.md).
    exec("PRAGMA synchronous = NORMAL", "setting synchronous");
    // KiB of page cache (negative = KiB): index pages of a growing archive stay in memory.
    exec("PRAGMA cache_size = -16384", "setting cache_size");
    // Bounds the WAL file left behind after a checkpoint (bytes).
    exec("PRAGMA journal_size_limit = 67108864", "setting journal_size_limit");
  } catch (...) {
    for (auto& [sql, cached] : statements_) sqlite3_finalize(cached);
    statements_.clear();
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw;
  }
}

Connection::~Connection() {
  for (auto& [sql, cached] : statements_) sqlite3_finalize(cached);
  // The last connection to close checkpoints the WAL into the database file.
  sqlite3_close_v2(db_);
}

Statement Connection::statement(std::string_view sql) {
  auto found = statements_.find(sql);
  if (found == statements_.end()) {
    sqlite3_stmt* prepared = nullptr;
    const int rc = sqlite3_prepare_v3(db_, sql.data(), static_cast<int>(sql.size()),
                                      SQLITE_PREPARE_PERSISTENT, &prepared, nullptr);
    if (rc != SQLITE_OK) {
      sqlite3_finalize(prepared);
      throw error(rc, context_.empty() ? "preparing \"" + std::string(head_of(sql)) + "...\""
                                       : std::string(context_));
    }
    found = statements_.emplace(sql, prepared).first;
  }
  return Statement(*this, found->second, sql);
}

void Connection::exec(const char* sql, std::string_view context) {
  char* message = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &message);
  if (rc != SQLITE_OK) {
    std::string text = message != nullptr ? message : sqlite3_errstr(rc);
    sqlite3_free(message);
    throw make_error(rc, path_, context, text, sqlite3_system_errno(db_));
  }
}

StorageError Connection::error(int rc, std::string_view context) const {
  return make_error(rc, path_, context, sqlite3_errmsg(db_), sqlite3_system_errno(db_));
}

bool Connection::begin(bool write, std::string_view context,
                       std::chrono::steady_clock::time_point deadline, int attempt) {
  const int rc = sqlite3_exec(db_, write ? "BEGIN IMMEDIATE" : "BEGIN DEFERRED", nullptr,
                              nullptr, nullptr);
  if (rc == SQLITE_OK) return true;
  if ((rc & 0xff) == SQLITE_BUSY || (rc & 0xff) == SQLITE_LOCKED) {
    pause_or_give_up(context, deadline, attempt);
    return false;
  }
  throw error(rc, context);
}

bool Connection::commit(std::string_view context,
                        std::chrono::steady_clock::time_point deadline) {
  for (int attempt = 0;; ++attempt) {
    const int rc = sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr);
    if (rc == SQLITE_OK) return true;
    const int primary = rc & 0xff;
    // A busy COMMIT leaves the transaction open: it may simply be retried.
    if ((primary == SQLITE_BUSY || primary == SQLITE_LOCKED) &&
        sqlite3_get_autocommit(db_) == 0 && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(1 << std::min(attempt, 5), 20)));
      continue;
    }
    StorageError e = error(rc, context);
    rollback();
    throw e;
  }
}

void Connection::rollback() noexcept {
  // After SQLITE_FULL and some I/O errors SQLite has already rolled back.
  if (sqlite3_get_autocommit(db_) == 0) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
}

void Connection::pause_or_give_up(std::string_view context,
                                  std::chrono::steady_clock::time_point deadline, int attempt) {
  if (std::chrono::steady_clock::now() >= deadline) {
    throw StorageError(StorageError::Kind::busy,
                       "archive '" + path_ + "': still locked by another process after " +
                           std::to_string(busy_deadline_.count()) + " ms (while " +
                           std::string(context) + ")");
  }
  // Growing pauses (1, 2, 4 .. 32 ms) with jitter, so two waiting writers desynchronise.
  thread_local std::minstd_rand jitter{static_cast<unsigned>(::getpid())};
  const int base = 1 << std::min(attempt, 5);
  std::this_thread::sleep_for(std::chrono::microseconds(base * 1000 + static_cast<int>(jitter() % 1000)));
}

}  // namespace regait::storage::detail
