// Calibration errors found by standing (docs/daemon.md, "Calibration"; docs/decisions.md,
// "Offsets"): a servo that reaches command + u (its horn a spline off, a knock) makes the
// walker fall, and walking the detector cannot name the joint: the torso's tilt on a flat
// foot is the same for any joint of a leg chain. Standing on both feet it can: the legs
// and the floor close a chain, and an error in one joint strains the others and tilts the
// torso in a pattern of its own. A probe:
//   1. the robot holds its stand pose (RobotTrials::hold, on the HAL the control loop lent)
//      and its stance is measured: the signature, the mean over measure_ticks of what the
//      hardware reports (IMU roll and pitch, every servo's load, the foot switches);
//   2. the signature the model predicts for each hypothesis "joint j reaches command + u"
//      (the SimHal holding the same pose on that body: coarse on every joint, then to the
//      unit around the nearest) ranks the hypotheses by their distance to the stance;
//   3. the nearest `trials` (those predicted within match_distance of it, and nearer than
//      half its distance from the intact body's prediction: a hypothesis that does not
//      explain most of what the stance shows is no answer) are tried on the
//      robot, each as a correction of the HAL (HardwareComponent::set_correction: command
//      - u, reading + u), and the stance measured again. The feet stay where the error put
//      them, so a corrected stance is not the intact one: it is compared with the model's
//      prediction of the same path (the hypothesis's stance, then corrected for it while
//      standing), and the first that is within accept_ratio of the change the correction
//      was predicted to make is kept; then the units next to it are tried (refine_units
//      to each side, while they miss their prediction by less), and the nearest miss is
//      kept. Every other correction is taken back.
// A body on which the robot cannot stand at all (every stand-up falls again: an ankle
// pitched 20 units off tips it over) has no stance to measure: its signature is then the
// robot's first tip_ticks after a stand-up (the way it starts to tip), matched against the
// model's prediction of the same for each hypothesis, and a correction is kept if with it
// the robot stands at the next stand-up, its stance within match_distance of the model's
// prediction of that body corrected from the stand-up on.
// A correction at the wrong joint of a chain can level the torso but not the chain's
// strain, so the test in 3 is strict, and a body that is not an offset (a weak or locked
// servo) finds no correction that passes it.
//
// Threads: the predictor and the probe belong to one thread (the supervisor's).
#pragma once

#include <array>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "daemon/control_tick.hpp"
#include "daemon/robot_trials.hpp"
#include "hal/backend.hpp"
#include "models/fault_set.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

// IMU roll and pitch (rad), each servo's load (fraction of its stall torque), each foot
// switch (0..1: the share of the window it was pressed).
inline constexpr int kSignatureSize = 2 + hal::kJointCount + hal::kMaxFeet;
using StandingSignature = std::array<double, kSignatureSize>;

double distance(const StandingSignature& a, const StandingSignature& b) noexcept;

// The mean signature of the frames it observes (allocation-free).
class SignatureMeter final : public FrameObserver {
 public:
  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override;
  void reset() noexcept;
  int frames() const noexcept { return frames_; }
  StandingSignature signature() const noexcept;

 private:
  StandingSignature sum_{};
  int frames_ = 0;
};

// The mean signature of the first `ticks` frames after the robot comes upright (by the IMU,
// from lying: a stand-up), the way it starts to tip on a body it cannot stand on.
class TipMeter final : public FrameObserver {
 public:
  explicit TipMeter(int ticks) : ticks_(ticks) {}
  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override;
  bool done() const noexcept { return meter_.frames() >= ticks_; }
  StandingSignature signature() const noexcept { return meter_.signature(); }

 private:
  int ticks_;
  bool was_down_ = false;
  bool recording_ = false;
  SignatureMeter meter_;
};

struct OffsetProbeConfig {
  int settle_ticks = 125;      // the stand pose held before a stance is measured (after each correction)
  int measure_ticks = 63;      // the stance's window
  int max_units = 32;          // hypotheses |u| <= max_units
  int coarse_step = 4;         // units between the first predictions
  int refined = 4;             // coarse hypotheses predicted again to the unit around them
  int trials = 6;              // corrections tried on the robot, nearest first
  double match_distance = 0.3;    // ... of those predicted this near the measured stance
  double accept_ratio = 0.4;      // corrected stance off its prediction by at most this share of the predicted change
  int refine_units = 3;        // ... then the units next to it tried, this far to each side, while they miss less
  double intact_distance = 0.05;  // a stance this near the intact body's prediction: nothing to correct
  int stand_ticks = 750;       // a robot not standing in this long (after a stand-up, falling again): cannot stand
  int tip_ticks = 25;          // ... and its signature: its first ticks after a stand-up
};

// Throws std::invalid_argument naming the field.
void validate(const OffsetProbeConfig& config);

struct OffsetHypothesis {
  int joint = -1;
  int units = 0;  // the joint reaches command + units (0: the intact body)
};

// The model's stances, predicted by the SimHal (the robot's own HAL, simulated) holding the
// stand pose: cached per hypothesis (about 25 ms of one core each; the coarse grid on
// every joint is ~200 of them, computed at the first ranking).
class StancePredictor {
 public:
  StancePredictor(std::shared_ptr<const models::RobotModel> model, OffsetProbeConfig config);
  const StandingSignature& intact();
  const StandingSignature& predict(const OffsetHypothesis& hypothesis);
  // The stance on that body once corrected for it while standing, as the probe does it:
  // not the intact body's, for the feet stay where the error put them.
  const StandingSignature& predict_corrected(const OffsetHypothesis& hypothesis);
  // ... and corrected from the start (placed in the error's pose, the correction on): the
  // stance after a stand-up with the correction in place.
  const StandingSignature& predict_placed(const OffsetHypothesis& hypothesis);
  // The first tip_ticks of that body placed in the stand pose (as a stand-up places it).
  const StandingSignature& predict_tipping(const OffsetHypothesis& hypothesis);
  // Every hypothesis (all joints, |u| <= max_units), nearest to `measured` first: the
  // coarse grid, then every unit around the `refined` nearest coarse ones.
  // `tipping`: by predict_tipping (a robot that cannot stand), else by predict.
  std::vector<OffsetHypothesis> rank(const StandingSignature& measured, bool tipping = false);
  int predictions() const noexcept { return static_cast<int>(cache_.size()); }

 private:
  enum class Path { stance, corrected_after, corrected_from_start, tipping };
  StandingSignature simulate(const OffsetHypothesis& hypothesis, Path path) const;
  const StandingSignature& predicted(const OffsetHypothesis& hypothesis, Path path);
  std::shared_ptr<const models::RobotModel> model_;
  OffsetProbeConfig config_;
  std::map<std::tuple<int, int, int>, StandingSignature> cache_;  // (path, joint, units)
};

struct ProbeTry {
  OffsetHypothesis hypothesis;
  double predicted = 0;  // distance of its prediction from the measured stance
  double change = 0;     // the change of stance the correction was predicted to make
  double corrected = 0;  // distance of the stance corrected for it from its prediction (predict_corrected)
  double from_intact = 0;  // ... and from the intact body's
  bool fell = false;     // the robot fell while it stood corrected
};

struct ProbeResult {
  StandingSignature measured{};  // the stance before any correction
  double distance_before = 0;    // from the intact body's prediction
  bool cannot_stand = false;     // every stand-up fell again: `measured` is the robot as it lay
  // it stood, and no hypothesis explains its stance (or the stance is the intact body's):
  // no calibration error within max_units
  bool explains_no_offset = false;
  std::vector<ProbeTry> tried;
  std::optional<OffsetHypothesis> found;  // the correction kept (added to the HAL's)
  // The ranking's first hypotheses for `measured`, however far (kNearestKept): what a
  // walk might test where the stance could not tell (daemon/fall_trials.hpp)
  static constexpr std::size_t kNearestKept = 24;
  std::vector<OffsetHypothesis> nearest;
  double robot_s = 0;            // robot time the probe took
  std::string summary(const models::RobotModel& model) const;  // the tries, for the log
};

// The body a controller drives through the HAL's corrections (joint name -> units, as
// SupervisorCounters::calibration): each corrected joint's offset less its correction, so a
// joint corrected for exactly its error is intact again. For judging what the daemon runs
// on the true body (bench/recovery_matrix). Throws models::FaultError for an unknown joint.
models::FaultSet corrected_body(const models::FaultSet& body, const std::map<std::string, int>& corrections);
// "knee_l:+20 ankle_roll_r:-3", "" for none.
std::string to_string(const std::map<std::string, int>& corrections);

// Runs a probe on `hardware` through `trials` (which tick it; the loop must have lent it).
// Corrections already on the HAL stay: a hypothesis is tried on top of them. Throws what
// the trials throw (the HAL fails, a robot not stood up, TrialsStopped), with every
// correction it tried taken back.
ProbeResult probe_offsets(RobotTrials& trials, hal::HardwareComponent& hardware, StancePredictor& predictor,
                          const OffsetProbeConfig& config);

}  // namespace regait::daemon
