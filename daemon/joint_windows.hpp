// The detector's joint evidence (docs/daemon.md, "Detection"): per joint, a sliding
// window of what its servo reports (reading, load, error bits) beside where a healthy
// servo would be, a servo model (the model's P gain and speed limit) driven by the
// commands sent the tick before; and the window's statistics as Evidence: the mean
// tracking error at the best lag up to max_lag_ticks, how far the command and the
// reading moved, the mean load and the share of ticks at the torque limit, a noise
// estimate from the median of the reading's second differences (robust to the jolts of
// steps and falls). Which fault the numbers mean is the Detector's.
// One thread (the tick's): allocation-free after construction.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "daemon/control_loop.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

// One detected fault, as plain numbers (the tick cannot build strings).
struct Evidence {
  double tracking_error_units = 0;  // mean |reading - command| over the window, at the best lag
                                    // of 0..max_lag_ticks
  double command_range_units = 0;
  double reading_range_units = 0;
  double mean_abs_load = 0;
  double saturated_fraction = 0;    // share of ticks with |load| >= 0.95
  double noise_sigma = 0;           // estimate, in the channel's unit
  int frozen_ticks = 0;             // identical readings in a row
  std::uint8_t error_flags = 0;     // hal::JointErrorBits seen in the window
  // offset / drift
  double tilt_residual_rad = 0;     // mean IMU minus predicted torso tilt, this leg's stance
  double other_leg_residual_rad = 0;  // the same axis, the other leg's stance
  int stance_ticks = 0;             // single-support ticks of this leg in the tilt window
  double temperature_rise_c = 0;    // drift: the servo's temperature range over the history
  double drift_r2 = 0;              // drift: share of the residual's variance the rise explains
};

class JointWindows {
 public:
  static constexpr int kMaxWindow = 1024;

  // Throws std::invalid_argument unless 8 <= window_ticks <= kMaxWindow.
  JointWindows(const models::RobotModel& model, int window_ticks, int max_lag_ticks);

  // One tick: the frame read and the command sent the tick before it.
  void record(const hal::Frame& frame, const hal::Command& last_command) noexcept;
  int filled() const noexcept { return filled_; }  // ticks in the window, up to window_ticks
  // The window's statistics for `joint` (frozen_ticks and the tilt fields stay 0: they
  // are the Detector's).
  Evidence evidence(int joint) const noexcept;
  double mean_reading(int joint) const noexcept;  // units, over the window

 private:
  struct Window {
    mutable std::array<double, kMaxWindow> scratch{};  // for the median
    std::array<double, kMaxWindow> reading{};
    std::array<double, kMaxWindow> command{};   // where a healthy servo would be (servo model)
    std::array<double, kMaxWindow> target{};    // the command itself (clamped to the stops)
    std::array<double, kMaxWindow> load{};
    std::array<std::uint8_t, kMaxWindow> errors{};
  };

  int window_ticks_;
  int max_lag_ticks_;
  std::vector<Window> windows_;  // per joint, allocated at construction
  int filled_ = 0;
  int head_ = 0;
  std::array<double, hal::kJointCount> range_lo_{}, range_hi_{};  // units, the joint's stops
  // A healthy servo's position, from the model's servo (P gain, speed limit) driven by the
  // commands: the reading is compared with this, not with the command, so a joint that
  // trails a fast command at its speed limit is not "not following".
  std::array<double, hal::kJointCount> expected_{};
  std::array<double, hal::kJointCount> last_reading_{};
  std::array<double, hal::kJointCount> servo_step_{}, servo_vmax_{};  // per tick: gain share, units
  bool expected_valid_ = false;
};

}  // namespace regait::daemon
