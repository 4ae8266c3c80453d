#include "daemon/joint_windows.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sim/servo.hpp"

namespace regait::daemon {

JointWindows::JointWindows(const models::RobotModel& model, int window_ticks, int max_lag_ticks)
    : window_ticks_(window_ticks), max_lag_ticks_(max_lag_ticks) {
  if (window_ticks < 8 || window_ticks > kMaxWindow)
    throw std::invalid_argument("detector.window_ticks must be 8.." + std::to_string(kMaxWindow));
  const double hz = model.world.control_hz > 0 ? model.world.control_hz : 125.0;
  for (int j = 0; j < hal::kJointCount; ++j) {
    const models::Joint& joint = model.joints[j];
    range_lo_[j] = std::min(joint.units_of(joint.lo), joint.units_of(joint.hi));
    range_hi_[j] = std::max(joint.units_of(joint.lo), joint.units_of(joint.hi));
    servo_step_[j] = std::clamp(joint.servo.gain / hz, 0.0, 1.0);
    servo_vmax_[j] = joint.servo.rad_per_unit > 0 ? joint.servo.max_speed / joint.servo.rad_per_unit / hz : 1e9;
  }
  windows_.resize(hal::kJointCount);
}

void JointWindows::record(const hal::Frame& frame, const hal::Command& last_command) noexcept {
  for (int j = 0; j < hal::kJointCount; ++j) {
    Window& win = windows_[j];
    const double reading = frame.joints[j].position_units;
    win.reading[head_] = reading;
    // The joint cannot go past its stops: a command beyond them is tracked at the stop.
    const double target = std::clamp(static_cast<double>(last_command.targets[j]), range_lo_[j], range_hi_[j]);
    // The servo model: each tick a healthy servo closes gain/rate of the gap, at most its
    // speed limit. A reading that jumps further than a servo can move in a tick is a reset
    // (the robot stood up again), not motion: the model starts again from it.
    double& m = expected_[j];
    if (!expected_valid_ || std::abs(reading - last_reading_[j]) > 2 * servo_vmax_[j]) m = reading;
    else m += std::clamp(servo_step_[j] * (target - m), -servo_vmax_[j], servo_vmax_[j]);
    last_reading_[j] = reading;
    win.command[head_] = m;
    win.target[head_] = target;
    win.load[head_] = frame.joints[j].load;
    win.errors[head_] = frame.joints[j].errors;
  }
  expected_valid_ = true;
  head_ = (head_ + 1) % window_ticks_;
  filled_ = std::min(filled_ + 1, window_ticks_);
}

double JointWindows::mean_reading(int joint) const noexcept {
  double sum = 0;
  for (int k = 0; k < filled_; ++k) sum += windows_[joint].reading[k];
  return sum / std::max(filled_, 1);
}

Evidence JointWindows::evidence(int joint) const noexcept {
  const Window& win = windows_[joint];
  const int n = filled_;
  Evidence e;
  double rmin = 1e300, rmax = -1e300, cmin = 1e300, cmax = -1e300;
  double err = 0, load = 0;
  int d2_count = 0;
  int saturated = 0;
  // oldest first
  for (int k = 0; k < n; ++k) {
    const int i = (head_ + k) % window_ticks_;
    const double r = win.reading[i], c = win.command[i];
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
    cmin = std::min(cmin, win.target[i]);
    cmax = std::max(cmax, win.target[i]);
    err += std::abs(r - c);
    load += std::abs(win.load[i]);
    saturated += std::abs(win.load[i]) >= sim::kSaturatedLoad;
    e.error_flags |= win.errors[i];
    if (k >= 2) {
      const int i1 = (i + window_ticks_ - 1) % window_ticks_;
      const int i2 = (i + window_ticks_ - 2) % window_ticks_;
      win.scratch[d2_count++] = std::abs(r - 2 * win.reading[i1] + win.reading[i2]);
    }
  }
  e.tracking_error_units = err / n;
  // A servo that follows a fast command at its speed limit lags it: compare the reading
  // with the command up to max_lag_ticks earlier too, and keep the best match (a light
  // arm swung 50 units lags by ~10 ticks at low load, which looked limp).
  for (int lag = 1; lag <= max_lag_ticks_ && lag < n / 2; ++lag) {
    double lagged = 0;
    for (int k = lag; k < n; ++k) {
      const int i = (head_ + k) % window_ticks_;
      const int il = (head_ + k - lag) % window_ticks_;
      lagged += std::abs(win.reading[i] - win.command[il]);
    }
    e.tracking_error_units = std::min(e.tracking_error_units, lagged / (n - lag));
  }
  e.command_range_units = cmax - cmin;
  e.reading_range_units = rmax - rmin;
  e.mean_abs_load = load / n;
  e.saturated_fraction = static_cast<double>(saturated) / n;
  // White noise of sigma s gives second differences of sigma sqrt(6) s, whose absolute
  // values have the median 0.6745 sqrt(6) s.
  if (d2_count > 0) {
    auto* mid = win.scratch.data() + d2_count / 2;
    std::nth_element(win.scratch.data(), mid, win.scratch.data() + d2_count);
    e.noise_sigma = *mid / (0.6745 * std::sqrt(6.0));
  }
  return e;
}

}  // namespace regait::daemon
