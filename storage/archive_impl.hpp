// Archive's private parts, shared by archive.cpp and genome_export.cpp.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <sys/types.h>

#include "storage/archive.hpp"
#include "storage/connection.hpp"

namespace regait::storage {

struct Archive::Impl {
  std::string path;
  Options options;
  pid_t owner_pid = 0;  // the process that opened the connection
  int schema_version = 0;
  int crashed_runs_marked = 0;
  std::mutex mutex;  // serialises every use of `connection`
  std::unique_ptr<detail::Connection> connection;

  // Refuses use in a fork() child, before touching the (possibly held) mutex.
  void check_process() const;
  // Runs `work(connection)` with the mutex held, after the fork check.
  template <typename Work>
  auto use(Work&& work) {
    check_process();
    std::lock_guard lock(mutex);
    return work(*connection);
  }
  // As use(), in a write transaction; refuses a read-only archive.
  template <typename Work>
  auto write(std::string_view context, Work&& work) {
    check_process();
    std::lock_guard lock(mutex);
    if (connection->read_only()) refuse_read_only(context);
    return connection->write_transaction(context, [&] { return work(*connection); });
  }
  template <typename Work>
  auto read(std::string_view context, Work&& work) {
    check_process();
    std::lock_guard lock(mutex);
    return connection->read_transaction(context, [&] { return work(*connection); });
  }
  [[noreturn]] void refuse_read_only(std::string_view context) const;
  [[noreturn]] void invalid(const std::string& what) const;
};

namespace detail {

// Input checks shared by the writers and the importer; each throws StorageError
// (invalid_input) whose message starts with "archive '<path>': ".
bool is_content_hash(std::string_view text) noexcept;
void check_genome_record(const std::string& path, const GenomeRecord& genome);
void check_numbers(const std::string& path, const EvaluationNumbers& numbers);
void check_stats_row(const std::string& path, std::int64_t run_id, const RunStatsRow& row);
void check_sim_version(const std::string& path, std::string_view sim_version);
void check_body_condition_values(const std::string& path, const std::string& model_hash,
                                 const std::string& model_name, const std::string& faults);

// Row readers and writers used inside an open transaction.
std::optional<StoredGenome> genome_by_hash(Connection& connection, std::string_view hash);
StoredGenome resolve_genome(Connection& connection, std::string_view id);
std::vector<StoredEvaluation> evaluations_of(Connection& connection, std::int64_t genome_id);
Lineage lineage_of(Connection& connection, const StoredGenome& genome, int max_ancestors);
// Returns the genome's id and whether it was inserted. `created_at` none = now.
std::pair<std::int64_t, bool> insert_genome(Connection& connection, const GenomeRecord& genome,
                                            const std::optional<std::string>& created_at);
// Returns whether a row was inserted or changed. `evaluated_at` none = now.
bool upsert_evaluation(Connection& connection, const EvaluationRecord& evaluation,
                       const std::optional<std::string>& evaluated_at);
std::int64_t ensure_condition(Connection& connection, const std::string& model_hash,
                              const std::string& model_name, const std::string& faults);

}  // namespace detail
}  // namespace regait::storage
