#include "daemon/odometry.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace regait::daemon {

namespace {

// The IMU's attitude (robot frame: forward, left, up; roll about forward, pitch about
// left, yaw about up, applied yaw-pitch-roll as sim/sensors.cpp computes them) as the
// body's rotation in the world frame (forward -y, left +x, up +z at the start pose).
Eigen::Matrix3d world_rotation(double roll, double pitch, double yaw) noexcept {
  const Eigen::Matrix3d robot = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  Eigen::Matrix3d p;  // world -> robot axes
  p << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  return p.transpose() * robot * p;
}

double wrap_angle(double a) noexcept {
  a = std::remainder(a, 2 * std::numbers::pi);
  return a <= -std::numbers::pi ? a + 2 * std::numbers::pi : a;
}

// The lowest point of a shape at the zero pose (every body's frame is the world's there),
// below its centre: where a foot's sole is.
Eigen::Vector3d sole_of(const models::Body& body) {
  const models::Shape& s = body.shape;
  double below = 0;
  switch (s.kind) {
    case models::ShapeKind::box: below = s.size.z() / 2; break;
    case models::ShapeKind::capsule: below = s.size.y() / 2 + s.size.x(); break;
    case models::ShapeKind::sphere: below = s.size.x(); break;
  }
  return body.position + s.offset - Eigen::Vector3d(0, 0, below);
}

}  // namespace

Odometry::Odometry(std::shared_ptr<const models::RobotModel> model, OdometryConfig config)
    : model_(std::move(model)),
      config_(config),
      cos_fall_tilt_(std::cos(config.fall_tilt_rad)),
      history_(std::make_unique<Sample[]>(kHistory)) {
  if (!model_) throw std::invalid_argument("odometry: no model");
  if (!model_->sensors.imu) throw std::invalid_argument("odometry: the model has no IMU (the torso's attitude)");
  if (!(config_.fall_tilt_rad > 0) || config_.resume_ticks < 0 || config_.contact_hold_ticks < 0 ||
      !(config_.max_step_m > 0) || !(config_.max_joint_jump_units > 0) || !(config_.sample_period_s > 0))
    throw std::invalid_argument("odometry: bad configuration");
  const int bodies = static_cast<int>(model_->bodies.size());
  if (bodies > kMaxBodies) throw std::invalid_argument("odometry: more than 32 bodies");
  torso_ = model_->sensors.imu->body;
  const Eigen::Vector3d centre = model_->bodies[torso_].position;
  const int joints = std::min<int>(hal::kJointCount, static_cast<int>(model_->joints.size()));
  for (int j = 0; j < joints; ++j) {
    axis_[j] = model_->joints[j].axis;
    anchor_[j] = model_->joints[j].anchor - centre;
  }
  // the joints from the torso outwards, parents first (breadth-first over the tree)
  std::array<bool, kMaxBodies> reached{};
  reached[torso_] = true;
  for (bool grew = true; grew;) {
    grew = false;
    for (int j = 0; j < joints; ++j) {
      const models::Joint& joint = model_->joints[j];
      if (reached[joint.parent] && !reached[joint.child]) {
        reached[joint.child] = true;
        joint_order_[joint_order_count_++] = j;
        grew = true;
      }
    }
  }
  for (int b = 0; b < bodies; ++b) {
    body_centre_[b] = model_->bodies[b].position - centre;
    body_mass_[b] = reached[b] ? model_->bodies[b].mass : 0.0;
    mass_ += body_mass_[b];
  }
  int usable = 0;
  for (int b = 0; b < bodies && foot_count_ < hal::kMaxFeet; ++b) {
    if (!model_->bodies[b].is_foot) continue;
    Leg& leg = legs_[foot_count_++];
    if (!reached[b] || b == torso_) continue;  // never a stance foot
    leg.body = b;
    leg.sole = sole_of(model_->bodies[b]) - centre;
    ++usable;
  }
  if (usable == 0)
    throw std::invalid_argument("odometry: no foot of model '" + model_->name + "' hangs from the IMU's body by joints");
}

// child = parent * R(about the joint's anchor and axis at the zero pose, by its angle):
// p -> R_p (a + R (p - a)) + t_p, so R_c = R_p R and t_c = R_p (a - R a) + t_p.
void Odometry::pose(const std::array<double, hal::kJointCount>& angles, Pose& out) const noexcept {
  out.rotation[torso_].setIdentity();
  out.translation[torso_].setZero();
  for (int k = 0; k < joint_order_count_; ++k) {
    const int j = joint_order_[k];
    const models::Joint& joint = model_->joints[j];
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angles[j], axis_[j]).toRotationMatrix();
    const Eigen::Matrix3d& rp = out.rotation[joint.parent];
    out.rotation[joint.child] = rp * r;
    out.translation[joint.child] = rp * (anchor_[j] - r * anchor_[j]) + out.translation[joint.parent];
  }
}

Eigen::Vector3d Odometry::sole_in_torso(int foot, const std::array<double, hal::kJointCount>& angles) const noexcept {
  if (foot < 0 || foot >= foot_count_ || legs_[foot].body < 0) return Eigen::Vector3d::Zero();
  Pose p;
  pose(angles, p);
  const int b = legs_[foot].body;
  return p.rotation[b] * legs_[foot].sole + p.translation[b];
}

Eigen::Vector3d Odometry::centre_of_mass_in_torso(const std::array<double, hal::kJointCount>& angles) const noexcept {
  Pose p;
  pose(angles, p);
  return centre_of_mass(p);
}

Eigen::Vector3d Odometry::centre_of_mass(const Pose& p) const noexcept {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t b = 0; b < model_->bodies.size(); ++b)
    if (body_mass_[b] > 0) sum += body_mass_[b] * (p.rotation[b] * body_centre_[b] + p.translation[b]);
  return mass_ > 0 ? Eigen::Vector3d(sum / mass_) : sum;
}

void Odometry::restart() noexcept {
  have_previous_ = false;
  have_offsets_ = false;
  stance_ticks_.fill(0);
  off_ticks_.fill(0);
  pressed_.fill(false);
  share_valid_ = false;
  tracking_ = false;
  started_ = false;
  yaw0_ = yaw_ = 0;
  anchor_foot_ = -1;
  upright_ticks_ = 0;
  velocity_.setZero();
  support_active_ = false;
  position_.setZero();
  segment_start_.setZero();
  path_closed_m_ = 0;
  last_sample_s_ = -1e300;
  frames_ = stance_changes_ = suspensions_ = discontinuities_ = 0;
  history_floor_.store(samples_written_, std::memory_order_release);
  x_m_.store(0, std::memory_order_relaxed);
  y_m_.store(0, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);
}

void Odometry::close_segment() noexcept {
  path_closed_m_ += (position_ - segment_start_).head<2>().norm();
  segment_start_ = position_;
}

void Odometry::suspend() noexcept {
  close_segment();
  tracking_ = false;
  anchor_foot_ = -1;
  upright_ticks_ = 0;
  ++suspensions_;
}

void Odometry::observe(const hal::Frame& frame, const hal::Command&) noexcept {
  if (reset_requested_.exchange(false, std::memory_order_acq_rel)) restart();
  ++frames_;
  // robot time, monotonic across a re-activated HAL (whose clock starts again at 0)
  double time_s = static_cast<double>(frame.timestamp_ns) * 1e-9 + time_base_s_;
  if (time_s < last_frame_s_) {
    time_base_s_ += last_frame_s_ - time_s;
    time_s = last_frame_s_;
  }
  const double dt = std::min(time_s - last_frame_s_, 0.1);  // s since the last frame
  last_frame_s_ = time_s;

  if (!frame.imu.present) {
    if (tracking_) suspend();
    have_offsets_ = false;
    publish(time_s);
    return;
  }
  std::array<double, hal::kJointCount> angles{};
  bool jump = false;
  for (int j = 0; j < hal::kJointCount; ++j) {
    const double units = frame.joints[j].position_units;
    if (have_previous_ && std::abs(units - previous_units_[j]) > config_.max_joint_jump_units) jump = true;
    previous_units_[j] = units;
    angles[j] = j < static_cast<int>(model_->joints.size()) ? model_->joints[j].angle_of(units) : 0.0;
  }
  have_previous_ = true;

  // foot switches: stance_ticks_ counts a foot's ticks down, debounced (it has lifted
  // once its switch has read off for contact_hold_ticks); pressed_: on now and the tick before
  const int feet = std::min(foot_count_, frame.foot_count);
  std::array<bool, hal::kMaxFeet> contact{};
  for (int f = 0; f < foot_count_; ++f) {
    contact[f] = f < feet && frame.foot_contact[f] && legs_[f].body >= 0;
    pressed_[f] = contact[f] && off_ticks_[f] == 0 && stance_ticks_[f] > 0;
    if (contact[f]) {
      off_ticks_[f] = 0;
      ++stance_ticks_[f];
    } else if (++off_ticks_[f] > config_.contact_hold_ticks) {
      stance_ticks_[f] = 0;
    } else if (stance_ticks_[f] > 0) {
      ++stance_ticks_[f];
    }
  }
  // the stance foot: of the feet whose switch is on, the one down longest (the current one
  // on a tie); none on: the current one while its switch is off no longer than the hold
  int stance = -1, settled = 0;
  for (int f = 0; f < foot_count_; ++f) {
    if (!contact[f]) continue;
    if (pressed_[f]) ++settled;
    if (stance < 0 || stance_ticks_[f] > stance_ticks_[stance] ||
        (stance_ticks_[f] == stance_ticks_[stance] && f == anchor_foot_))
      stance = f;
  }
  if (stance < 0 && anchor_foot_ >= 0 && stance_ticks_[anchor_foot_] > 0) stance = anchor_foot_;

  const double roll = frame.imu.orientation[0], pitch = frame.imu.orientation[1], yaw = frame.imu.orientation[2];
  yaw_ = yaw;
  const bool upright = cos_tilt(frame.imu) >= cos_fall_tilt_;
  const Eigen::Matrix3d rotation = world_rotation(roll, pitch, yaw);
  pose(angles, pose_);
  // the accelerometer's specific force (robot axes) in the world, plus gravity: the
  // torso's acceleration (inertial double support only)
  Eigen::Vector2d accel = Eigen::Vector2d::Zero();
  if (config_.double_support == DoubleSupport::inertial) {
    const Eigen::Vector3d f(frame.imu.accel[1], -frame.imu.accel[0], frame.imu.accel[2]);  // torso frame's axes
    accel = (rotation * f + Eigen::Vector3d(0, 0, model_->world.gravity)).head<2>();
  }
  std::array<Eigen::Vector3d, hal::kMaxFeet> offset{};  // each sole from the torso, world axes
  for (int f = 0; f < foot_count_; ++f) {
    const int b = legs_[f].body;
    offset[f] = b >= 0 ? Eigen::Vector3d(rotation * (pose_.rotation[b] * legs_[f].sole + pose_.translation[b]))
                       : Eigen::Vector3d::Zero();
  }

  if (!upright || stance < 0) {
    if (tracking_) suspend();
    upright_ticks_ = 0;
  } else if (!tracking_) {
    // a robot fallen or lifted is tracked again once it stands: the total is kept, the
    // stand-up's jump (a person, or the SimHal, put it back) is not counted
    if (!started_ || ++upright_ticks_ >= config_.resume_ticks) {
      tracking_ = true;
      anchor_foot_ = stance;
      velocity_.setZero();  // standing: at rest
      support_active_ = false;
      segment_start_ = position_;
      if (!started_) {
        started_ = true;
        yaw0_ = yaw;
      }
    }
  } else {
    if (stance != anchor_foot_) {
      close_segment();
      anchor_foot_ = stance;
      ++stance_changes_;
    }
    if (have_offsets_) {
      Eigen::Vector3d step = -(offset[stance] - previous_offset_[stance]);
      if (config_.double_support == DoubleSupport::inertial) {
        if (settled == 2) {
          step = inertial_step(offset, accel, dt);
        } else {
          support_active_ = false;
          if (settled > 2) {
            std::array<double, hal::kMaxFeet> w{};
            step = weighted_step(offset, rotation, w);
          }
          update_velocity(step.head<2>(), accel, dt, config_.velocity_gain);
        }
      } else if (settled > 1 && config_.double_support != DoubleSupport::longest_stance) {
        std::array<double, hal::kMaxFeet> w{};
        const Eigen::Vector3d weighted = weighted_step(offset, rotation, w);
        if (config_.double_support == DoubleSupport::centre_of_mass) {
          step = weighted;
        } else {
          int best = loaded_foot_ >= 0 && pressed_[loaded_foot_] ? loaded_foot_ : -1;
          for (int f = 0; f < foot_count_; ++f)
            if (pressed_[f] && legs_[f].body >= 0 && (best < 0 || w[f] > w[best] + 0.2)) best = f;
          loaded_foot_ = best;
          step = -(offset[best] - previous_offset_[best]);
        }
      } else {
        loaded_foot_ = -1;
        share_valid_ = false;
      }
      if (jump || step.norm() > config_.max_step_m) {
        ++discontinuities_;  // re-anchored: this tick's change is not the robot's walking
      } else {
        position_ += step;
      }
    }
  }
  previous_offset_ = offset;
  have_offsets_ = true;
  publish(time_s);
}

// The torso's velocity: the accelerometer's prediction, moved `gain` of the way towards
// the kinematics' step over the tick.
void Odometry::update_velocity(const Eigen::Vector2d& step, const Eigen::Vector2d& accel, double dt,
                               double gain) noexcept {
  if (!(dt > 0)) return;
  const Eigen::Vector2d predicted = velocity_ + accel * dt;
  velocity_ = predicted + gain * (step / dt - predicted);
}

// Two feet down: if neither slid, both give the torso's step; a foot that slides gives a
// step short by its slide. Which blend of the two is right the kinematics cannot tell; the
// accelerometer can: from the velocity the torso had when the double support began, its
// acceleration since says how far the torso moved. Of the blends w * (foot 1's summed
// steps) + (1 - w) * (foot 2's), -1 <= w <= 2 (both feet may slide the same way), the one
// nearest that displacement is the torso's travel so far in this double support; each
// tick adds its change (the sums telescope: the readings' noise does not add up within a
// double support).
Eigen::Vector3d Odometry::inertial_step(const std::array<Eigen::Vector3d, hal::kMaxFeet>& offset,
                                        const Eigen::Vector2d& accel, double dt) noexcept {
  std::array<int, 2> feet{-1, -1};
  int n = 0;
  for (int f = 0; f < foot_count_ && n < 2; ++f)
    if (legs_[f].body >= 0 && pressed_[f]) feet[n++] = f;
  if (!support_active_ || feet != support_feet_) {
    support_active_ = true;
    support_feet_ = feet;
    support_sum_.fill(Eigen::Vector3d::Zero());
    support_inertial_.setZero();
    support_applied_.setZero();
  }
  std::array<Eigen::Vector3d, 2> step{};
  for (int i = 0; i < 2; ++i) {
    step[i] = -(offset[feet[i]] - previous_offset_[feet[i]]);
    support_sum_[i] += step[i];
  }
  support_inertial_ += (velocity_ + 0.5 * accel * dt) * dt;
  const Eigen::Vector2d apart = support_sum_[0].head<2>() - support_sum_[1].head<2>();
  const double apart2 = apart.squaredNorm();
  const double w = apart2 > 1e-8
                       ? std::clamp((support_inertial_ - support_sum_[1].head<2>()).dot(apart) / apart2, -1.0, 2.0)
                       : 0.5;
  const Eigen::Vector3d travel = w * support_sum_[0] + (1 - w) * support_sum_[1];
  const Eigen::Vector3d change = travel - support_applied_;
  support_applied_ = travel;
  update_velocity((w * step[0] + (1 - w) * step[1]).head<2>(), accel, dt, config_.support_velocity_gain);
  return change;
}

// Both feet down: each foot's change weighted by its share of the weight, by the lever
// rule along the line between the soles (horizontal), the centre of mass from pose_.
Eigen::Vector3d Odometry::weighted_step(const std::array<Eigen::Vector3d, hal::kMaxFeet>& offset,
                                        const Eigen::Matrix3d& rotation,
                                        std::array<double, hal::kMaxFeet>& foot_weight) noexcept {
  // the feet down, and each one's weight: two feet by the lever rule; more (a quadruped:
  // the lever rule has no single answer), alike
  std::array<double, hal::kMaxFeet> weight{};
  std::array<int, hal::kMaxFeet> feet{};
  int n = 0;
  for (int f = 0; f < foot_count_; ++f)
    if (legs_[f].body >= 0 && pressed_[f]) feet[n++] = f;
  if (n == 2) {
    const Eigen::Vector3d com = rotation * centre_of_mass(pose_);
    const Eigen::Vector2d a = offset[feet[0]].head<2>(), b = offset[feet[1]].head<2>(), c = com.head<2>();
    const Eigen::Vector2d ab = a - b;
    const double length2 = ab.squaredNorm();
    const double share = length2 > 1e-8 ? std::clamp((c - b).dot(ab) / length2, 0.0, 1.0) : 0.5;
    // smoothed: a weight that follows the readings' noise tick by tick would keep the
    // noise from cancelling out over a stance (the sum of the changes telescopes only
    // for a steady weight)
    share_ = share_valid_ ? share_ + kShareSmoothing * (share - share_) : share;
    share_valid_ = true;
    weight[0] = share_;
    weight[1] = 1 - share_;
  } else {
    for (int i = 0; i < n; ++i) weight[i] = 1.0 / n;
  }
  Eigen::Vector3d step = Eigen::Vector3d::Zero();
  foot_weight.fill(0);
  for (int i = 0; i < n; ++i) {
    step -= weight[i] * (offset[feet[i]] - previous_offset_[feet[i]]);
    foot_weight[feet[i]] = weight[i];
  }
  return step;
}

void Odometry::publish(double time_s) noexcept {
  const double s = std::sin(yaw0_), c = std::cos(yaw0_);
  // the first tracked heading's forward and left in the world (forward -y, left +x at yaw 0)
  const double forward = position_.x() * s - position_.y() * c;
  const double lateral = position_.x() * c + position_.y() * s;
  const double path = path_closed_m_ + (position_ - segment_start_).head<2>().norm();
  forward_m_.store(forward, std::memory_order_relaxed);
  lateral_m_.store(lateral, std::memory_order_relaxed);
  path_m_.store(path, std::memory_order_relaxed);
  heading_rad_.store(started_ ? wrap_angle(yaw_ - yaw0_) : 0.0, std::memory_order_relaxed);
  time_s_.store(time_s, std::memory_order_relaxed);
  x_m_.store(position_.x(), std::memory_order_relaxed);
  y_m_.store(position_.y(), std::memory_order_relaxed);
  yaw_out_.store(yaw_, std::memory_order_relaxed);
  tracking_out_.store(tracking_, std::memory_order_relaxed);
  stance_out_.store(tracking_ ? anchor_foot_ : -1, std::memory_order_relaxed);
  frames_out_.store(frames_, std::memory_order_relaxed);
  stance_changes_out_.store(stance_changes_, std::memory_order_relaxed);
  suspensions_out_.store(suspensions_, std::memory_order_relaxed);
  discontinuities_out_.store(discontinuities_, std::memory_order_relaxed);
  if (time_s - last_sample_s_ >= config_.sample_period_s * (1 - 1e-9)) {
    last_sample_s_ = time_s;
    record_sample(time_s, forward);
  }
}

void Odometry::record_sample(double time_s, double forward_m) noexcept {
  const std::uint64_t i = samples_written_++;
  Sample& s = history_[i % kHistory];
  s.seq.store(2 * i + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  s.time_s.store(time_s, std::memory_order_relaxed);
  s.forward_m.store(forward_m, std::memory_order_relaxed);
  s.seq.store(2 * (i + 1), std::memory_order_release);
  sample_count_.store(i + 1, std::memory_order_release);
}

bool Odometry::read_sample(std::uint64_t index, double& time_s, double& forward_m) const noexcept {
  const Sample& s = history_[index % kHistory];
  const std::uint64_t before = s.seq.load(std::memory_order_acquire);
  time_s = s.time_s.load(std::memory_order_relaxed);
  forward_m = s.forward_m.load(std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_acquire);
  const std::uint64_t after = s.seq.load(std::memory_order_relaxed);
  return before == after && before == 2 * (index + 1);
}

// The oldest sample still in the ring (one slot kept free of the writer's next sample)
// and not from before the last reset.
std::uint64_t Odometry::oldest_sample(std::uint64_t count, std::uint64_t floor) noexcept {
  return std::max(floor, count > kHistory - 1 ? count - (kHistory - 1) : 0);
}

std::optional<OdometryProgress> Odometry::progress_over(double seconds) const noexcept {
  if (!(seconds >= 0)) return std::nullopt;
  const std::uint64_t count = sample_count_.load(std::memory_order_acquire);
  const std::uint64_t floor = history_floor_.load(std::memory_order_acquire);
  if (count == 0 || count <= floor) return std::nullopt;
  const std::uint64_t newest = count - 1;
  double t1 = 0, f1 = 0;
  if (!read_sample(newest, t1, f1)) return std::nullopt;
  const std::uint64_t oldest = oldest_sample(count, floor);
  const double target = t1 - seconds;
  for (std::uint64_t i = newest + 1; i-- > oldest;) {
    double t = 0, f = 0;
    if (!read_sample(i, t, f)) return std::nullopt;  // overwritten meanwhile: too old
    if (t <= target + 1e-9) return OdometryProgress{t1 - t, f1 - f};
  }
  return std::nullopt;
}

std::vector<OdometrySample> Odometry::history(double seconds, double every_s) const {
  std::vector<OdometrySample> out;
  const std::uint64_t count = sample_count_.load(std::memory_order_acquire);
  const std::uint64_t floor = history_floor_.load(std::memory_order_acquire);
  if (!(seconds >= 0) || count == 0 || count <= floor) return out;
  const std::uint64_t oldest = oldest_sample(count, floor);
  double newest_s = 0, newest_m = 0;
  if (!read_sample(count - 1, newest_s, newest_m)) return out;
  const double from_s = newest_s - seconds - 1e-9, every = std::max(every_s, config_.sample_period_s) * (1 - 1e-9);
  double last_s = -1e300;
  for (std::uint64_t i = oldest; i < count; ++i) {
    OdometrySample s;
    if (!read_sample(i, s.time_s, s.forward_m) || s.time_s < from_s) continue;
    if (s.time_s - last_s < every && i + 1 < count) continue;  // the newest is always there
    last_s = s.time_s;
    out.push_back(s);
  }
  return out;
}

OdometryMark Odometry::mark() const noexcept {
  OdometryMark m;
  m.generation = generation_.load(std::memory_order_acquire);
  m.x_m = x_m_.load(std::memory_order_relaxed);
  m.y_m = y_m_.load(std::memory_order_relaxed);
  m.yaw_rad = yaw_out_.load(std::memory_order_relaxed);
  m.time_s = time_s_.load(std::memory_order_relaxed);
  return m;
}

Travel travel_between(const OdometryMark& from, const OdometryMark& to) noexcept {
  // the robot's forward at yaw psi in the world: (sin psi, -cos psi) (forward -y at yaw
  // 0), its left (cos psi, sin psi)
  const double dx = to.x_m - from.x_m, dy = to.y_m - from.y_m;
  const double s = std::sin(from.yaw_rad), c = std::cos(from.yaw_rad);
  return Travel{dx * s - dy * c, dx * c + dy * s, std::remainder(to.yaw_rad - from.yaw_rad, 2 * std::numbers::pi)};
}

std::optional<OdometryProgress> Odometry::progress_since(const OdometryMark& mark) const noexcept {
  const OdometryMark now = this->mark();
  if (now.generation != mark.generation) return std::nullopt;
  return OdometryProgress{now.time_s - mark.time_s, travel_between(mark, now).forward_m};
}

OdometryStatus Odometry::status() const noexcept {
  OdometryStatus s;
  s.tracking = tracking_out_.load(std::memory_order_relaxed);
  s.stance_foot = stance_out_.load(std::memory_order_relaxed);
  s.forward_m = forward_m_.load(std::memory_order_relaxed);
  s.lateral_m = lateral_m_.load(std::memory_order_relaxed);
  s.heading_rad = heading_rad_.load(std::memory_order_relaxed);
  s.path_m = path_m_.load(std::memory_order_relaxed);
  s.time_s = time_s_.load(std::memory_order_relaxed);
  s.frames = frames_out_.load(std::memory_order_relaxed);
  s.stance_changes = stance_changes_out_.load(std::memory_order_relaxed);
  s.suspensions = suspensions_out_.load(std::memory_order_relaxed);
  s.discontinuities = discontinuities_out_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace regait::daemon
