#include "daemon/fall_ledger.hpp"

#include <algorithm>
#include <utility>

namespace regait::daemon {

void FallLedger::observe(std::uint64_t loop_falls, std::uint64_t tick, bool overheated) {
  if (undecided_ > 0) {
    if (overheated) {
      heat_ += std::exchange(undecided_, 0);
    } else if (tick >= undecided_tick_ + grace_ticks_) {
      to_gait(std::exchange(undecided_, 0), undecided_tick_);
    }
  }
  if (loop_falls <= seen_) return;
  const std::uint64_t fresh = loop_falls - seen_;
  seen_ = loop_falls;
  if (overheated) {
    heat_ += fresh;
  } else if (grace_ticks_ == 0) {
    to_gait(fresh, tick);
  } else {
    undecided_ += fresh;  // a report of a shutdown may follow
    undecided_tick_ = tick;
  }
}

void FallLedger::to_gait(std::uint64_t count, std::uint64_t tick) {
  for (std::uint64_t i = 0; i < count; ++i) gait_ticks_.push_back(tick);
  if (gait_ticks_.size() > kKept) {
    const std::size_t drop = gait_ticks_.size() - kKept;
    gait_ticks_.erase(gait_ticks_.begin(), gait_ticks_.begin() + static_cast<std::ptrdiff_t>(drop));
    forgotten_ += drop;
  }
}

int FallLedger::gait_falls_since(std::uint64_t tick) const noexcept {
  const auto first = std::lower_bound(gait_ticks_.begin(), gait_ticks_.end(), tick);
  return static_cast<int>(gait_ticks_.end() - first);
}

}  // namespace regait::daemon
