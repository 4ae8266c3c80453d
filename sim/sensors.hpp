// What the simulated robot's sensors read (docs/model-format.md, "sensors"). SimState
// computes each reading on demand from the physics state, so sensors nobody reads cost
// nothing; noise is a pure function of (noise seed, channel, tick), so a reading does
// not depend on how often or in which order channels are read.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace regait::sim {

// Hardware error flags of a servo, as a servo bus reports them.
enum ServoErrorBits : std::uint8_t {
  kServoOverheated = 1,  // shut down: at or above shutdown_c, until cooled to resume_c
  kServoOverload = 2,    // at >= 95% of its stall torque for 0.5 s or more
};

// A servo bus's present values for one joint.
struct ServoReadout {
  double position_units = 0.0;  // the servo's own position sensor: the true position minus
                                // its calibration error (offset fault, thermal drift), so a
                                // drifted servo reads its command while the joint is off
  double load = 0.0;            // signed fraction of the (effective) stall torque, -1..1
  double temperature_c = 0.0;   // °C
  std::uint8_t errors = 0;      // ServoErrorBits
};

// IMU in the robot frame: forward (-y at the start), left (+x), up (+z).
struct ImuReading {
  Eigen::Vector3d orientation = Eigen::Vector3d::Zero();  // rad: roll (about forward),
                                                          // pitch (about left), yaw (about up)
  Eigen::Vector3d rate = Eigen::Vector3d::Zero();         // rad/s about forward, left, up
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();        // m/s², specific force (reads +g up at rest)
};

struct PsdReading {
  double distance_m = 0.0;  // clamped to [min_range, max_range]
  bool in_range = false;    // something within [min_range, max_range] along the ray
};

struct CameraReading {
  bool visible = false;        // target in the field of view (in front, within both FOVs)
  double bearing_h_rad = 0.0;  // positive: target to the left of the optical axis
  double bearing_v_rad = 0.0;  // positive: target above it
  double size_rad = 0.0;       // apparent (angular) diameter of the target
};

}  // namespace regait::sim
