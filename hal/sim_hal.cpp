#include "hal/sim_hal.hpp"

#include <algorithm>
#include <cmath>

#include "models/faults.hpp"
#include "sim/sim_state.hpp"

namespace regait::hal {

namespace {
constexpr double kFallTiltRad = 1.0471975511965976;  // 60 degrees, as the evaluation's fall test
constexpr double kFallHeightFraction = 0.5;
}  // namespace

SimHal::SimHal(std::shared_ptr<const models::RobotModel> model, SimHalOptions options)
    : model_(std::move(model)), options_(options) {}

SimHal::~SimHal() = default;

// The ODE world lives from activate to deactivate, on the thread that ticks it (ODE's
// stepping data is per thread: a world must not outlive the thread that stepped it).
bool SimHal::on_configure() { return model_ != nullptr; }

bool SimHal::on_activate() {
  state_ = std::make_unique<sim::SimState>(model_);
  head_start_m_ = state_->head_position().z();
  torso_y_start_ = state_->body_position(model_->torso_body).y();
  forward_before_m_ = 0;
  fallen_ticks_ = 0;
  sequence_ = 0;
  ticks_ = 0;
  std::lock_guard lock(faults_mutex_);
  applied_ = {};  // a new world has none
  change_ = prepare(wanted_);
  faults_changed_ = !wanted_.empty();
  return true;
}

bool SimHal::on_deactivate() {
  state_.reset();
  return true;
}

bool SimHal::on_error() {
  state_.reset();
  return true;
}

void SimHal::inject(const models::FaultSet& faults) {
  std::lock_guard lock(faults_mutex_);
  models::FaultSet next = wanted_.with(faults);
  models::validate_faults(*model_, next);
  FaultChange change = prepare(next);
  wanted_ = std::move(next);
  change_ = std::move(change);  // frees what the tick handed back
  faults_changed_ = true;
}

void SimHal::clear(const models::FaultSet& faults) {
  std::lock_guard lock(faults_mutex_);
  models::FaultSet next = wanted_.without(faults);
  FaultChange change = prepare(next);
  wanted_ = std::move(next);
  change_ = std::move(change);
  faults_changed_ = true;
}

void SimHal::clear_all() {
  std::lock_guard lock(faults_mutex_);
  FaultChange change = prepare({});
  wanted_ = {};
  change_ = std::move(change);
  faults_changed_ = true;
}

models::FaultSet SimHal::injected() const {
  std::lock_guard lock(faults_mutex_);
  return wanted_;
}

SimTruth SimHal::truth() const {
  SimTruth t;
  {
    std::lock_guard lock(faults_mutex_);
    t.injected = wanted_;
  }
  t.forward_m = forward_m_.load();
  t.falls = falls_.load();
  t.stand_ups = stand_ups_.load();
  t.ticks = truth_ticks_.load();
  t.x_m = x_m_.load();
  t.y_m = y_m_.load();
  t.yaw_rad = yaw_rad_.load();
  return t;
}

// From the state's faults to `wanted`, in the steps of SimState::clear_faults then
// inject_faults: the faults no longer wanted go, then the new ones come (a sensor dying
// in the second step freezes at its reading without the faults of the first). A fault
// whose parameters changed keeps its old ones (clear it, let a tick pass, inject it
// again). A step that changes nothing is left out. Allocates: never on the tick.
SimHal::FaultChange SimHal::prepare(const models::FaultSet& wanted) const {
  FaultChange change;
  change.applied = applied_;
  try {
    models::FaultSet kept = applied_.without(applied_.without(wanted));
    if (kept != applied_) {
      change.steps[change.count].condition = models::body_condition(*model_, kept);
      change.steps[change.count].injected = kept;
      change.applied = kept;
      ++change.count;
    }
    models::FaultSet all = kept.with(wanted.without(kept));
    if (all != kept) {
      change.steps[change.count].condition = models::body_condition(*model_, all);
      change.steps[change.count].injected = all;
      change.applied = std::move(all);
      ++change.count;
    }
  } catch (const models::FaultError&) {
    // validated by inject(); the steps that fit are taken
  }
  return change;
}

// On the tick, between two steps. The lock is only tried: if another thread holds it,
// the change waits for the next tick. Nothing is allocated or freed here: the prepared
// sets and conditions are swapped with the state's.
void SimHal::apply_pending_faults() noexcept {
  std::unique_lock lock(faults_mutex_, std::try_to_lock);
  if (!lock.owns_lock() || !faults_changed_) return;
  for (int s = 0; s < change_.count; ++s)
    state_->apply_condition(change_.steps[s].injected, change_.steps[s].condition);
  if (change_.count > 0) std::swap(applied_, change_.applied);
  change_.count = 0;
  faults_changed_ = false;
}

// On the tick: the same world back at the start pose, faults and heat kept (a joint
// jammed where it stood stays jammed there: SimState::stand_up).
void SimHal::stand_up() noexcept {
  forward_before_m_ += -(state_->body_position(model_->torso_body).y() - torso_y_start_);
  state_->stand_up();
  torso_y_start_ = state_->body_position(model_->torso_body).y();
  fallen_ticks_ = 0;
  stand_ups_.fetch_add(1, std::memory_order_relaxed);
}

Status SimHal::read(Frame& frame) noexcept {
  if (!state_ || state_->diverged()) return Status::error;
  const sim::SimState& s = *state_;
  frame.sequence = ++sequence_;
  frame.timestamp_ns = static_cast<std::int64_t>(std::llround(ticks_ * 1e9 / model_->world.control_hz));
  for (int j = 0; j < kJointCount; ++j) {
    const sim::ServoReadout r = s.servo_readout(j);
    frame.joints[j] = {r.position_units, r.load, r.temperature_c, r.errors};
  }
  frame.imu.present = model_->sensors.imu.has_value();
  if (frame.imu.present) {
    const sim::ImuReading imu = s.imu();
    for (int k = 0; k < 3; ++k) {
      frame.imu.orientation[k] = imu.orientation[k];
      frame.imu.rate[k] = imu.rate[k];
      frame.imu.accel[k] = imu.accel[k];
    }
  }
  frame.foot_count = std::min(s.foot_count(), kMaxFeet);
  for (int f = 0; f < frame.foot_count; ++f) frame.foot_contact[f] = s.contact_switch(f);
  frame.psd_present = model_->sensors.psd.has_value();
  if (frame.psd_present) {
    const sim::PsdReading p = s.psd();
    frame.psd_in_range = p.in_range;
    frame.psd_distance_m = p.distance_m;
  }
  frame.camera_present = model_->sensors.camera.has_value();
  if (frame.camera_present) {
    const sim::CameraReading c = s.camera();
    frame.target_visible = c.visible;
    frame.target_bearing_h_rad = c.bearing_h_rad;
    frame.target_bearing_v_rad = c.bearing_v_rad;
    frame.target_size_rad = c.size_rad;
  }
  return Status::ok;
}

Status SimHal::write(const Command& command) noexcept {
  if (!state_) return Status::error;
  apply_pending_faults();
  sim::ServoTargets targets = command.targets;
  if (!command.torque_enabled) {
    // The simulator has no torque switch: each servo is told to stay where it is, the
    // nearest a position servo comes to letting go (docs/daemon.md).
    const auto measured = state_->measured_units();
    for (int j = 0; j < kJointCount; ++j) targets[j] = evolution::to_servo_units(measured[j]);
  }
  state_->step(targets);
  if (state_->diverged()) return Status::error;
  ++ticks_;
  truth_ticks_.store(ticks_, std::memory_order_relaxed);
  const Eigen::Vector3d torso = state_->body_position(model_->torso_body);
  forward_m_.store(forward_before_m_ - (torso.y() - torso_y_start_), std::memory_order_relaxed);
  x_m_.store(torso.x(), std::memory_order_relaxed);
  y_m_.store(torso.y(), std::memory_order_relaxed);
  yaw_rad_.store(state_->torso_yaw(), std::memory_order_relaxed);
  const bool fallen = state_->torso_tilt() > kFallTiltRad ||
                      state_->head_position().z() < kFallHeightFraction * head_start_m_;
  if (fallen) {
    if (fallen_ticks_ == 0) falls_.fetch_add(1, std::memory_order_relaxed);
    ++fallen_ticks_;
    if (options_.reset_after_fall_s > 0 &&
        fallen_ticks_ >= options_.reset_after_fall_s * model_->world.control_hz)
      stand_up();
  } else {
    fallen_ticks_ = 0;
  }
  return Status::ok;
}

}  // namespace regait::hal
