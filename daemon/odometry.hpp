// Odometry: the daemon's own estimate of the distance the robot walked, from what real
// hardware reports and nothing else (docs/daemon.md, "Odometry"): the servos' position
// readings, the IMU's attitude and the foot switches. Never the simulator's ground truth.
//
// Stance-foot kinematics: the forward kinematics of each leg (the model's joints, from
// the IMU's body, the torso, down to the foot) place the foot's sole relative to the
// torso; the IMU's roll, pitch and yaw turn that into the world frame. The foot on the
// ground (its switch; of two, the one that has been down longer) is assumed not to move,
// so the torso moves by minus the change of the stance sole's world offset from it:
//   torso(t) = sole - R_imu(t) * fk_sole(q(t)).
// Per tick the change is summed while the same foot stands, so the sensors' noise does not
// accumulate within a stance, only once per change of the stance foot. With both feet
// down (a shuffling damaged gait slides one or both), the torso's travel since the double
// support began is the blend of the two feet's summed steps nearest to what the IMU's
// accelerometer says it travelled (from the velocity it had then: a complementary filter
// of the accelerometer and the kinematics); DoubleSupport lists the rules tried before.
//
// Forward progress is the torso's travel along the heading of the first frame tracked
// (the SimHal's forward, -y: hal::SimTruth::forward_m counts the same), the path length
// the sum of the horizontal travel between stance changes, the heading the IMU's yaw from
// that first frame.
//
// What it does not count: a robot fallen (the IMU's tilt beyond fall_tilt_rad) is not
// tracked until it has been upright with a foot on the ground for resume_ticks again (a
// person, or the SimHal, stood it up: the total is kept across stand-ups, as SimTruth's);
// nor a robot with no foot down for longer than contact_hold_ticks (lifted), nor a jump
// (readings that change faster than a servo can move, a torso that would move faster
// than max_step_m per tick): the estimate re-anchors on the next frame instead.
//
// Threads: observe() is the tick's (allocation-free, lock-free, no logging); every other
// method may be called from any thread (atomics; the history is a ring of seqlocked
// samples: a reader never blocks the tick and retries or gives up on a torn sample).
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "daemon/control_tick.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

// Which foot the torso's motion is measured from while both are down.
enum class DoubleSupport {
  longest_stance,   // the one down longer
  centre_of_mass,   // both, weighted by the share of the weight the lever rule puts on each
                    // (the centre of mass between the soles, from the same kinematics)
  most_loaded,      // the one the lever rule puts more weight on (with hysteresis)
  inertial,         // the blend of the two that moves the torso as the IMU's accelerometer
                    // says it moved since the double support began (below)
};

struct OdometryConfig {
  DoubleSupport double_support = DoubleSupport::inertial;
  double fall_tilt_rad = 1.0471975511965976;  // IMU tilt from vertical beyond this: fallen (60°)
  int resume_ticks = 25;            // upright with a foot down this long after a fall: tracked again
  int contact_hold_ticks = 3;       // a foot switch off this long: the foot has lifted
  double max_step_m = 0.025;        // torso travel in one tick beyond this: a jump, not counted
  double max_joint_jump_units = 12; // a reading that changes more in one tick: a jump
  double sample_period_s = 0.1;     // history: one (time, forward) sample this often
  // inertial: per tick, the torso's velocity estimate moves this share of the way from
  // the accelerometer's prediction to what the kinematics measured (a complementary
  // filter: the kinematics hold it over seconds, the accelerometer within a step)
  double velocity_gain = 0.03;
  double support_velocity_gain = 0.003;  // the same with both feet down (the blend's own)
};

// The estimate as read from any thread (each number is current; together they may be a
// tick apart).
struct OdometryStatus {
  bool tracking = false;        // the last frame was integrated (upright, a foot down)
  int stance_foot = -1;         // foot index (model order) the estimate stands on; -1: none
  double forward_m = 0;         // m, along the first tracked heading, all stand-ups
  double lateral_m = 0;         // m, to the left of it
  double heading_rad = 0;       // rad, yaw from the first tracked heading, (-pi, pi]
  double path_m = 0;            // m, horizontal path length
  double time_s = 0;            // s, the last frame's timestamp
  std::uint64_t frames = 0;     // frames observed
  std::uint64_t stance_changes = 0;
  std::uint64_t suspensions = 0;     // times tracking stopped (falls, lifts)
  std::uint64_t discontinuities = 0; // jumps not counted
};

// Progress over a span of the history: forward_m travelled in `seconds` (robot time).
struct OdometryProgress {
  double seconds = 0;
  double forward_m = 0;
};

// One sample of the history: the forward total at a moment of robot time.
struct OdometrySample {
  double time_s = 0;     // s, robot time
  double forward_m = 0;  // m, OdometryStatus::forward_m then
};

// Where the robot was and which way it faced at some frame (Odometry::mark()), to measure
// the progress since along that heading: a controller swapped in starts walking along the
// heading the robot has then, as its simulated evaluation walks along the start pose's.
struct OdometryMark {
  double x_m = 0, y_m = 0;   // m, the torso in the odometry's world frame
  double yaw_rad = 0;        // rad, the IMU's yaw
  double time_s = 0;         // s, robot time
  std::uint64_t generation = 0;  // reset() count: a mark from before a reset is void
};

// How far a robot went from one pose to another, in the frame of the first: `forward`
// along the heading it had there, `left` across it, `turn` the change of heading
// (rad, (-pi, pi]). The odometry's marks, or the simulator's ground truth, alike.
struct Travel {
  double forward_m = 0, left_m = 0, turn_rad = 0;
};
Travel travel_between(const OdometryMark& from, const OdometryMark& to) noexcept;

class Odometry final : public FrameObserver {
 public:
  static constexpr int kMaxBodies = 32;
  static constexpr int kHistory = 4096;    // samples kept (at 0.1 s: 409 s)

  // Throws std::invalid_argument for a model without an IMU, without feet whose joint
  // chain reaches the IMU's body, or a bad configuration.
  explicit Odometry(std::shared_ptr<const models::RobotModel> model, OdometryConfig config = {});

  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override;

  // Any thread.
  OdometryStatus status() const noexcept;
  double forward_m() const noexcept { return forward_m_.load(std::memory_order_relaxed); }
  double heading_rad() const noexcept { return heading_rad_.load(std::memory_order_relaxed); }
  double path_m() const noexcept { return path_m_.load(std::memory_order_relaxed); }
  // The forward travel of the last `seconds` of robot time (the history's sample nearest
  // to that long before the newest, at most sample_period_s off); none if the history is
  // shorter, or was reset within that time.
  std::optional<OdometryProgress> progress_over(double seconds) const noexcept;
  std::optional<double> distance_over(double seconds) const noexcept {
    const auto p = progress_over(seconds);
    return p ? std::optional<double>(p->forward_m) : std::nullopt;
  }
  // Any thread (allocates: not the tick's): the history's samples of the last `seconds`
  // of robot time since the last reset, oldest first, at most one per `every_s` (no finer
  // than sample_period_s); a sample overwritten while read is left out.
  std::vector<OdometrySample> history(double seconds, double every_s) const;
  // Any thread: the robot now, and its forward progress since `mark` along the heading it
  // had at the mark (none if reset() came between). Unlike forward_m(), which is along the
  // first heading, this follows a robot that has turned.
  OdometryMark mark() const noexcept;
  std::optional<OdometryProgress> progress_since(const OdometryMark& mark) const noexcept;
  // Any thread: from the next frame on, everything starts afresh (totals, heading
  // reference, history), as a new Odometry would.
  void reset() noexcept { reset_requested_.store(true, std::memory_order_release); }

  // The sole point of foot `foot` (model order) in the torso's (the IMU body's) frame at
  // the joint angles `angles` (rad), relative to its centre: the leg's forward kinematics.
  // The torso's frame is the world's at the model's zero pose (z up, forward -y).
  Eigen::Vector3d sole_in_torso(int foot, const std::array<double, hal::kJointCount>& angles) const noexcept;
  // The whole robot's centre of mass there (the bodies the joints hang from the torso).
  Eigen::Vector3d centre_of_mass_in_torso(const std::array<double, hal::kJointCount>& angles) const noexcept;
  int foot_count() const noexcept { return foot_count_; }
  const OdometryConfig& config() const noexcept { return config_; }

 private:
  struct Leg {  // one foot: its body and its sole at the zero pose
    int body = -1;  // -1: not hanging from the torso by joints, never a stance foot
    Eigen::Vector3d sole = Eigen::Vector3d::Zero();  // m, zero pose, relative to the torso centre
  };
  // Every body's pose relative to the torso at some joint angles: point p of the zero
  // pose (relative to the torso centre) is at rotation[b] * p + translation[b].
  struct Pose {
    std::array<Eigen::Matrix3d, kMaxBodies> rotation;
    std::array<Eigen::Vector3d, kMaxBodies> translation;
  };
  void pose(const std::array<double, hal::kJointCount>& angles, Pose& out) const noexcept;
  Eigen::Vector3d centre_of_mass(const Pose& pose) const noexcept;
  struct Sample {  // seqlocked: seq odd while written, 2 * (index + 1) when sample `index` is complete
    std::atomic<std::uint64_t> seq{0};
    std::atomic<double> time_s{0};
    std::atomic<double> forward_m{0};
  };

  Eigen::Vector3d weighted_step(const std::array<Eigen::Vector3d, hal::kMaxFeet>& offset,
                                const Eigen::Matrix3d& rotation,
                                std::array<double, hal::kMaxFeet>& foot_weight) noexcept;
  // inertial: this tick's torso step in double support on `feet`, and the velocity
  Eigen::Vector3d inertial_step(const std::array<Eigen::Vector3d, hal::kMaxFeet>& offset, const Eigen::Vector2d& accel,
                                double dt) noexcept;
  void update_velocity(const Eigen::Vector2d& step, const Eigen::Vector2d& accel, double dt, double gain) noexcept;
  void restart() noexcept;                       // the tick's state as new (reset())
  void suspend() noexcept;                       // stop tracking until upright and standing
  void close_segment() noexcept;                 // path length up to here
  void publish(double time_s) noexcept;
  void record_sample(double time_s, double forward_m) noexcept;
  bool read_sample(std::uint64_t index, double& time_s, double& forward_m) const noexcept;
  static std::uint64_t oldest_sample(std::uint64_t count, std::uint64_t floor) noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  OdometryConfig config_;
  double cos_fall_tilt_ = 0.5;
  std::array<Leg, hal::kMaxFeet> legs_{};
  int foot_count_ = 0;
  int torso_ = -1;                                // the IMU's body
  std::array<Eigen::Vector3d, hal::kJointCount> axis_{};
  std::array<Eigen::Vector3d, hal::kJointCount> anchor_{};  // m, zero pose, relative to the torso centre
  std::array<int, hal::kJointCount> joint_order_{};  // joints from the torso outwards, parents first
  int joint_order_count_ = 0;
  std::array<Eigen::Vector3d, kMaxBodies> body_centre_{};  // m, zero pose, relative to the torso centre
  std::array<double, kMaxBodies> body_mass_{};             // kg; 0 for bodies not hanging from the torso
  double mass_ = 0;
  Pose pose_;                                        // the tick's scratch

  // the tick's own state
  bool have_previous_ = false;                              // last frame's readings valid
  bool have_offsets_ = false;                               // previous_offset_ is last frame's
  std::array<double, hal::kJointCount> previous_units_{};
  std::array<Eigen::Vector3d, hal::kMaxFeet> previous_offset_{};  // R_imu * fk_sole, last frame
  std::array<int, hal::kMaxFeet> stance_ticks_{};           // ticks in contact (debounced), 0: lifted
  std::array<int, hal::kMaxFeet> off_ticks_{};              // ticks the switch has read off
  std::array<bool, hal::kMaxFeet> pressed_{};               // switch on this tick and the last
  bool tracking_ = false;
  bool started_ = false;        // the heading reference is taken
  double yaw0_ = 0;             // rad, IMU yaw of the first tracked frame
  double yaw_ = 0;              // rad, IMU yaw of the last frame
  int anchor_foot_ = -1;
  int loaded_foot_ = -1;        // most_loaded: the foot measured from in double support
  static constexpr double kShareSmoothing = 0.1;  // per tick, of the lever rule's weight
  double share_ = 0.5;          // the first of two feet's share of the weight, smoothed
  bool share_valid_ = false;    // share_ is this double support's
  int upright_ticks_ = 0;       // while suspended: upright with a foot down
  // inertial: the torso's horizontal velocity (world), and the double support under way:
  // each foot's summed step since it began, the accelerometer's displacement, and what of
  // the blend has been added to position_
  Eigen::Vector2d velocity_ = Eigen::Vector2d::Zero();
  bool support_active_ = false;
  std::array<int, 2> support_feet_{};
  std::array<Eigen::Vector3d, 2> support_sum_{};
  Eigen::Vector2d support_inertial_ = Eigen::Vector2d::Zero();
  Eigen::Vector3d support_applied_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();       // m, torso in the world, from the start
  Eigen::Vector3d segment_start_ = Eigen::Vector3d::Zero();  // m, where the path's open segment began
  double path_closed_m_ = 0;
  double last_sample_s_ = -1e300;
  double time_base_s_ = 0;      // s, added to the HAL's clock (which restarts when re-activated)
  double last_frame_s_ = 0;
  std::uint64_t frames_ = 0, stance_changes_ = 0, suspensions_ = 0, discontinuities_ = 0;
  std::uint64_t samples_written_ = 0;

  // published
  std::atomic<bool> reset_requested_{false};
  std::atomic<bool> tracking_out_{false};
  std::atomic<int> stance_out_{-1};
  std::atomic<double> forward_m_{0}, lateral_m_{0}, heading_rad_{0}, path_m_{0}, time_s_{0};
  std::atomic<double> x_m_{0}, y_m_{0}, yaw_out_{0};
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<std::uint64_t> frames_out_{0}, stance_changes_out_{0}, suspensions_out_{0}, discontinuities_out_{0};
  std::atomic<std::uint64_t> sample_count_{0};  // samples complete (the newest is index count - 1)
  std::atomic<std::uint64_t> history_floor_{0};  // first sample index since the last reset
  std::unique_ptr<Sample[]> history_;
};

}  // namespace regait::daemon
