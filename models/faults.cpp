// Faults on a robot: targets, validation against the model, apply, body condition.
#include "models/faults.hpp"

#include <charconv>
#include <cmath>

namespace regait::models {
namespace {

std::string in_quotes(std::string_view text) { return "'" + std::string(text) + "'"; }

std::string number(double value) {
  std::array<char, 32> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), result.ptr);
}

[[noreturn]] void refuse(const Fault& fault, const std::string& problem) {
  throw FaultError("fault " + in_quotes(to_string(fault)) + ": " + problem);
}

}  // namespace

std::vector<SensorChannel> sensor_channels(const RobotModel& model) {
  std::vector<SensorChannel> channels;
  if (const auto& imu = model.sensors.imu) {
    channels.push_back({"imu.orientation", ChannelKind::imu_orientation, -1, "rad", imu->orientation_noise});
    channels.push_back({"imu.rate", ChannelKind::imu_rate, -1, "rad/s", imu->rate_noise});
    channels.push_back({"imu.accel", ChannelKind::imu_accel, -1, "m/s²", imu->accel_noise});
  }
  if (const auto& psd = model.sensors.psd) channels.push_back({"psd", ChannelKind::psd, -1, "m", psd->noise});
  if (const auto& camera = model.sensors.camera) {
    channels.push_back({"camera", ChannelKind::camera, -1, "rad", camera->noise});
  }
  int foot = 0;
  for (const Body& body : model.bodies) {
    if (body.is_foot) channels.push_back({body.name + ".contact", ChannelKind::contact, foot++, "on/off", 0.0});
  }
  for (std::size_t j = 0; j < model.joints.size(); ++j) {
    const Joint& joint = model.joints[j];
    const int index = static_cast<int>(j);
    channels.push_back({joint.name + ".position", ChannelKind::servo_position, index, "units",
                        joint.servo.position_noise_units});
    channels.push_back({joint.name + ".load", ChannelKind::servo_load, index, "fraction of stall",
                        joint.servo.load_noise});
    channels.push_back({joint.name + ".temperature", ChannelKind::servo_temperature, index, "°C",
                        joint.servo.temperature_noise_c});
  }
  return channels;
}

int channel_index(const std::vector<SensorChannel>& channels, std::string_view name) noexcept {
  for (std::size_t i = 0; i < channels.size(); ++i)
    if (channels[i].name == name) return static_cast<int>(i);
  return -1;
}

void validate_faults(const RobotModel& model, const FaultSet& faults) {
  const std::vector<SensorChannel> channels = sensor_channels(model);
  for (const Fault& fault : faults.faults()) {
    const int joint = model.joint_index(fault.target);
    const int channel = channel_index(channels, fault.target);
    if (is_sensor_fault(fault.kind)) {
      if (channel < 0) {
        if (joint >= 0) {
          refuse(fault, in_quotes(fault.target) + " is a joint; " + std::string(fault_kind_name(fault.kind)) +
                            " applies to a sensor channel such as " + in_quotes(fault.target + ".position"));
        }
        std::string similar;
        for (const SensorChannel& ch : channels) {
          if (ch.name.rfind(fault.target + ".", 0) == 0) similar += (similar.empty() ? "" : ", ") + ch.name;
        }
        refuse(fault, "unknown sensor " + in_quotes(fault.target) + " on model " + in_quotes(model.name) +
                          (similar.empty() ? " (regait model show lists its sensor channels)"
                                           : " (its channels: " + similar + ")"));
      }
      if (fault.kind == FaultKind::sensor_noise && channels[static_cast<std::size_t>(channel)].kind == ChannelKind::contact)
        refuse(fault, in_quotes(fault.target) + " is an on/off switch: it has no Gaussian noise (use sensor_dead)");
      continue;
    }
    if (joint < 0) {
      if (channel >= 0) {
        refuse(fault, in_quotes(fault.target) + " is a sensor channel; " + std::string(fault_kind_name(fault.kind)) +
                          " applies to a joint");
      }
      refuse(fault, "unknown joint " + in_quotes(fault.target) + " on model " + in_quotes(model.name));
    }
    if (fault.kind == FaultKind::locked && !fault.params.empty()) {
      const Joint& j = model.joints[static_cast<std::size_t>(joint)];
      const double angle = j.angle_of(fault.params[0]);
      if (angle < j.lo || angle > j.hi) {
        refuse(fault, "locked position " + number(fault.params[0]) + " units (" + number(angle) +
                          " rad) is outside the joint limits [" + number(j.lo) + ", " + number(j.hi) + "] rad");
      }
    }
  }
  model.faults.with(faults);  // contradictions with the damage the model already has
}

RobotModel apply(const RobotModel& model, const FaultSet& faults) {
  validate_faults(model, faults);
  RobotModel damaged = model;
  damaged.faults = model.faults.with(faults);
  return damaged;
}

FaultSet mirror_faults(const RobotModel& model, const FaultSet& faults) {
  std::vector<Fault> mirrored;
  for (const Fault& f : faults.faults()) mirrored.push_back({mirrored_name(f.target), f.kind, f.params});
  FaultSet out(std::move(mirrored));
  validate_faults(model, out);
  return out;
}

BodyCondition body_condition(const RobotModel& model, const FaultSet& extra) {
  validate_faults(model, extra);
  const FaultSet all = model.faults.with(extra);
  const std::vector<SensorChannel> channels = sensor_channels(model);
  BodyCondition condition;
  for (std::size_t j = 0; j < model.joints.size() && j < condition.joints.size(); ++j) {
    condition.joints[j].drift_units_per_c = model.joints[j].servo.drift_units_per_c;
  }
  condition.channels.resize(channels.size());
  for (std::size_t c = 0; c < channels.size(); ++c) condition.channels[c].noise = channels[c].noise;

  for (const Fault& fault : all.faults()) {
    if (is_sensor_fault(fault.kind)) {
      ChannelCondition& ch = condition.channels[static_cast<std::size_t>(channel_index(channels, fault.target))];
      if (fault.kind == FaultKind::sensor_dead) ch.dead = true;
      if (fault.kind == FaultKind::sensor_noise) ch.noise = fault.params[0];
      continue;
    }
    JointCondition& jc = condition.joints[static_cast<std::size_t>(model.joint_index(fault.target))];
    switch (fault.kind) {
      case FaultKind::locked:
        jc.locked = true;
        if (!fault.params.empty()) jc.locked_units = fault.params[0];
        break;
      case FaultKind::limp: jc.limp = true; break;
      case FaultKind::weak: jc.torque_factor = fault.params[0]; break;
      case FaultKind::offset: jc.offset_units = fault.params[0]; break;
      case FaultKind::drift: jc.drift_units_per_c = fault.params[0]; break;
      case FaultKind::sensor_dead:
      case FaultKind::sensor_noise: break;
    }
  }
  return condition;
}

}  // namespace regait::models
