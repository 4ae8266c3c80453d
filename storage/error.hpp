// StorageError: the one exception the archive throws. Its message always names the
// archive file and the cause, so a CLI can print it as it is.
#pragma once

#include <stdexcept>
#include <string>

namespace regait::storage {

class StorageError : public std::runtime_error {
 public:
  // What went wrong, for callers that react differently (CLI exit codes, HTTP status).
  enum class Kind {
    not_a_database,  // the file exists but is not SQLite, or is SQLite but not an archive
    corrupt,         // SQLITE_CORRUPT or a failed integrity / quick check
    newer_schema,    // written by a newer regait: user_version above what this code knows
    old_schema,      // needs a migration, but the archive was opened read-only
    read_only,       // a write on a read-only file, directory or connection
    cannot_open,     // missing file (read-only open), missing directory, permission
    disk_full,       // SQLITE_FULL: the disk (or quota) is full; the transaction was undone
    busy,            // still locked by another process after the busy deadline
    io,              // any other I/O error reported by the OS
    not_found,       // no genome / run / body condition with that id
    ambiguous,       // a genome id prefix that matches several genomes
    invalid_input,   // a value the archive refuses (bad hash, NaN, malformed import file)
    forked,          // an Archive used in a fork() child of the process that opened it
    internal,        // an SQLite error that none of the above describes
  };

  StorageError(Kind kind, const std::string& message)
      : std::runtime_error(message), kind_(kind) {}

  Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

// "disk_full", "not_found", ...: for logs and JSON error bodies.
const char* to_string(StorageError::Kind kind) noexcept;

}  // namespace regait::storage
