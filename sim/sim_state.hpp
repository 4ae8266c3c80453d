// SimState: the mutable ODE world of one simulated robot, built from an immutable
// models::RobotModel (MuJoCo's mjModel / mjData split). One SimState per evaluation;
// stepping it allocates nothing of ours (ODE reuses its step arena).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

#include "evolution/controller.hpp"
#include "models/robot_model.hpp"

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

 private:
  void build_bodies();
  void build_joints();
  void place_start_pose();
  void collide() noexcept;
  void drive_servos(const ServoTargets& targets) noexcept;
  bool finite_and_bounded() const noexcept;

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
};

}  // namespace regait::sim
