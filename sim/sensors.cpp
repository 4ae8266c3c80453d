// SimState's sensors, computed when read, and faults injected at run time.
#include <ode/ode.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "evolution/rng.hpp"
#include "sim/sim_state.hpp"

namespace regait::sim {

namespace {


// World axes -> robot frame (forward = -y, left = +x, up = +z): rows are the robot axes.
Eigen::Matrix3d world_to_robot() {
  Eigen::Matrix3d m;
  m << 0, -1, 0,  //
      1, 0, 0,    //
      0, 0, 1;
  return m;
}

}  // namespace

double SimState::noise(int channel, int component) const noexcept {
  const double sigma = condition_.channels[channel].noise;
  if (!(sigma > 0)) return 0.0;
  // A pure function of (seed, channel, component, tick): reading order does not matter.
  const std::uint64_t key = model_->sensors.noise_seed * 0x9E3779B97F4A7C15ULL ^
                            (static_cast<std::uint64_t>(channel) << 40) ^
                            (static_cast<std::uint64_t>(component) << 32) ^ static_cast<std::uint64_t>(tick_);
  evolution::Rng rng(key);
  return rng.normal(0.0, sigma);
}

ServoReadout SimState::servo_readout(int joint) const noexcept {
  const int channel = servo_channel_[joint];
  ServoReadout r;
  const auto value = [&](int c, double live) {
    return condition_.channels[c].dead ? frozen_[c][0] : live + noise(c, 0);
  };
  const models::Joint& j = model_->joints[joint];
  r.position_units = value(channel, j.units_of(joint_angle(joint)) - servo_error_units(joint));
  r.load = value(channel + 1, servo_load(joint));
  r.temperature_c = value(channel + 2, thermal_[joint].temperature_c);
  if (thermal_[joint].shut_down) r.errors |= kServoOverheated;
  if (overloaded(thermal_[joint], thermal_k_[joint])) r.errors |= kServoOverload;
  return r;
}

ImuReading SimState::imu() const noexcept {
  ImuReading r;
  if (!model_->sensors.imu) return r;
  const int body = model_->sensors.imu->body;
  const Eigen::Matrix3d p = world_to_robot();
  const Eigen::Matrix3d rot = p * body_rotation(body) * p.transpose();  // robot frame, body -> start
  Eigen::Vector3d values[3];
  values[0] = {std::atan2(rot(2, 1), rot(2, 2)), std::asin(std::clamp(-rot(2, 0), -1.0, 1.0)),
               std::atan2(rot(1, 0), rot(0, 0))};
  const Eigen::Matrix3d to_body = p * body_rotation(body).transpose();  // world -> body, robot axes
  values[1] = to_body * body_angular_velocity(body);
  const Eigen::Vector3d accel = (imu_velocity_ - imu_last_velocity_) * model_->world.control_hz;
  values[2] = to_body * (accel - Eigen::Vector3d(0, 0, model_->world.gravity));
  for (int c = 0; c < 3; ++c) {
    const int channel = imu_channel_ + c;
    for (int i = 0; i < 3; ++i) {
      values[c][i] = condition_.channels[channel].dead ? frozen_[channel][i] : values[c][i] + noise(channel, i);
    }
  }
  r.orientation = values[0];
  r.rate = values[1];
  r.accel = values[2];
  return r;
}

bool SimState::contact_switch(int foot) const noexcept {
  const int channel = contact_channel_[foot];
  return condition_.channels[channel].dead ? frozen_[channel][0] != 0 : foot_contact_[foot] != 0;
}

PsdReading SimState::psd() const noexcept {
  PsdReading r;
  if (!model_->sensors.psd) return r;
  if (condition_.channels[psd_channel_].dead) {
    r.distance_m = frozen_[psd_channel_][0];
    r.in_range = frozen_[psd_channel_][1] != 0;
    return r;
  }
  const models::Psd& psd = *model_->sensors.psd;
  const Eigen::Matrix3d rot = body_rotation(psd.body);
  const Eigen::Vector3d origin = body_position(psd.body) + rot * psd.offset;
  const Eigen::Vector3d direction = rot * psd.direction;
  dGeomRaySet(psd_ray_, origin.x(), origin.y(), origin.z(), direction.x(), direction.y(), direction.z());
  double nearest = std::numeric_limits<double>::infinity();
  dContactGeom hit;
  const auto cast = [&](dGeomID geom) {
    if (dCollide(psd_ray_, geom, 1, &hit, sizeof(dContactGeom)) > 0) nearest = std::min(nearest, double(hit.depth));
  };
  cast(ground_);
  for (dGeomID obstacle : obstacles_) cast(obstacle);
  for (std::size_t b = 0; b < geoms_.size(); ++b) {
    if (static_cast<int>(b) == psd.body) continue;  // the sensor looks out of its own body
    for (dGeomID g : geoms_[b]) cast(g);
  }
  r.in_range = nearest >= psd.min_range && nearest <= psd.max_range;
  const double distance = r.in_range ? nearest + noise(psd_channel_, 0) : (nearest < psd.min_range ? psd.min_range : psd.max_range);
  r.distance_m = std::clamp(distance, psd.min_range, psd.max_range);
  return r;
}

CameraReading SimState::camera() const noexcept {
  CameraReading r;
  if (!model_->sensors.camera || !model_->scene.target) return r;
  if (condition_.channels[camera_channel_].dead) {
    const auto& f = frozen_[camera_channel_];
    return {f[0] != 0, f[1], f[2], f[3]};
  }
  const models::Camera& cam = *model_->sensors.camera;
  const Eigen::Matrix3d rot = body_rotation(cam.body);
  const Eigen::Vector3d eye = body_position(cam.body) + rot * cam.offset;
  const Eigen::Vector3d forward = rot * cam.direction;
  const Eigen::Vector3d up = rot * cam.up;
  const Eigen::Vector3d left = up.cross(forward);
  const Eigen::Vector3d to_target = model_->scene.target->position - eye;
  const double ahead = to_target.dot(forward);
  if (!(ahead > 0)) return r;
  // Pinhole: the image coordinates are the tangents of the bearings.
  const double x = to_target.dot(left) / ahead;
  const double y = to_target.dot(up) / ahead;
  if (std::abs(x) > std::tan(cam.hfov / 2) || std::abs(y) > std::tan(cam.vfov / 2)) return r;
  r.visible = true;
  r.bearing_h_rad = std::atan(x) + noise(camera_channel_, 0);
  r.bearing_v_rad = std::atan(y) + noise(camera_channel_, 1);
  const double distance = to_target.norm();
  r.size_rad = 2 * std::asin(std::min(1.0, model_->scene.target->radius / distance));
  return r;
}

std::array<double, 4> SimState::channel_values(int channel) const noexcept {
  const models::SensorChannel& ch = channels_[static_cast<std::size_t>(channel)];
  std::array<double, 4> v{};
  switch (ch.kind) {
    case models::ChannelKind::imu_orientation:
    case models::ChannelKind::imu_rate:
    case models::ChannelKind::imu_accel: {
      const ImuReading r = imu();
      const Eigen::Vector3d& part = ch.kind == models::ChannelKind::imu_orientation ? r.orientation
                                    : ch.kind == models::ChannelKind::imu_rate      ? r.rate
                                                                                    : r.accel;
      v = {part.x(), part.y(), part.z(), 0};
      break;
    }
    case models::ChannelKind::psd: {
      const PsdReading r = psd();
      v = {r.distance_m, r.in_range ? 1.0 : 0.0, 0, 0};
      break;
    }
    case models::ChannelKind::camera: {
      const CameraReading r = camera();
      v = {r.visible ? 1.0 : 0.0, r.bearing_h_rad, r.bearing_v_rad, r.size_rad};
      break;
    }
    case models::ChannelKind::contact: v[0] = contact_switch(ch.index) ? 1 : 0; break;
    case models::ChannelKind::servo_position: v[0] = servo_readout(ch.index).position_units; break;
    case models::ChannelKind::servo_load: v[0] = servo_readout(ch.index).load; break;
    case models::ChannelKind::servo_temperature: v[0] = servo_readout(ch.index).temperature_c; break;
  }
  return v;
}

void SimState::enter_condition(const models::BodyCondition& next) noexcept {
  // Sensors dying now freeze at what they read this tick, under the old condition.
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    if (next.channels[c].dead && !condition_.channels[c].dead) frozen_[c] = channel_values(static_cast<int>(c));
  }
  for (int k = 0; k < kJointCount; ++k) {
    const models::JointCondition& c = next.joints[k];
    if (!c.locked) continue;
    const double before = condition_.joints[k].locked_units;
    const bool same_lock = condition_.joints[k].locked &&
                           (c.locked_units == before || (std::isnan(c.locked_units) && std::isnan(before)));
    const bool newly = !same_lock;
    if (!newly) continue;
    const models::Joint& j = model_->joints[k];
    lock_angle_[k] = std::isnan(c.locked_units) ? joint_angle(k) : std::clamp(j.angle_of(c.locked_units), j.lo, j.hi);
  }
}

void SimState::apply_condition(models::FaultSet& injected, models::BodyCondition& condition) noexcept {
  enter_condition(condition);
  std::swap(condition_, condition);
  std::swap(injected_, injected);
}

void SimState::set_condition(models::FaultSet injected) {
  models::BodyCondition next = models::body_condition(*model_, injected);  // throws if it does not fit
  apply_condition(injected, next);
}  // the old condition and set go with `next` and `injected`

void SimState::inject_faults(const models::FaultSet& faults) { set_condition(injected_.with(faults)); }

void SimState::clear_faults(const models::FaultSet& faults) { set_condition(injected_.without(faults)); }

}  // namespace regait::sim
