// The robot's falls, each put down to the heat or to the gait (docs/daemon.md, "Falls in
// a thermal shutdown"). A servo in thermal shutdown is limp until it has cooled, and a
// robot on a limp leg falls, whatever it runs; the detector diagnoses no fault for it (the
// servo says itself why it does not follow). A fall seen while a servo reports its
// shutdown, or followed by such a report within `grace_ticks` (the report comes through
// the detector's window, the fall through the loop's IMU test), is the heat's. The others
// are the gait's: what the robot's record of a genome counts, what the offset probe and
// the falls-and-stalls trials answer. The heat is not forgotten: the time the robot lies
// while the servo cools is in the record, so a walker that overheats its servo walks less
// per second there.
//
// Threads: one (the supervisor's), polled with the loop's status.
#pragma once

#include <cstdint>
#include <vector>

namespace regait::daemon {

class FallLedger {
 public:
  explicit FallLedger(std::uint64_t grace_ticks) : grace_ticks_(grace_ticks) {}

  // A poll: the loop's fall count and tick, and whether any servo reports a thermal
  // shutdown now. Falls are classified in the order the loop counted them.
  void observe(std::uint64_t loop_falls, std::uint64_t tick, bool overheated);

  std::uint64_t seen() const noexcept { return seen_; }            // falls the ledger has seen
  std::uint64_t heat_falls() const noexcept { return heat_; }      // ... put down to the heat
  std::uint64_t gait_falls() const noexcept { return gait_ticks_.size() + forgotten_; }
  bool undecided() const noexcept { return undecided_ > 0; }       // seen, not yet put down to either
  // The gait's falls seen at or after `tick`.
  int gait_falls_since(std::uint64_t tick) const noexcept;

 private:
  static constexpr std::size_t kKept = 1024;  // ticks of the newest gait falls kept (older: counted only)
  std::uint64_t grace_ticks_;
  std::uint64_t seen_ = 0, heat_ = 0, forgotten_ = 0;
  std::uint64_t undecided_ = 0, undecided_tick_ = 0;
  std::vector<std::uint64_t> gait_ticks_;  // seen at, ascending
  void to_gait(std::uint64_t count, std::uint64_t tick);
};

}  // namespace regait::daemon
