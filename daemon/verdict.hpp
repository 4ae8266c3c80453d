// The detector's hysteresis (docs/daemon.md, "Detection"): one (target, kind)'s
// judgement history. A candidate becomes a diagnosis after `confirm` judgements in a row;
// a diagnosis clears after `clear` judgements in a row without the candidate. And the
// confidence a measure past its threshold gives. Plain values, no allocation.
#pragma once

#include <algorithm>

namespace regait::daemon {

struct Verdict {
  enum class Change { none, diagnosed, cleared };

  int hits = 0;
  int misses = 0;
  bool diagnosed = false;
  int target = -1;  // the target diagnosed (a drift's joint is the best fit of its chain's)

  // One judgement: whether the fault is a candidate now (for `target`).
  Change update(bool candidate, int target_now, int confirm, int clear) noexcept {
    if (candidate) {
      misses = 0;
      if (!diagnosed && ++hits >= confirm) {
        diagnosed = true;
        target = target_now;
        return Change::diagnosed;
      }
      return Change::none;
    }
    hits = 0;
    if (diagnosed && ++misses >= clear) {
      diagnosed = false;
      misses = 0;
      return Change::cleared;
    }
    return Change::none;
  }
  // Whether this judgement, a candidate, would make the diagnosis.
  bool would_diagnose(int confirm) const noexcept { return !diagnosed && hits + 1 >= confirm; }
  bool pending() const noexcept { return diagnosed || hits > 0; }  // diagnosed, or on its way
};

// 0.5 at the threshold, approaching 1 as the measure grows past it (0.9 without one).
inline double confidence_of(double measure, double threshold) noexcept {
  if (!(threshold > 0)) return 0.9;
  const double r = measure / threshold;
  return std::clamp(1.0 - 0.5 / std::max(r, 1.0), 0.5, 0.99);
}

}  // namespace regait::daemon
