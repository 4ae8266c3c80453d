// Connection: one SQLite connection with the archive's settings, a cache of prepared
// statements, and transactions that retry on SQLITE_BUSY. Internal to storage/: the
// public face is Archive (archive.hpp).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <type_traits>
#include <unordered_map>

#include "storage/error.hpp"

struct sqlite3;
struct sqlite3_stmt;

namespace regait::storage::detail {

// Builds the StorageError for SQLite result code `rc` (extended codes welcome).
// `context` says what was being done ("inserting a genome"); `sqlite_message` is
// sqlite3_errmsg() or empty.
StorageError make_error(int rc, const std::string& path, std::string_view context,
                        std::string_view sqlite_message, int system_errno = 0);

class Connection;

// A cursor on a cached prepared statement. Bind parameters are 1-based, columns
// 0-based (as in SQLite). Resets the statement when destroyed so it can be reused.
class Statement {
 public:
  Statement(Connection& connection, sqlite3_stmt* statement, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view value);
  Statement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
  Statement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
  Statement& bind_null(int index);
  template <typename T>
  Statement& bind(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bind_null(index);
  }

  // true: a row is available; false: done. Throws StorageError on any error.
  bool step();
  // Steps a statement that returns no rows.
  void run();

  bool is_null(int column) const;
  std::int64_t integer(int column) const;
  double real(int column) const;
  std::string text(int column) const;
  std::optional<std::string> optional_text(int column) const;
  std::optional<std::int64_t> optional_integer(int column) const;
  std::optional<double> optional_real(int column) const;

 private:
  Connection& connection_;
  sqlite3_stmt* statement_;
  std::string_view sql_;
};

enum class OpenMode { read_write, read_only };

class Connection {
 public:
  // Opens (read_write: creates) `path` and applies the archive's PRAGMAs
  // (docs/archive.md): WAL, synchronous=NORMAL, foreign_keys=ON, busy_timeout.
  // `vfs` empty = SQLite's default VFS.
  Connection(std::string path, OpenMode mode, const std::string& vfs,
             std::chrono::milliseconds busy_timeout, std::chrono::milliseconds busy_deadline);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  const std::string& path() const noexcept { return path_; }
  bool read_only() const noexcept { return mode_ == OpenMode::read_only; }
  sqlite3* handle() const noexcept { return db_; }

  // A prepared statement for `sql`, from the cache. `sql` must outlive the
  // Connection (a string literal): the cache is keyed by its text without copying.
  Statement statement(std::string_view sql);
  // Runs SQL without results and without caching (PRAGMAs, DDL, BEGIN/COMMIT).
  void exec(const char* sql, std::string_view context);
  // The error for `rc` on this connection, with sqlite3_errmsg and errno.
  StorageError error(int rc, std::string_view context) const;

  // Runs `work` inside BEGIN IMMEDIATE ... COMMIT. On SQLITE_BUSY (at BEGIN, COMMIT
  // or inside `work`) the transaction is rolled back and retried, with growing
  // pauses, until the busy deadline; then a StorageError of kind busy. Any other
  // exception rolls back and propagates. `work` must be safe to run again.
  template <typename Work>
  auto write_transaction(std::string_view context, Work&& work) {
    return transaction(true, context, work);
  }
  // The same with a deferred BEGIN: a read snapshot that stays consistent across
  // every statement `work` runs.
  template <typename Work>
  auto read_transaction(std::string_view context, Work&& work) {
    return transaction(false, context, work);
  }

 private:
  template <typename Work>
  auto transaction(bool write, std::string_view context, Work& work) {
    const auto deadline = std::chrono::steady_clock::now() + busy_deadline_;
    context_ = context;
    struct ClearContext {
      std::string_view& context;
      ~ClearContext() { context = {}; }
    } clear{context_};
    for (int attempt = 0;; ++attempt) {
      if (!begin(write, context, deadline, attempt)) continue;
      try {
        if constexpr (std::is_void_v<decltype(work())>) {
          work();
          if (!commit(context, deadline)) continue;
          return;
        } else {
          auto result = work();
          if (!commit(context, deadline)) continue;
          return result;
        }
      } catch (const StorageError& e) {
        rollback();
        if (e.kind() != StorageError::Kind::busy) throw;
        pause_or_give_up(context, deadline, attempt);
      } catch (...) {
        rollback();
        throw;
      }
    }
  }
  // false: busy, paused, try again.
  bool begin(bool write, std::string_view context,
             std::chrono::steady_clock::time_point deadline, int attempt);
  // false: the transaction was rolled back after a busy COMMIT, try again.
  bool commit(std::string_view context, std::chrono::steady_clock::time_point deadline);
  void rollback() noexcept;
  void pause_or_give_up(std::string_view context,
                        std::chrono::steady_clock::time_point deadline, int attempt);

  friend class Statement;

  std::string path_;
  OpenMode mode_;
  std::string_view context_;  // the running transaction's purpose, for error messages
  std::chrono::milliseconds busy_deadline_;
  sqlite3* db_ = nullptr;
  std::unordered_map<std::string_view, sqlite3_stmt*> statements_;
};

}  // namespace regait::storage::detail
