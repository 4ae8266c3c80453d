// BatchWriter: what the evolution loop writes through. Appending a row only queues it;
// a background thread writes the queue in one transaction every `max_rows` rows or
// `max_delay` after the oldest queued row, whichever comes first, and close() writes
// the rest. So archiving costs the evolution loop a vector push per row.
//
// Errors of a background write are kept and thrown by the next add_*, flush() or
// close(). After a failure of the archive (disk full, I/O, busy deadline) the rows
// stay queued, in order, and are written again by the next flush. After a refusal of
// the rows themselves (invalid_input, not_found: e.g. a hash already archived with
// another text) that batch is dropped, as retrying could never succeed, and the error
// says how many rows were lost. Like Archive, never use it across fork().
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include "storage/archive.hpp"

namespace regait::storage {

class BatchWriter {
 public:
  struct Options {
    std::size_t max_rows = 512;                 // write when this many rows are queued
    std::chrono::milliseconds max_delay{250};   // or when the oldest has waited this long
  };

  // `archive` must outlive the writer. Throws std::invalid_argument for max_rows 0
  // or a negative delay.
  explicit BatchWriter(Archive& archive);
  BatchWriter(Archive& archive, Options options);
  // Writes what is queued (close()); an error is reported on stderr, as a destructor
  // cannot throw: call close() to handle it.
  ~BatchWriter();
  BatchWriter(const BatchWriter&) = delete;
  BatchWriter& operator=(const BatchWriter&) = delete;

  // Each checks its input at once (StorageError invalid_input / not_found), so a bad
  // row never reaches, and never blocks, a batch.
  void add_genome(GenomeRecord genome);
  // Queues the genome (inserted if new) and its evaluation.
  void add_evaluation(GenomeRecord genome, std::int64_t body_condition_id,
                      std::string sim_version, const EvaluationNumbers& numbers);
  void add_stats(std::int64_t run_id, const RunStatsRow& row);

  // Writes everything queued now, in the calling thread; throws on failure.
  void flush();
  // flush(), then stops the background thread. Further add_* are refused.
  void close();

  std::size_t queued_rows() const;
  std::uint64_t rows_written() const;
  std::uint64_t batches_written() const;

 private:
  void queued(std::unique_lock<std::mutex>& lock);  // after a row was queued
  void write_queue();  // one batch; on failure the rows go back to the front
  void requeue(Batch& batch);
  void run_flusher();
  void check_process() const;  // refuses a fork() child
  void check_open() const;     // with mutex_ held
  void throw_pending_error();  // with mutex_ held
  void check_known(std::set<std::int64_t>& known, std::int64_t id, bool is_run);

  Archive& archive_;
  Options options_;
  pid_t owner_pid_;

  mutable std::mutex mutex_;          // guards the members below
  // On the heap: a fork() child must leak them, as glibc's pthread_cond_destroy
  // waits for the waiters (the parent's flusher) that the child does not have.
  struct Signals {
    std::condition_variable wake;     // the flusher waits on it
    std::condition_variable drained;  // producers wait on it when the queue is too long
  };
  std::unique_ptr<Signals> signals_ = std::make_unique<Signals>();
  Batch queue_;
  std::set<std::int64_t> known_runs_, known_conditions_;  // ids checked to exist
  std::chrono::steady_clock::time_point oldest_{};  // when the first queued row came
  std::exception_ptr error_;          // of a background write, not yet reported
  bool flusher_idle_ = false;         // waiting without a deadline
  bool closing_ = false;
  bool closed_ = false;
  std::uint64_t rows_written_ = 0, batches_written_ = 0;

  std::mutex write_mutex_;  // one write at a time, so batches land in order
  std::unique_ptr<std::thread> flusher_;
};

}  // namespace regait::storage
