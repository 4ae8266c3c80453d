// Waits with a deadline: every polling loop of a test goes through these, under
// ASSERT_TRUE or EXPECT_TRUE, so a condition that never comes fails the test instead of
// hanging it (issue 13).
#pragma once

#include <chrono>
#include <thread>

namespace test_support {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// Calls `condition` every `period` (0: as often as it can, yielding in between) until it
// returns true or `timeout` has passed; whether it returned true.
template <typename F>
bool wait_until(F&& condition, std::chrono::milliseconds timeout, std::chrono::milliseconds period = 20ms) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (condition()) return true;
    if (period.count() > 0) {
      std::this_thread::sleep_for(period);
    } else {
      std::this_thread::yield();
    }
  }
  return condition();
}

// The same, with the deadline in the system's own time rather than the wall's: gives up
// once `progress()` (a daemon's tick counter, say) has reached `budget`, so that a loaded
// machine, whose loop ticks slower, gets the same number of ticks to show `condition` as
// an idle one. `wall_backstop` bounds a loop that stops ticking.
template <typename F, typename P, typename B>
bool wait_until_within(F&& condition, P&& progress, B budget, std::chrono::milliseconds wall_backstop,
                       std::chrono::milliseconds period = 50ms) {
  return wait_until([&] { return condition() || progress() >= budget; }, wall_backstop, period) && condition();
}

}  // namespace test_support
