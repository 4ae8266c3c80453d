#include "web/connections.hpp"

namespace regait::web {

std::unique_ptr<Connections::Slot> Connections::admit(int max) {
  std::function<void()> close;
  std::unique_ptr<Slot> slot;
  {
    std::lock_guard lock(mutex_);
    const std::size_t open = entries_.size() - evicting_;
    if (open >= static_cast<std::size_t>(max) && !pick_victim(close)) {
      ++refused_;
      return nullptr;
    }
    const std::uint64_t id = next_id_++;
    entries_[id] = Entry{State::waiting, Clock::now(), {}, false};
    ++accepted_;
    slot = std::make_unique<Slot>(shared_from_this(), id);
  }
  if (close) close();  // outside the lock: it posts to the victim's strand
  return slot;
}

bool Connections::evict_one() {
  std::function<void()> close;
  {
    std::lock_guard lock(mutex_);
    if (!pick_victim(close)) return false;
  }
  if (close) close();
  return true;
}

bool Connections::pick_victim(std::function<void()>& close) {
  // Closing connections first (they are done), then the one waiting longest for its
  // request; busy ones never.
  auto best = entries_.end();
  const auto rank = [](State s) { return s == State::closing ? 0 : 1; };
  for (auto it = entries_.begin(); it != entries_.end(); ++it) {
    const Entry& e = it->second;
    if (e.evicted || e.state == State::busy || !e.close) continue;
    if (best == entries_.end() || rank(e.state) < rank(best->second.state) ||
        (rank(e.state) == rank(best->second.state) && e.since < best->second.since))
      best = it;
  }
  if (best == entries_.end()) return false;
  best->second.evicted = true;
  ++evicting_;
  ++evicted_;
  close = best->second.close;
  return true;
}

void Connections::remove(std::uint64_t id) {
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return;
  if (it->second.evicted) --evicting_;
  entries_.erase(it);
}

void Connections::set(std::uint64_t id, State state) {
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return;
  it->second.state = state;
  it->second.since = Clock::now();
}

void Connections::on_evict(std::uint64_t id, std::function<void()> close) {
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it != entries_.end()) it->second.close = std::move(close);
}

ConnectionStats Connections::stats() const {
  std::lock_guard lock(mutex_);
  ConnectionStats s;
  s.open = entries_.size() - evicting_;  // those being dropped are gone as far as anyone can tell
  s.accepted = accepted_;
  s.evicted = evicted_;
  s.refused = refused_;
  s.timeouts = timeouts_.load();
  return s;
}

}  // namespace regait::web
