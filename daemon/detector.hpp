// The fault detector (docs/daemon.md, "Detection"): watches every frame on the control
// tick, from the frame alone, and diagnoses faults as the kinds of models::FaultKind.
//
// Per joint, over a sliding window (window_ticks, daemon/joint_windows.hpp) of (reading,
// where a healthy servo would be: a servo model driven by the commands sent the tick
// before): the mean tracking
// error at the best lag up to max_lag_ticks, how far the command and the reading moved,
// the mean load and the share of ticks at the torque limit, a noise estimate from the
// median of the reading's second differences (robust to the jolts of steps and falls),
// and runs of bit-identical readings (a live sensor with noise never repeats itself).
// Every evaluate_every ticks the window is judged:
//   sensor_dead   a channel (position, load, temperature of a servo; IMU) repeats its
//                 reading exactly for frozen_ticks
//   sensor_noise  the position's noise estimate is noise_factor x the model's sigma
//   limp          the joint does not follow a moving command and its servo reports no load
//   locked        ... the reading does not move at all while the servo pushes
//   weak          the reading moves, but the servo sits at its torque limit
//   offset        the servo's own sensor reads its command, so the evidence is the body's:
//                 in single support, the IMU's roll/pitch against the torso attitude the
//                 stance leg's readings predict for a flat foot (daemon/tilt_estimate.hpp);
//                 a residual on one leg
//                 only names that leg's roll or pitch chain (reported on its joint nearest
//                 the foot: the torso cannot tell the chain's joints apart)
//   drift         ... a residual that climbs with one of the chain's servo temperatures
//                 (a ramp) rather than appearing at once (an offset's step)
// A candidate must hold for confirm_evaluations judgements in a row to become a
// diagnosis, and a diagnosed fault is cleared after clear_evaluations healthy ones
// (daemon/verdict.hpp).
// weak is judged only while the robot is upright (IMU), because a fallen robot's limbs
// pressed on the floor sit at their torque limits too, and not while a leg shows the
// offset pattern (a joint not where its reading says strains the servos too), nor while
// any servo's torque was off in the window (a shutdown the HAL reboots). A servo
// that reports its thermal shutdown is not judged for joint faults (overheated_joints()).
// docs/daemon.md, "Offset and drift", has what this can and cannot tell.
//
// Threads: observe() is the tick's (allocation-free); events() and diagnosis() belong to
// one other thread (the supervisor), connected by a single-producer ring.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daemon/control_loop.hpp"
#include "daemon/joint_windows.hpp"
#include "daemon/tilt_estimate.hpp"
#include "daemon/verdict.hpp"
#include "daemon/wakeup.hpp"
#include "models/fault_set.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

struct DetectorConfig {
  // Thresholds from healthy walking with elvina's sensor noise (docs/daemon.md): over 2
  // minutes of the static gait no joint's tracking error passed 1.6 units, its share of
  // ticks at the torque limit 0.02, or its noise estimate 0.42 units.
  int window_ticks = 125;             // 1 s at 125 Hz
  int evaluate_every = 25;            // ticks between judgements
  int confirm_evaluations = 3;        // judgements in a row to diagnose
  // weak is the weakest evidence: a joint that does not follow makes others strain too,
  // so weak needs longer, and is not judged while another joint looks locked or limp
  int weak_confirm_evaluations = 5;
  int clear_evaluations = 20;         // healthy judgements in a row to clear (~4 s)
  double tracking_error_units = 4.0;  // mean |reading - command| that means "not following"
  int max_lag_ticks = 16;             // the reading may trail the command by this much (speed limit)
  double moving_command_units = 8.0;  // command range in the window: the controller moved it
  double locked_range_units = 2.5;    // reading range below this: the joint does not move
  double limp_load = 0.12;            // mean |load| below this with a tracking error: limp
  double weak_saturated_fraction = 0.15;  // share of ticks at |load| >= 0.95: weak
  double noise_factor = 5.0;          // noise estimate / model sigma: noisy sensor ...
  double noise_min_units = 1.5;       // ... and at least this, servo units
  int frozen_ticks = 63;              // identical readings in a row: dead sensor (0.5 s)
  double upright_tilt_rad = 0.6;      // |roll|, |pitch| beyond: not upright
  int upright_settle_ticks = 125;     // upright this long before weak is judged
  // ... and the running controller this long since it was swapped in (gait_changed()):
  // its first steps from wherever the robot was are not its gait, and strain healthy servos
  // (a false hip_pitch_l:weak 2.8 s after make run's repertoire swap; 4 s, as the tilt
  // profile leaves out)
  int gait_settle_ticks = 500;
  // ... and before the tilt is watched: after a fall, the stand-up, the loop's second of
  // fallback and the controller's first steps from the stand pose are not its gait (the
  // tilt profile leaves its first 4 s out too)
  int tilt_upright_settle_ticks = 625;
  // offset / drift: the body's attitude against the commanded posture (docs/daemon.md,
  // "Offset and drift"). In single support, the torso's roll and pitch follow from the
  // stance leg's joint readings if its foot is flat; the IMU's minus that prediction is
  // the tilt residual. A residual on one leg only, over tilt_window_ticks of its stance,
  // is an offset in that leg's roll or pitch chain.
  bool detect_offset = true;
  int tilt_window_ticks = 250;         // ticks of history (2 s: both legs' stances)
  int tilt_min_stance_ticks = 40;      // single-support ticks per leg in the window
  double offset_tilt_rad = 0.04;       // |mean residual| of one leg's stance: offset ...
  double offset_other_leg_ratio = 0.5; // ... while the other leg's is at most this share of it
  double offset_other_leg_rad = 0.08;  // ... and at most this: both off means feet not flat
  double tilt_max_rate = 1.0;          // rad/s, roll and pitch rate: beyond, the feet are not flat
  int offset_confirm_evaluations = 5;
  // drift or offset: over the history (64 epochs of tilt_window_ticks), is the residual a
  // step (offset) or a ramp with one of the chain's servo temperatures (drift)?
  double drift_min_rise_c = 1.5;       // the temperature must have moved this much on the ramp
  int drift_min_epochs = 5;            // ... over at least this many epochs
  double drift_min_r2 = 0.5;           // share of the step's unexplained residual the ramp explains
  // A ramp that fits better than a step, not yet by drift_min_r2: the offset waits this
  // many epochs since the residual's onset before it is diagnosed.
  int drift_decide_epochs = 15;
  // A new gait's own residual on the robot: after expect_tilt (a deployment, a new body
  // condition), offsets and drifts are not judged for tilt_settle_ticks +
  // tilt_baseline_ticks; the residual measured over the latter becomes part of the
  // expectation, except on a leg and axis with a diagnosed offset or drift (0: none).
  int tilt_settle_ticks = 500;
  int tilt_baseline_ticks = 500;
};



struct DetectorEvent {
  enum class Type : std::uint8_t { diagnosed, cleared } type = Type::diagnosed;
  int target = -1;   // joint index (joint kinds) or channel index (sensor kinds)
  models::FaultKind kind = models::FaultKind::limp;
  double param = 0;  // locked: units; weak: factor; sensor_noise: sigma; else unused
  bool has_param = false;
  double confidence = 0;  // 0..1
  std::uint64_t frame_sequence = 0;
  Evidence evidence;
};

class Detector final : public FrameObserver {
 public:
  Detector(std::shared_ptr<const models::RobotModel> model, DetectorConfig config = {});

  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override;

  // Any thread: from the next frame on, every diagnosis is forgotten without a clearing
  // event (a fault the operator cleared); faults still there are diagnosed afresh.
  void forget_all() noexcept;
  // Any thread: the residual the running controller's gait leaves on a healthy body;
  // from the next frame on, residuals are judged against it (default: none), and against
  // what the gait shows on the robot after tilt_settle_ticks, over tilt_baseline_ticks.
  void expect_tilt(const TiltProfile& profile) noexcept;
  // Any thread: another controller runs from the next frame on (the supervisor's swaps):
  // weak is not judged for gait_settle_ticks.
  void gait_changed() noexcept { gait_changed_.store(true, std::memory_order_release); }
  // Any thread: whether offsets and drifts are judged at all (the flat-foot prediction
  // needs a gait that steps regularly; a recovery stander that falls or shuffles breaks
  // it). Diagnoses standing stay while not judged. Default: judged.
  void judge_tilt(bool judged) noexcept { tilt_judged_.store(judged, std::memory_order_relaxed); }
  // The consumer's side: events since the last call, oldest first.
  std::vector<DetectorEvent> take_events();
  // The consumer's wake-up: an eventfd the tick writes with every new event, so the
  // consumer need not poll. Readable while events wait; wait_for_events() and
  // consume_wakeup() read it, wakeup_fd() is for a poll() beside other descriptors.
  int wakeup_fd() const noexcept { return wakeup_.fd(); }
  bool wait_for_events(int timeout_ms) noexcept { return wakeup_.wait(timeout_ms); }
  void consume_wakeup() noexcept { wakeup_.consume(); }
  // The fault a detector event names, with its estimated parameters.
  models::Fault fault_of(const DetectorEvent& event) const;
  // Its evidence as JSON text (for fault_events.evidence_json).
  std::string evidence_json(const DetectorEvent& event) const;
  // The current window's evidence for `joint`: only on the thread that calls observe().
  Evidence joint_evidence(int joint) const noexcept { return joints_.evidence(joint); }
  // The tilt window's mean residual (IMU minus predicted torso tilt, rad) of foot f's
  // single support, and its ticks: only on the observe() thread.
  TiltResidual tilt_residual(int foot) const noexcept { return tilt_.residual(foot); }
  std::uint64_t dropped_events() const noexcept { return dropped_.load(); }
  std::uint64_t judgements() const noexcept { return judgements_.load(); }
  // Any thread: the joints (bit j) whose servo reported its thermal shutdown within the
  // last judgement's window; their joint faults are neither diagnosed nor cleared then.
  std::uint32_t overheated_joints() const noexcept { return overheated_.load(std::memory_order_relaxed); }
  const DetectorConfig& config() const noexcept { return config_; }

 private:
  static constexpr int kJointKinds = 3;  // limp, locked, weak
  struct Channel {  // a scalar channel watched for freezing
    double last = 0;
    int same = 0;
    bool present = false;
  };

  void judge(std::uint64_t sequence) noexcept;
  void verdict(Verdict& v, bool candidate, int target, models::FaultKind kind, double param,
               bool has_param, double confidence, const Evidence& evidence, std::uint64_t sequence,
               int confirm) noexcept;
  void push(const DetectorEvent& event) noexcept;
  void finish_baseline() noexcept;
  bool baselining() const noexcept { return observed_ < baseline_until_; }
  void judge_offsets(std::uint64_t sequence, const std::array<bool, hal::kJointCount>& busy,
                     const std::array<Evidence, hal::kJointCount>& evidence) noexcept;
  bool offset_pattern(double mine, double theirs) const noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  DetectorConfig config_;
  std::vector<models::SensorChannel> channels_;
  std::array<int, hal::kJointCount> position_channel_{};  // channel index of each joint's position
  int imu_channel_ = -1;
  std::array<double, hal::kJointCount> position_sigma_{};
  std::uint64_t observed_ = 0;  // frames; nothing is judged in the first two windows (start-up)

  JointWindows joints_;
  int since_judgement_ = 0;
  int upright_ticks_ = 0;
  int gait_ticks_ = 0;       // frames since the controller changed (from gait_settle_ticks at start)
  int torque_on_ticks_ = 0;  // commands in a row with torque on
  std::vector<Channel> frozen_;        // per channel index
  std::vector<Verdict> joint_verdicts_;   // joint * kJointKinds + kind
  std::vector<Verdict> dead_verdicts_;    // per channel
  std::vector<Verdict> noise_verdicts_;   // per joint (position channel)

  // offset / drift
  TiltEstimate tilt_;
  // per foot * 2 + axis: tilt_.epochs() when the current residual became a candidate (-1: none)
  std::array<std::int64_t, hal::kMaxFeet * 2> tilt_onset_{};
  std::array<Verdict, hal::kMaxFeet * 2> offset_verdicts_{};  // foot * 2 + axis (0 roll, 1 pitch)
  std::array<Verdict, hal::kMaxFeet * 2> drift_verdicts_{};
  // the running gait's residual measured on the robot (expect_tilt), per foot * 2 + axis
  std::uint64_t baseline_from_ = 0, baseline_until_ = 0;  // frames (observed_)
  std::atomic<bool> rebaseline_requested_{false};
  std::atomic<bool> tilt_judged_{true};

  static constexpr std::size_t kRing = 256;
  std::array<DetectorEvent, kRing> ring_{};
  std::atomic<std::size_t> ring_head_{0};
  std::atomic<std::size_t> ring_tail_{0};
  std::atomic<std::uint64_t> dropped_{0};
  Wakeup wakeup_;
  std::atomic<std::uint64_t> judgements_{0};
  std::atomic<std::uint32_t> overheated_{0};
  std::atomic<bool> forget_requested_{false};
  std::atomic<bool> gait_changed_{false};
};

}  // namespace regait::daemon
