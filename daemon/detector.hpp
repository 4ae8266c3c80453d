// The fault detector (docs/daemon.md, "Detection"): watches every frame on the control
// tick, from the frame alone, and diagnoses faults as the kinds of models::FaultKind.
//
// Per joint, over a sliding window (window_ticks) of (reading, command sent the tick
// before): the mean tracking error, how far the command and the reading moved, the mean
// load and the share of ticks at the torque limit, a noise estimate from the median of
// the reading's second differences (robust to the jolts of steps and falls), and runs of bit-identical readings (a live sensor with noise never
// repeats itself). Every evaluate_every ticks the window is judged:
//   sensor_dead   a channel (position, load, temperature of a servo; IMU) repeats its
//                 reading exactly for frozen_ticks
//   sensor_noise  the position's noise estimate is noise_factor x the model's sigma
//   limp          the joint does not follow a moving command and its servo reports no load
//   locked        ... the reading does not move at all while the servo pushes
//   weak          the reading moves, but the servo sits at its torque limit
// A candidate must hold for confirm_evaluations judgements in a row to become a
// diagnosis, and a diagnosed fault is cleared after clear_evaluations healthy ones.
// weak is judged only while the robot is upright (IMU), because a fallen robot's limbs
// pressed on the floor sit at their torque limits too. offset and drift are not
// detectable from a servo bus: the servo's own sensor reads its command (docs/daemon.md).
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
  double moving_command_units = 8.0;  // command range in the window: the controller moved it
  double locked_range_units = 2.5;    // reading range below this: the joint does not move
  double limp_load = 0.12;            // mean |load| below this with a tracking error: limp
  double weak_saturated_fraction = 0.15;  // share of ticks at |load| >= 0.95: weak
  double noise_factor = 5.0;          // noise estimate / model sigma: noisy sensor ...
  double noise_min_units = 1.5;       // ... and at least this, servo units
  int frozen_ticks = 63;              // identical readings in a row: dead sensor (0.5 s)
  double upright_tilt_rad = 0.6;      // |roll|, |pitch| beyond: not upright
  int upright_settle_ticks = 125;     // upright this long before weak is judged
};

// One detected fault, as plain numbers (the tick cannot build strings).
struct Evidence {
  double tracking_error_units = 0;  // mean |reading - command| over the window
  double command_range_units = 0;
  double reading_range_units = 0;
  double mean_abs_load = 0;
  double saturated_fraction = 0;    // share of ticks with |load| >= 0.95
  double noise_sigma = 0;           // estimate, in the channel's unit
  int frozen_ticks = 0;             // identical readings in a row
  std::uint8_t error_flags = 0;     // hal::JointErrorBits seen in the window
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
  // The consumer's side: events since the last call, oldest first.
  std::vector<DetectorEvent> take_events();
  // The fault a detector event names, with its estimated parameters.
  models::Fault fault_of(const DetectorEvent& event) const;
  // Its evidence as JSON text (for fault_events.evidence_json).
  std::string evidence_json(const DetectorEvent& event) const;
  // The current window's evidence for `joint`: only on the thread that calls observe().
  Evidence joint_evidence(int joint) const noexcept { return evidence_of(joint); }
  std::uint64_t dropped_events() const noexcept { return dropped_.load(); }
  std::uint64_t judgements() const noexcept { return judgements_.load(); }
  const DetectorConfig& config() const noexcept { return config_; }

 private:
  static constexpr int kMaxWindow = 1024;
  static constexpr int kJointKinds = 3;  // limp, locked, weak
  struct Channel {  // a scalar channel watched for freezing
    double last = 0;
    int same = 0;
    bool present = false;
  };
  struct Verdict {  // one (target, kind)'s judgement history
    int hits = 0;
    int misses = 0;
    bool diagnosed = false;
  };
  struct JointWindow {
    mutable std::array<double, kMaxWindow> scratch{};  // for the median
    std::array<double, kMaxWindow> reading{};
    std::array<double, kMaxWindow> command{};
    std::array<double, kMaxWindow> load{};
    std::array<std::uint8_t, kMaxWindow> errors{};
  };

  void judge(std::uint64_t sequence) noexcept;
  void verdict(Verdict& v, bool candidate, int target, models::FaultKind kind, double param,
               bool has_param, double confidence, const Evidence& evidence, std::uint64_t sequence,
               int confirm) noexcept;
  void push(const DetectorEvent& event) noexcept;
  Evidence evidence_of(int joint) const noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  DetectorConfig config_;
  std::vector<models::SensorChannel> channels_;
  std::array<int, hal::kJointCount> position_channel_{};  // channel index of each joint's position
  int imu_channel_ = -1;
  std::array<double, hal::kJointCount> position_sigma_{};
  std::array<double, hal::kJointCount> range_lo_{}, range_hi_{};  // units, the joint's stops
  std::uint64_t observed_ = 0;  // frames; nothing is judged in the first two windows (start-up)

  std::vector<JointWindow> windows_;  // per joint, allocated at construction
  int filled_ = 0;
  int head_ = 0;
  int since_judgement_ = 0;
  int upright_ticks_ = 0;
  std::vector<Channel> frozen_;        // per channel index
  std::vector<Verdict> joint_verdicts_;   // joint * kJointKinds + kind
  std::vector<Verdict> dead_verdicts_;    // per channel
  std::vector<Verdict> noise_verdicts_;   // per joint (position channel)

  static constexpr std::size_t kRing = 256;
  std::array<DetectorEvent, kRing> ring_{};
  std::atomic<std::size_t> ring_head_{0};
  std::atomic<std::size_t> ring_tail_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> judgements_{0};
  std::atomic<bool> forget_requested_{false};
};

}  // namespace regait::daemon
