// WorkerPool: a persistent set of threads that run the items of one batch in parallel.
// Items are taken from a shared atomic index; each item writes only its own result
// slot, so the results do not depend on which thread ran which item.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace regait::evolution {

class WorkerPool {
 public:
  // `threads` >= 1 threads in all: the caller of run() plus threads - 1 helpers.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Calls item(i) once for every i in [0, count) and returns when all are done. Every
  // item runs even if some throw; then the exception of the lowest failed index is
  // rethrown on the caller's thread. Call from one thread at a time.
  void run(std::size_t count, const std::function<void(std::size_t)>& item);

  int threads() const noexcept { return static_cast<int>(helpers_.size()) + 1; }

 private:
  void helper_loop();
  void drain() noexcept;  // runs items until none is left

  std::vector<std::thread> helpers_;
  std::mutex mutex_;
  std::condition_variable wake_;  // helpers wait here for a batch
  std::condition_variable done_;  // run() waits here for the helpers
  std::uint64_t batch_ = 0;       // guarded by mutex_: number of batches started
  std::size_t busy_helpers_ = 0;  // guarded by mutex_
  bool stopping_ = false;         // guarded by mutex_
  // the current batch: written under mutex_ before batch_ changes
  const std::function<void(std::size_t)>* item_ = nullptr;
  std::size_t count_ = 0;
  std::vector<std::exception_ptr> errors_;  // one per item
  std::atomic<std::size_t> next_{0};
};

}  // namespace regait::evolution
