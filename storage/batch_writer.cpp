#include "storage/batch_writer.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <unistd.h>

#include "storage/archive_impl.hpp"

namespace regait::storage {
namespace {

using Kind = StorageError::Kind;

// Past this many queued rows (a writer that cannot keep up) producers wait.
constexpr std::size_t kBacklogFactor = 8;

template <typename T>
void append(std::vector<T>& to, std::vector<T>& from) {
  to.insert(to.end(), std::make_move_iterator(from.begin()), std::make_move_iterator(from.end()));
}

}  // namespace

BatchWriter::BatchWriter(Archive& archive) : BatchWriter(archive, Options{}) {}

BatchWriter::BatchWriter(Archive& archive, Options options)
    : archive_(archive), options_(options), owner_pid_(::getpid()) {
  if (options_.max_rows == 0 || options_.max_delay.count() < 0) {
    throw std::invalid_argument("BatchWriter: max_rows must be > 0 and max_delay >= 0");
  }
  flusher_ = std::make_unique<std::thread>([this] { run_flusher(); });
}

BatchWriter::~BatchWriter() {
  if (::getpid() != owner_pid_) {
    // A fork() child has no flusher thread and must not write the parent's rows.
    (void)flusher_.release();
    (void)signals_.release();
    return;
  }
  try {
    close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "regait: archive batch writer: rows lost at close: %s\n", e.what());
  }
}

void BatchWriter::check_process() const {
  // Before any lock: in a fork() child the mutex may have been held by the flusher.
  if (::getpid() != owner_pid_) {
    throw StorageError(Kind::forked, "archive '" + archive_.path() +
                                         "': batch writer used in a fork() child; open a new "
                                         "Archive and BatchWriter there");
  }
}

void BatchWriter::check_open() const {
  if (closing_ || closed_) {
    throw StorageError(Kind::invalid_input,
                       "archive '" + archive_.path() + "': batch writer is closed");
  }
}

void BatchWriter::throw_pending_error() {
  if (error_) {
    std::exception_ptr error = error_;
    error_ = nullptr;
    std::rethrow_exception(error);
  }
}

void BatchWriter::check_known(std::set<std::int64_t>& known, std::int64_t id, bool is_run) {
  {
    std::lock_guard lock(mutex_);
    if (known.count(id) != 0) return;
  }
  // Reads the archive, so outside the queue lock; once per id.
  const bool exists = is_run ? archive_.has_run(id) : archive_.has_body_condition(id);
  if (!exists) {
    throw StorageError(Kind::not_found, "archive '" + archive_.path() + "': no " +
                                            (is_run ? "run " : "body condition ") +
                                            std::to_string(id));
  }
  std::lock_guard lock(mutex_);
  known.insert(id);
}

void BatchWriter::add_genome(GenomeRecord genome) {
  check_process();
  detail::check_genome_record(archive_.path(), genome);
  std::unique_lock lock(mutex_);
  check_open();
  throw_pending_error();
  queue_.genomes.push_back(std::move(genome));
  queued(lock);
}

void BatchWriter::add_evaluation(GenomeRecord genome, std::int64_t body_condition_id,
                                 std::string sim_version, const EvaluationNumbers& numbers) {
  check_process();
  detail::check_genome_record(archive_.path(), genome);
  detail::check_sim_version(archive_.path(), sim_version);
  detail::check_numbers(archive_.path(), numbers);
  check_known(known_conditions_, body_condition_id, false);
  std::unique_lock lock(mutex_);
  check_open();
  throw_pending_error();
  queue_.evaluations.push_back(
      EvaluationRecord{genome.hash, body_condition_id, std::move(sim_version), numbers});
  queue_.genomes.push_back(std::move(genome));
  queued(lock);
}

void BatchWriter::add_stats(std::int64_t run_id, const RunStatsRow& row) {
  check_process();
  detail::check_stats_row(archive_.path(), run_id, row);
  check_known(known_runs_, run_id, true);
  std::unique_lock lock(mutex_);
  check_open();
  throw_pending_error();
  queue_.stats.emplace_back(run_id, row);
  queued(lock);
}

void BatchWriter::queued(std::unique_lock<std::mutex>& lock) {
  if (queue_.rows() == 1 || oldest_ == std::chrono::steady_clock::time_point{}) {
    oldest_ = std::chrono::steady_clock::now();
  }
  // The flusher sleeps without a deadline only when it had nothing to do.
  if (flusher_idle_ || queue_.rows() >= options_.max_rows) signals_->wake.notify_one();
  // Back-pressure: the evolution loop waits rather than queue without bound.
  signals_->drained.wait(lock, [&] {
    return queue_.rows() < kBacklogFactor * options_.max_rows || error_ || closing_;
  });
}

void BatchWriter::write_queue() {
  std::lock_guard write_lock(write_mutex_);
  Batch batch;
  {
    std::lock_guard lock(mutex_);
    std::swap(batch, queue_);
    oldest_ = {};
  }
  if (batch.empty()) return;
  try {
    archive_.write_batch(batch);
    std::lock_guard lock(mutex_);
    rows_written_ += batch.rows();
    ++batches_written_;
    signals_->drained.notify_all();
  } catch (const StorageError& e) {
    if (e.kind() != Kind::invalid_input && e.kind() != Kind::not_found) {
      requeue(batch);
      throw;
    }
    // The rows themselves are refused (a hash archived with another text, a run
    // deleted meanwhile): writing them again would fail again and block the queue.
    std::lock_guard lock(mutex_);
    signals_->drained.notify_all();
    throw StorageError(e.kind(), std::string(e.what()) + "; the batch of " +
                                     std::to_string(batch.rows()) + " rows was dropped");
  } catch (...) {
    requeue(batch);
    throw;
  }
}

void BatchWriter::requeue(Batch& batch) {
  {
    std::lock_guard lock(mutex_);
    // Back to the front, ahead of rows queued meanwhile, so the order is kept.
    append(batch.genomes, queue_.genomes);
    append(batch.evaluations, queue_.evaluations);
    append(batch.stats, queue_.stats);
    queue_ = std::move(batch);
    oldest_ = std::chrono::steady_clock::now();
    signals_->drained.notify_all();
  }
}

void BatchWriter::run_flusher() {
  std::unique_lock lock(mutex_);
  while (!closing_) {
    if (queue_.empty() || error_) {
      flusher_idle_ = true;
      signals_->wake.wait(lock);
      flusher_idle_ = false;
      continue;
    }
    const auto due = oldest_ + options_.max_delay;
    if (queue_.rows() < options_.max_rows && std::chrono::steady_clock::now() < due) {
      signals_->wake.wait_until(lock, due);
      continue;
    }
    lock.unlock();
    try {
      write_queue();
    } catch (...) {
      lock.lock();
      error_ = std::current_exception();  // reported by the next call of the owner
      continue;
    }
    lock.lock();
  }
}

void BatchWriter::flush() {
  check_process();
  {
    std::lock_guard lock(mutex_);
    error_ = nullptr;  // the failed rows are still queued: this write retries them
  }
  write_queue();
}

void BatchWriter::close() {
  check_process();
  {
    std::lock_guard lock(mutex_);
    if (closed_) return;
    closing_ = true;
    error_ = nullptr;  // the failed rows are still queued: the last write retries them
  }
  signals_->drained.notify_all();
  signals_->wake.notify_all();
  if (flusher_ && flusher_->joinable()) flusher_->join();
  flusher_.reset();
  write_queue();  // throws with the rows still queued if it fails; close() may be retried
  std::lock_guard lock(mutex_);
  closed_ = true;
  signals_->drained.notify_all();
}

std::size_t BatchWriter::queued_rows() const {
  std::lock_guard lock(mutex_);
  return queue_.rows();
}

std::uint64_t BatchWriter::rows_written() const {
  std::lock_guard lock(mutex_);
  return rows_written_;
}

std::uint64_t BatchWriter::batches_written() const {
  std::lock_guard lock(mutex_);
  return batches_written_;
}

}  // namespace regait::storage
