// The detector's tilt estimation (docs/daemon.md, "Offset and drift"). In single support
// the torso's roll and pitch follow from the stance leg's joint readings if its foot is
// flat; the IMU's minus that prediction, minus what the running gait shows on a healthy
// body (its profile and the baseline measured on the robot), is the tilt residual. It is
// summed per judgement period (a block; the last tilt_window_ticks of them make the
// residual judged), and every tilt window it is kept, with the servos' mean
// temperatures, as a drift epoch, for fit_drift. Which fault a residual means is the
// Detector's. The tick's thread, allocation-free; expect() from any thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "daemon/control_loop.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

// The tilt residual a controller's gait shows on an intact body, per foot (model order):
// a gait that rolls its stance foot onto an edge leaves a residual every step, and that
// is the gait's, not a fault's. daemon/tilt_profile.hpp measures it in simulation.
struct TiltProfile {
  std::array<double, hal::kMaxFeet> roll{}, pitch{};  // rad, mean over single support
};

// The window's mean residual (IMU minus predicted torso tilt, rad) of one foot's single
// support, and its ticks.
struct TiltResidual {
  double roll = 0, pitch = 0;
  double roll_sd = 0, pitch_sd = 0;  // spread of the per-tick residuals
  int ticks = 0;
};

class TiltEstimate {
 public:
  static constexpr int kMaxChain = 8;      // joints from the torso to a foot
  static constexpr int kBlocks = 64;       // residual history, in judgement periods
  static constexpr int kDriftEpochs = 64;  // drift history, in tilt windows
  struct LegChain {  // the joints from the torso down to one foot, torso first
    int n = 0;       // 0: the foot's chain does not reach the IMU's body; not judged
    std::array<int, kMaxChain> joints{};
    int roll_joint = -1, pitch_joint = -1;  // the joint an axis's residual is reported on
  };
  struct DriftFit {  // an axis's residual as a ramp with a servo's temperature (fit_drift)
    int joint = -1;
    double r2 = 0;           // 1 - sse of the ramp / sse of the best step
    double rise_c = 0;       // the temperature's range over the ramp's epochs
    double units_per_c = 0;  // the ramp's slope as the joint's drift coefficient
    int epochs = 0;          // epochs since the ramp's onset
  };

  // window_blocks: judgement periods per tilt window (2..kBlocks); max_rate_rad_s: a
  // faster roll or pitch rate is no flat foot; min_stance_ticks: a foot's residual with
  // fewer ticks makes no drift epoch.
  TiltEstimate(const models::RobotModel& model, int window_blocks, double max_rate_rad_s, int min_stance_ticks);

  int legs() const noexcept { return chain_count_; }
  const LegChain& leg(int foot) const noexcept { return chains_[foot]; }
  bool on_axis(int joint, int axis) const noexcept;  // turns about roll (0) or pitch (1)

  // Any thread: the running gait's expected residual, from the next frame on.
  void expect(const TiltProfile& profile) noexcept;
  // One frame: the temperatures always; the residual when `flat` (the robot upright and
  // settled, the IMU there) and one foot is on the floor; `baseline` adds it to the
  // baseline too.
  void observe(const hal::Frame& frame, bool flat, bool baseline) noexcept;
  // The end of a judgement period: its block joins the history, and every tilt window
  // the history's residuals and the mean temperatures become a drift epoch.
  void close_block() noexcept;
  TiltResidual residual(int foot) const noexcept;
  DriftFit fit_drift(int foot, int axis) const noexcept;
  // residual (roll, pitch) in rad -> the reported joint's offset in units
  double offset_units_of(int joint, int axis, double residual_rad) const noexcept;
  std::uint64_t epochs() const noexcept { return drift_epoch_id_; }  // recorded since construction

  // The baseline: the gait's own residual measured on the robot. begin_baseline() starts
  // it afresh (no correction meanwhile); finish_baseline() makes the mean of each foot and
  // axis (k = foot * 2 + axis) with `correct[k]` and enough ticks the correction, and
  // starts the history again.
  void begin_baseline() noexcept;
  void finish_baseline(const std::array<bool, hal::kMaxFeet * 2>& correct) noexcept;

 private:
  struct Block {  // one judgement period's single-support residuals, per foot
    std::array<double, hal::kMaxFeet> roll{}, pitch{}, roll2{}, pitch2{};
    std::array<int, hal::kMaxFeet> count{};
  };
  struct DriftEpoch {  // per foot and axis: the mean tilt residual (rad); mean temperatures
    std::array<std::array<double, 2>, hal::kMaxFeet> residual_rad{};
    std::array<std::array<bool, 2>, hal::kMaxFeet> valid{};
    std::array<double, hal::kJointCount> temperature{};
  };

  const models::RobotModel* model_;
  int window_blocks_;
  double max_rate_;
  int min_stance_ticks_;
  std::array<LegChain, hal::kMaxFeet> chains_{};
  int chain_count_ = 0;
  std::array<std::array<double, 3>, hal::kJointCount> axis_{};  // joint axes, zero pose, world
  Block now_{};
  std::array<Block, kBlocks> blocks_{};
  int head_ = 0, filled_ = 0;
  std::array<double, hal::kJointCount> temperature_sum_{};
  int temperature_count_ = 0;
  std::array<DriftEpoch, kDriftEpochs> drift_epochs_{};
  int drift_head_ = 0, drift_filled_ = 0, drift_since_ = 0;
  std::uint64_t drift_epoch_id_ = 0;
  std::array<double, hal::kMaxFeet * 2> baseline_sum_{}, correction_{};
  std::array<int, hal::kMaxFeet> baseline_count_{};
  std::array<std::atomic<double>, hal::kMaxFeet * 2> expected_{};  // foot * 2 + axis (0 roll)
};

}  // namespace regait::daemon
