// Faults on a robot: which targets a model has (joints and sensor channels), whether a
// FaultSet fits it, apply(RobotModel, FaultSet) -> RobotModel, and what the faults do to
// each joint and channel (the BodyCondition the simulator runs). docs/faults.md.
#pragma once

#include <array>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "models/fault_set.hpp"
#include "models/robot_model.hpp"

namespace regait::models {

enum class ChannelKind {
  imu_orientation,    // rad: roll, pitch, yaw
  imu_rate,           // rad/s: about forward, left, up
  imu_accel,          // m/s²: specific force along forward, left, up
  psd,                // m
  camera,             // rad: bearings (horizontal, vertical)
  contact,            // foot switch, on/off (no Gaussian noise)
  servo_position,     // servo units
  servo_load,         // fraction of stall torque
  servo_temperature,  // °C
};

// One readable sensor channel, the target name of sensor faults.
struct SensorChannel {
  std::string name;     // "imu.orientation", "psd", "camera", "foot_l.contact", "knee_l.position"
  ChannelKind kind;
  int index = -1;       // foot (contact) or joint (servo_*) index; -1 otherwise
  std::string_view unit;
  double noise = 0.0;   // the model's sigma for it, in `unit`
};

// Every channel of `model`, in a fixed order: IMU (orientation, rate, accel), psd,
// camera (those the model has), a contact switch per foot in body order, then per joint
// in joint order its position, load and temperature.
std::vector<SensorChannel> sensor_channels(const RobotModel& model);
// Index into sensor_channels(model) of the channel `name`, or -1.
int channel_index(const std::vector<SensorChannel>& channels, std::string_view name) noexcept;

// Throws FaultError if a fault of `faults` does not fit `model`: an unknown joint or
// sensor, a joint fault on a sensor (or back), a locked position outside the joint's
// limits, noise on a switch, or a contradiction with the faults the model already has.
void validate_faults(const RobotModel& model, const FaultSet& faults);

// The damaged body: `model` with `faults` added to model.faults (validated as above).
// Pure; content_hash(apply(m, f)) names the body condition.
RobotModel apply(const RobotModel& model, const FaultSet& faults);

// The mirror image of `faults`: each on the part of the other side (mirrored_name), with
// the same parameters (servo units and factors are the same on both sides: a joint's
// direction in the model makes its units mirror its partner's). Throws FaultError if a
// mirrored target is not on `model`.
FaultSet mirror_faults(const RobotModel& model, const FaultSet& faults);

// What the faults do to one joint's servo.
struct JointCondition {
  bool limp = false;
  bool locked = false;
  double locked_units = std::numeric_limits<double>::quiet_NaN();  // NaN: where it is
  double torque_factor = 1.0;     // weak
  double offset_units = 0.0;      // reached = command + offset (+ thermal drift)
  double drift_units_per_c = 0.0; // the servo's coefficient, or the drift fault's
};

// What the faults do to one sensor channel.
struct ChannelCondition {
  double noise = 0.0;  // sigma in the channel's unit
  bool dead = false;

  bool operator==(const ChannelCondition&) const = default;
};

struct BodyCondition {
  std::array<JointCondition, kJointCount> joints{};
  std::vector<ChannelCondition> channels;  // indexed like sensor_channels(model)
};

// The condition of `model` with its own faults and `extra` (validated; throws FaultError).
BodyCondition body_condition(const RobotModel& model, const FaultSet& extra = {});

}  // namespace regait::models
