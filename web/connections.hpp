// The API's open connections (docs/api.md, "Slow clients"): what each is doing and since
// when, so that when api.max_connections are open a new connection takes the place of
// the one that has waited longest for its request (an idle keep-alive connection, or a
// client sending its request a byte now and then) instead of being refused. Only
// connections busy with a request (the router running, the response being written) are
// never dropped; if every connection is, the new one is refused. Thread-safe: the
// listener admits on its strand, each session reports from its own.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>

#include "web/metrics.hpp"

namespace regait::web {

class Connections : public std::enable_shared_from_this<Connections> {
 public:
  using Clock = std::chrono::steady_clock;
  enum class State {
    waiting,  // for a request: idle, or its header or body still arriving
    busy,     // a request being answered: never dropped for a newcomer
    closing,  // answered, closing: the first to go
  };

  // One connection's place in the table: gives it back when destroyed.
  class Slot {
   public:
    Slot(std::shared_ptr<Connections> table, std::uint64_t id) : table_(std::move(table)), id_(id) {}
    ~Slot() { table_->remove(id_); }
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    // Reports what the connection does now (since now).
    void set(State state) { table_->set(id_, state); }
    // `close` is called (from the admitting thread, at most once) if the connection
    // is dropped for a newcomer; it must be safe from any thread (post to the
    // connection's strand).
    void on_evict(std::function<void()> close) { table_->on_evict(id_, std::move(close)); }
    void count_timeout() { table_->count_timeout(); }

   private:
    std::shared_ptr<Connections> table_;
    std::uint64_t id_;
  };

  // A place for a new connection, or null if `max` are open and all of them are busy.
  // When `max` are open, the waiting or closing connection that has been so longest
  // is dropped (its close callback called) to make room.
  std::unique_ptr<Slot> admit(int max);
  // Drops the longest-waiting connection (as admit does when full) without admitting
  // one: for the listener when accept fails for lack of file descriptors. False if
  // there was none to drop.
  bool evict_one();
  // A request timed out (counted for /metrics).
  void count_timeout() { timeouts_.fetch_add(1); }
  ConnectionStats stats() const;

 private:
  struct Entry {
    State state = State::waiting;
    Clock::time_point since;
    std::function<void()> close;  // empty until the session sets it
    bool evicted = false;
  };
  void remove(std::uint64_t id);
  void set(std::uint64_t id, State state);
  void on_evict(std::uint64_t id, std::function<void()> close);
  // Under mutex_: marks the best victim evicted and returns its close callback (or an
  // empty function if it has none yet); false if there is no victim.
  bool pick_victim(std::function<void()>& close);

  mutable std::mutex mutex_;
  std::map<std::uint64_t, Entry> entries_;
  std::uint64_t next_id_ = 1;
  std::size_t evicting_ = 0;  // entries evicted and not yet gone
  std::uint64_t accepted_ = 0, evicted_ = 0, refused_ = 0;
  std::atomic<std::uint64_t> timeouts_{0};
};

}  // namespace regait::web
