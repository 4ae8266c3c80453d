// SimState: the mutable ODE world of one simulated robot, built from an immutable
// models::RobotModel (MuJoCo's mjModel / mjData split). One SimState per evaluation;
// stepping it allocates nothing of ours (ODE reuses its step arena).
//
// The servos are position controllers with speed and torque limits, a thermal model
// (heating with load, drift, shutdown: sim/servo.hpp) and the faults of the model's
// body condition plus any injected at run time (models/faults.hpp). Sensors
// (sim/sensors.hpp) are computed when read, never by step().
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

#include "evolution/controller.hpp"
#include "models/faults.hpp"
#include "models/robot_model.hpp"
#include "sim/sensors.hpp"
#include "sim/servo.hpp"

// ODE's opaque handles, so that users of this header need not include ODE.
struct dxWorld;
struct dxBody;
struct dxGeom;
struct dxJoint;
struct dxJointGroup;
struct dJointFeedback;

namespace regait::sim {

using evolution::JointUnits;
using evolution::kJointCount;
using evolution::ServoTargets;

// Prepares ODE for use by the calling thread (process-wide init once, per-thread data
// once per thread). Every SimState constructor calls it; cheap after the first call.
void ensure_ode_ready_for_this_thread();

class SimState {
 public:
  explicit SimState(std::shared_ptr<const models::RobotModel> model);
  ~SimState();
  SimState(const SimState&) = delete;
  SimState& operator=(const SimState&) = delete;

  // One control tick: the servos track `targets` for world.substeps physics steps.
  // Never throws; a numerical blow-up sets diverged() and freezes the state.
  void step(const ServoTargets& targets) noexcept;

  const models::RobotModel& model() const noexcept { return *model_; }
  int tick() const noexcept { return tick_; }
  double time_s() const noexcept { return tick_ / model_->world.control_hz; }
  bool diverged() const noexcept { return diverged_; }

  double joint_angle(int joint) const noexcept;     // rad
  double joint_velocity(int joint) const noexcept;  // rad/s
  // Torque the servo (motor and stop) applied about the joint axis in the last step, N·m.
  double joint_torque(int joint) const noexcept;
  JointUnits measured_units() const noexcept;       // servo units, continuous
  Eigen::Vector3d body_position(int body) const noexcept;       // m, world
  Eigen::Matrix3d body_rotation(int body) const noexcept;       // body -> world
  Eigen::Vector3d body_linear_velocity(int body) const noexcept;   // m/s
  Eigen::Vector3d body_angular_velocity(int body) const noexcept;  // rad/s, world
  Eigen::Vector3d head_position() const noexcept;   // m, the model's head point
  // Lowest z of any geom of `body`, m (e.g. a foot's sole).
  double body_lowest_z(int body) const noexcept;

  // Feet (bodies with is_foot), in model order; contact as of the last step.
  int foot_count() const noexcept { return static_cast<int>(feet_.size()); }
  int foot_body(int foot) const noexcept { return feet_[foot]; }
  bool foot_in_contact(int foot) const noexcept { return foot_contact_[foot]; }

  // Torso tilt from vertical (rad) and heading: yaw of its forward (-y) axis (rad).
  double torso_tilt() const noexcept;
  double torso_yaw() const noexcept;

  // ---- servos: true state (the simulator's view) ----
  double servo_temperature(int joint) const noexcept { return thermal_[joint].temperature_c; }  // °C
  bool servo_shut_down(int joint) const noexcept { return thermal_[joint].shut_down; }
  // The servos' thermal state, to carry over to a new world of the same robot.
  const std::array<ServoThermal, kJointCount>& servo_thermal() const noexcept { return thermal_; }
  void set_servo_thermal(const std::array<ServoThermal, kJointCount>& thermal) noexcept { thermal_ = thermal; }
  // Servo units the joint is off its command by: offset fault plus thermal drift.
  double servo_error_units(int joint) const noexcept;
  // Electrical load, fraction of the effective stall torque, signed, -1..1.
  double servo_load(int joint) const noexcept;

  // ---- sensors, read on demand (sim/sensors.hpp); noise and dead channels applied ----
  // A reading of a sensor the model does not have is all zeros (not visible, not in range).
  ServoReadout servo_readout(int joint) const noexcept;
  ImuReading imu() const noexcept;
  bool contact_switch(int foot) const noexcept;
  PsdReading psd() const noexcept;        // one ray cast per call
  CameraReading camera() const noexcept;
  const std::vector<models::SensorChannel>& sensor_channels() const noexcept { return channels_; }

  // ---- faults at run time: between ticks, never during one (they allocate) ----
  // Adds faults to the injected set; validated against the model and the faults it and
  // the injected set already have (throws models::FaultError, state unchanged). A
  // sensor that dies freezes at its reading of this tick; a locked joint without a
  // position locks where it is now.
  void inject_faults(const models::FaultSet& faults);
  // Removes injected faults matching `faults` by target and kind; others are ignored
  // (the model's own faults are part of the body and stay).
  void clear_faults(const models::FaultSet& faults);
  const models::FaultSet& injected_faults() const noexcept { return injected_; }
  // The model's faults and the injected ones.
  models::FaultSet active_faults() const { return model_->faults.with(injected_); }
  const models::BodyCondition& condition() const noexcept { return condition_; }

  // ---- the same on a tick, prepared beforehand (hal::SimHal) ----
  // `injected` becomes the injected set and `condition` the condition, as inject_faults
  // and clear_faults do it (dying sensors freeze at this tick's reading, newly locked
  // joints lock), without allocating or freeing: the two are swapped with the old ones,
  // which the caller frees off the tick. `condition` must be
  // models::body_condition(model(), injected) (so `injected` fits the model).
  void apply_condition(models::FaultSet& injected, models::BodyCondition& condition) noexcept;

  // ---- starting again: a robot stood up (hal::SimHal) ----
  // Back to the state of a new SimState of this model given this one's injected faults
  // (inject_faults) and servo heat (set_servo_thermal): the bodies at rest at the start
  // pose, no contacts, tick 0, the servos driving to the start pose, sensors dead by an
  // injected fault frozen anew at the start pose, joints locked by one where they lock
  // there; the servos' heat is kept. The same readings and steps follow as from the new
  // SimState, bit for bit (tests/sim/restart_test.cpp). Allocates nothing: the start
  // pose is computed at construction (it depends on the model's own faults only).
  void restart() noexcept;
  // A robot stood up again (hal::SimHal): restart(), but a joint jammed where it stood
  // (a lock without an angle) stays jammed at that angle, not at the start pose: the
  // robot is stood up around it (the lock drives it back there within a few ticks). A
  // new SimState would lock it at the start pose, which unjammed a knee locked at 112
  // units to 96 at the first fall (a locked knee on the bus read as weak servos).
  void stand_up() noexcept;

 private:
  void build_bodies();
  void build_joints();
  void place_start_pose();
  void apply_start_pose() noexcept;
  void collide() noexcept;
  void drive_servos(const ServoTargets& targets) noexcept;
  bool finite_and_bounded() const noexcept;
  void build_scene();
  void update_servos() noexcept;
  void set_condition(models::FaultSet injected);
  // What entering `next` does from condition_: dying sensors freeze, newly locked joints lock.
  void enter_condition(const models::BodyCondition& next) noexcept;
  double noise(int channel, int component) const noexcept;
  // The channel's reading now, as up to 4 numbers (for freezing a dying sensor).
  std::array<double, 4> channel_values(int channel) const noexcept;
  double start_angle(int joint) const noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  dxWorld* world_ = nullptr;
  dxGeom* ground_ = nullptr;
  dxJointGroup* contacts_ = nullptr;
  std::vector<dxBody*> bodies_;
  std::vector<std::vector<dxGeom*>> geoms_;  // per body
  std::vector<dxJoint*> joints_;
  std::unique_ptr<dJointFeedback[]> feedback_;  // per joint, filled by every step
  std::vector<int> feet_;
  std::vector<char> foot_contact_;
  std::vector<int> foot_of_body_;  // body -> foot index or -1
  int tick_ = 0;
  bool diverged_ = false;

  // the start pose (place_start_pose), for restart()
  std::vector<Eigen::Vector3d> start_position_;  // per body, m
  std::vector<Eigen::Matrix3d> start_rotation_;  // per body
  std::array<double, kJointCount> start_angle_{};  // rad, of the model's own condition

  // servos
  models::FaultSet injected_;
  models::BodyCondition condition_;
  models::BodyCondition base_condition_;  // the model's own faults only
  std::array<ServoThermal, kJointCount> thermal_{};
  std::array<ThermalConstants, kJointCount> thermal_k_{};
  std::array<double, kJointCount> lock_angle_{};    // rad, of locked joints
  std::array<double, kJointCount> servo_goal_{};    // rad, what each servo is driving to
  std::array<double, kJointCount> fmax_{};          // N·m, the torque limit set in ODE

  // sensors
  std::vector<models::SensorChannel> channels_;
  std::vector<std::array<double, 4>> frozen_;      // per channel: its value when it died
  int imu_channel_ = -1;                            // first of the IMU's three channels
  int psd_channel_ = -1;
  int camera_channel_ = -1;
  std::vector<int> contact_channel_;                // per foot
  std::array<int, kJointCount> servo_channel_{};    // per joint: its position channel (+1 load, +2 temp)
  Eigen::Vector3d imu_velocity_ = Eigen::Vector3d::Zero();       // m/s, this tick
  Eigen::Vector3d imu_last_velocity_ = Eigen::Vector3d::Zero();  // m/s, the tick before
  dxGeom* psd_ray_ = nullptr;
  std::vector<dxGeom*> obstacles_;
};

}  // namespace regait::sim
