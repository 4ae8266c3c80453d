// Trials on the robot (the paper's section 2: candidates evaluated on the robot itself,
// docs/gait-evolution.md, "On the robot"): each candidate walks on the robot through its
// HAL and the one tick of the project (ControlTick), and its progress is what the robot
// measures of itself, the odometry (daemon/odometry.hpp: joint readings, IMU, foot
// switches), never a simulator's ground truth. One trial:
//   1. rest: if the hottest servo is above rest_above_c (its temperature readings
//      smoothed over a second), the robot holds the stand pose until every servo is at
//      or below rest_until_c (the paper's robot paused 15 minutes between generations
//      for this: its servos drift with heat; the thermal model cools them with the
//      servos' time constant, and says how long a rest should take). Servos that heat
//      while the robot stands (a strained stance) rest with the torque off instead, and
//      if they heat even so, the rest is given up for the next walk (logged);
//   2. stand: upright, a foot down and the odometry tracking for settle_ticks (a fallen
//      robot is waited for: the SimHal stands it up, on hardware a person does);
//   3. walk: the controller runs from the stand pose for the trial's ticks; a fall (the
//      IMU's tilt, as the tick judges it) ends the walk there;
//   4. the stand pose again, and a fallen robot is waited for until it stands (2).
// The trial's outcome: forward progress along the heading the robot had when the walk
// began, sideways drift and turn, from the odometry; its fitness that progress, less
// fall_penalty_m if it fell. With a SimHal, the same progress by the simulator's ground
// truth is reported beside it (for the comparison only: nothing selects on it).
//
// Threads: one at a time (the trials tick the HAL on the calling thread, paced at
// time_scale). The HAL must not be ticked by anyone else meanwhile (no daemon running
// on the same bus).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "daemon/control_tick.hpp"
#include "daemon/odometry.hpp"
#include "evolution/evaluator.hpp"
#include "hal/backend.hpp"
#include "hal/sim_hal.hpp"
#include "models/robot_model.hpp"
#include "sim/evaluation_config.hpp"

namespace regait::daemon {

// IMU tilt from vertical under this: upright, for however short (RobotTrials::stand_within,
// the offset probe's TipMeter), where the tick's fall state waits a second of it.
inline constexpr double kUprightTiltRad = 0.5;

struct TrialConfig {
  int walk_ticks = 2500;          // control ticks of a walk (20 s at 125 Hz)
  int settle_ticks = 125;         // standing still before a walk
  // Rest: the hottest servo (readings smoothed over a second) above rest_above_c before
  // a walk makes the robot rest until every servo is at most rest_until_c. Unset: from the
  // model's servos, ambient + 40 % (resp. 25 %) of the way to the shutdown temperature.
  std::optional<double> rest_above_c;
  std::optional<double> rest_until_c;
  double max_rest_s = 1800;       // s (robot time): a longer rest fails (a servo that does not cool)
  double stand_up_timeout_s = 60; // s (robot time) a fallen robot is waited for
  double fall_penalty_m = 0.5;    // m taken off the fitness of a walk that fell
  double time_scale = 1.0;        // robot seconds per wall second; 0: as fast as it goes
};

// Throws std::invalid_argument naming the field.
void validate(const TrialConfig& config);

struct TrialReport {
  std::uint64_t trial = 0;            // 1-based, counting every walk on this robot
  evolution::Outcome outcome;         // the robot's own measurement (above)
  double rest_s = 0;                  // s of robot time rested before the walk
  double expected_rest_s = 0;         // s, what the thermal model expected of that rest
  bool rest_torque_off = false;       // servos heated while it stood: it rested with the torque off
  double hottest_start_c = 0;         // °C, the hottest servo when the walk began (smoothed)
  double hottest_end_c = 0;           // °C, and when it ended
  bool stood_up = false;              // it fell and stood again afterwards
  std::optional<double> truth_forward_m;  // m, the SimHal's ground truth of the same progress
};

// Thrown by a trial that the stop predicate (RobotTrials::set_stop) ended: the robot was
// left commanded to its stand pose.
class TrialsStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Thrown when a fallen robot has not stood up within stand_up_timeout_s.
class NotStoodUp : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RobotTrials {
 public:
  // `hardware` (configured and activated here if it is not active yet) must outlive the
  // trials. `truth` (may be null): the SimHal behind `hardware`, for the ground truth.
  // Throws std::invalid_argument for a bad configuration or a model without an IMU,
  // std::runtime_error if the HAL cannot be activated.
  RobotTrials(hal::HardwareComponent& hardware, std::shared_ptr<const models::RobotModel> model, TrialConfig config,
              const hal::SimHal* truth = nullptr);

  // One trial of `controller` (reset to the stand pose first), walking `walk_ticks` ticks
  // (0: the configuration's). Throws std::runtime_error if the HAL fails or a rest does not
  // cool the servos in max_rest_s, NotStoodUp if a fallen robot is not stood up in time.
  TrialReport run(evolution::Controller& controller, int walk_ticks = 0);

  // The stand pose held for `ticks` ticks by a robot that stands (stand_within first);
  // `observer` (may be null) sees each held tick's frame. False if the robot fell meanwhile
  // (at once: it is not waited for). Throws as run(). The offset probe's stances
  // (daemon/offset_probe.hpp).
  bool hold(int ticks, FrameObserver* observer);
  // The stand pose held until the robot has stood for settle_ticks, for at most `ticks`
  // ticks; `observer` (may be null) sees every frame. Never throws for a robot that does
  // not stand (the HAL's failures and the stop as run()).
  enum class Standing { stands, down, falls_again };  // falls_again: was upright (kUprightTiltRad), and fell
  Standing stand_within(int ticks, FrameObserver* observer = nullptr);

  // Asked before every tick: true ends the trial at once (TrialsStopped), Ctrl-C's way to
  // stop a command between ticks rather than after minutes of walks and rests.
  void set_stop(std::function<bool()> stop) { stop_ = std::move(stop); }
  // `observer` (must outlive the trials) sees every frame the trials read too: the
  // daemon's own odometry, which keeps track of the robot while its loop lends the HAL.
  void also_observe(FrameObserver* observer) { observers_.add(observer); }

  const TrialConfig& config() const noexcept { return config_; }
  double rest_above_c() const noexcept { return rest_above_c_; }
  double rest_until_c() const noexcept { return rest_until_c_; }
  std::uint64_t trials() const noexcept { return trials_; }
  double robot_seconds() const noexcept { return static_cast<double>(ticks_) / rate_hz_; }  // ticked so far
  double rest_seconds() const noexcept { return rest_s_; }  // rested so far
  const Odometry& odometry() const noexcept { return odometry_; }
  const hal::Frame& frame() const noexcept;  // the last read

 private:
  TickReport tick(bool torque_off = false);  // one paced tick (the fallback limp); throws if the HAL fails
  void rest(TrialReport& report);            // phase 1
  bool wait_standing(bool fallen_before);    // phase 2 (and 4); true if it had to stand up
  double hottest() const noexcept;           // °C, the hottest servo (smoothed readings)

  hal::HardwareComponent& hardware_;
  std::shared_ptr<const models::RobotModel> model_;
  TrialConfig config_;
  const hal::SimHal* truth_;
  double rate_hz_;
  double rest_above_c_ = 0, rest_until_c_ = 0;
  double cooling_time_s_ = 0;                // the slowest servo's thermal time constant
  ControlTick tick_;
  ControlTick limp_tick_;                    // its fallback is the torque off: a rest that a stand would not allow
  ControlTick* last_ = &tick_;               // the one that ticked last
  Odometry odometry_;
  ObserverChain observers_{&odometry_};
  std::uint64_t ticks_ = 0;
  std::uint64_t trials_ = 0;
  double rest_s_ = 0;
  std::int64_t next_tick_ns_ = 0;            // steady clock, when pacing
  std::function<bool()> stop_;
  std::array<double, hal::kJointCount> smoothed_c_{};  // °C, each servo's readings over the last second
};

// Sees every trial an evaluator below runs: the content hash of what walked, and the report.
using TrialObserver = std::function<void(const std::string& hash, const TrialReport&)>;

// Gait tables tried on the robot: one trial per evaluate(). Not for several threads (one
// robot): run the GaitStrategy with threads = 1. Trials that fail (the HAL, a robot not
// stood up) throw from evaluate(), which ends the evolution.
class RobotGaitEvaluator final : public evolution::GaitEvaluator {
 public:
  RobotGaitEvaluator(RobotTrials& trials, int walk_ticks, TrialObserver on_trial = {})
      : trials_(trials), walk_ticks_(walk_ticks), on_trial_(std::move(on_trial)) {}
  evolution::Outcome evaluate(const evolution::GaitTable& table) const override;

 private:
  RobotTrials& trials_;
  int walk_ticks_;
  TrialObserver on_trial_;
};

// Register-machine programs tried on the robot (the paper's phase 2: evolution continued
// on the robot), compiled with the evaluation's controller settings as the daemon deploys
// them. The same terms as RobotGaitEvaluator: one thread; and unlike the simulator's, no
// two trials of a genome are alike.
class RobotEvaluator final : public evolution::Evaluator {
 public:
  RobotEvaluator(RobotTrials& trials, int walk_ticks, sim::EvaluationConfig controller, evolution::JointLayout layout,
                 TrialObserver on_trial = {})
      : trials_(trials), walk_ticks_(walk_ticks), controller_(std::move(controller)), layout_(layout),
        on_trial_(std::move(on_trial)) {}
  evolution::Outcome evaluate(const evolution::Genome& genome) const override;

 private:
  RobotTrials& trials_;
  int walk_ticks_;
  sim::EvaluationConfig controller_;
  evolution::JointLayout layout_;
  TrialObserver on_trial_;
};

}  // namespace regait::daemon
