#include "evolution/worker_pool.hpp"

#include <stdexcept>
#include <string>

namespace regait::evolution {

WorkerPool::WorkerPool(int threads) {
  if (threads < 1) {
    throw std::invalid_argument("threads must be >= 1, got " + std::to_string(threads));
  }
  helpers_.reserve(static_cast<std::size_t>(threads - 1));
  for (int i = 1; i < threads; ++i) helpers_.emplace_back([this] { helper_loop(); });
}

WorkerPool::~WorkerPool() {
  {
    const std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& helper : helpers_) helper.join();
}

void WorkerPool::run(std::size_t count, const std::function<void(std::size_t)>& item) {
  {
    const std::lock_guard lock(mutex_);
    item_ = &item;
    count_ = count;
    errors_.assign(count, nullptr);
    next_.store(0);
    busy_helpers_ = helpers_.size();
    ++batch_;
  }
  wake_.notify_all();
  drain();
  {
    std::unique_lock lock(mutex_);
    done_.wait(lock, [this] { return busy_helpers_ == 0; });
    item_ = nullptr;
  }
  for (const std::exception_ptr& error : errors_) {
    if (error) std::rethrow_exception(error);
  }
}

void WorkerPool::helper_loop() {
  std::uint64_t seen_batch = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || batch_ != seen_batch; });
      if (stopping_) return;
      seen_batch = batch_;
    }
    drain();
    {
      const std::lock_guard lock(mutex_);
      if (--busy_helpers_ == 0) done_.notify_one();
    }
  }
}

void WorkerPool::drain() noexcept {
  for (;;) {
    const std::size_t i = next_.fetch_add(1);
    if (i >= count_) return;
    try {
      (*item_)(i);
    } catch (...) {
      errors_[i] = std::current_exception();
    }
  }
}

}  // namespace regait::evolution
