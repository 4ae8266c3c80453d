// What crosses the hardware boundary once per control tick: a Frame read from the robot
// and a Command written to it. Plain fixed-size values (no allocation on the tick path).
// A Frame holds only what a real servo bus and the robot's sensors report; nothing in
// it says which faults the body has (DESIGN.md section 2; docs/daemon.md).
#pragma once

#include <array>
#include <cstdint>

#include "models/joint_count.hpp"

namespace regait::hal {

inline constexpr int kJointCount = models::kJointCount;
inline constexpr int kMaxFeet = 4;

// Hardware error flags of one servo (as sim::ServoErrorBits and a Dynamixel bus report;
// the SimHal sets the first two, the Dynamixel backend any: hal/dynamixel/dynamixel_hal.hpp).
enum JointErrorBits : std::uint8_t {
  kJointOverheated = 1,       // shut down by its thermal protection
  kJointOverload = 2,         // at its torque limit for 0.5 s or more
  kJointInputVoltage = 4,     // supply outside the servo's voltage limits
  kJointElectricalShock = 8,  // electrical shock on its circuit, or too little power
  kJointMotorEncoder = 16,    // its encoder failed
  kJointNoReply = 32,         // it did not answer this tick: the reading is its last one
  kJointTorqueOff = 64,       // its torque is off (a shutdown, or rebooting)
};

struct JointReading {
  double position_units = 0.0;  // servo units 0..255, continuous, as the servo measures it
  double load = 0.0;            // signed fraction of the servo's stall torque, -1..1
  double temperature_c = 0.0;   // °C
  std::uint8_t errors = 0;      // JointErrorBits
};

struct ImuFrame {
  bool present = false;
  std::array<double, 3> orientation{};  // rad: roll (about forward), pitch (about left), yaw
  std::array<double, 3> rate{};         // rad/s about forward, left, up
  std::array<double, 3> accel{};        // m/s², specific force (+g up at rest)
};

struct Frame {
  std::uint64_t sequence = 0;      // frames read since the backend was activated, from 1
  std::int64_t timestamp_ns = 0;   // ns, the backend's clock (SimHal: simulated time)
  std::array<JointReading, kJointCount> joints{};
  ImuFrame imu;
  int foot_count = 0;
  std::array<bool, kMaxFeet> foot_contact{};  // foot switches, model order
  bool psd_present = false;
  bool psd_in_range = false;
  double psd_distance_m = 0.0;     // m
  bool camera_present = false;
  bool target_visible = false;
  double target_bearing_h_rad = 0.0;  // rad, positive: target to the left
  double target_bearing_v_rad = 0.0;  // rad, positive: above the optical axis
  double target_size_rad = 0.0;       // rad, apparent diameter
};

struct Command {
  std::array<std::uint8_t, kJointCount> targets{};  // servo units 0..255
  bool torque_enabled = true;                       // false: every servo limp (torque off)
};

}  // namespace regait::hal
