#include "sim/sim_state.hpp"

#include <ode/ode.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <queue>

namespace regait::sim {

namespace {

// Bounds beyond which a robot of this size can only be a numerical blow-up.
constexpr double kMaxLinearSpeed = 50.0;    // m/s
constexpr double kMaxAngularSpeed = 500.0;  // rad/s
constexpr double kMaxDistance = 100.0;      // m from the origin

Eigen::Vector3d to_eigen(const dReal* v) { return {v[0], v[1], v[2]}; }

// The rotation matrix ODE stores (3x4, row-major, padded) as Eigen.
Eigen::Matrix3d rotation_of(const dReal* r) {
  Eigen::Matrix3d m;
  m << r[0], r[1], r[2], r[4], r[5], r[6], r[8], r[9], r[10];
  return m;
}

void to_ode(const Eigen::Matrix3d& m, dMatrix3 r) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r[i * 4 + j] = m(i, j);
    r[i * 4 + 3] = 0;
  }
}

// Lowest z of a geom with the given world pose.
double lowest_z(const models::Shape& shape, const Eigen::Vector3d& centre,
                const Eigen::Matrix3d& rot) {
  switch (shape.kind) {
    case models::ShapeKind::sphere:
      return centre.z() - shape.size.x();
    case models::ShapeKind::capsule: {
      const Eigen::Vector3d half_axis = rot.col(2) * (shape.size.y() / 2);
      return std::min(centre.z() - half_axis.z(), centre.z() + half_axis.z()) - shape.size.x();
    }
    case models::ShapeKind::box: {
      const Eigen::Vector3d half = shape.size / 2;
      // The lowest corner: each axis contributes |rot_zk| * half_k downwards.
      return centre.z() - (std::abs(rot(2, 0)) * half.x() + std::abs(rot(2, 1)) * half.y() +
                           std::abs(rot(2, 2)) * half.z());
    }
  }
  return centre.z();
}

dGeomID create_geom(const models::Shape& shape) {
  switch (shape.kind) {
    case models::ShapeKind::box:
      return dCreateBox(nullptr, shape.size.x(), shape.size.y(), shape.size.z());
    case models::ShapeKind::capsule:
      return dCreateCapsule(nullptr, shape.size.x(), shape.size.y());
    case models::ShapeKind::sphere:
      return dCreateSphere(nullptr, shape.size.x());
  }
  return nullptr;
}

}  // namespace

namespace {

// ODE's default step threading is one process-wide object that is not safe to use from
// several threads at once; each thread gets its own self-threaded implementation.
class ThreadStepper {
 public:
  ThreadStepper() : impl_(dThreadingAllocateSelfThreadedImplementation()) {}
  ~ThreadStepper() { dThreadingFreeImplementation(impl_); }
  ThreadStepper(const ThreadStepper&) = delete;
  ThreadStepper& operator=(const ThreadStepper&) = delete;
  void attach(dWorldID world) const {
    dWorldSetStepThreadingImplementation(world, dThreadingImplementationGetFunctions(impl_), impl_);
  }

 private:
  dThreadingImplementationID impl_;
};

constexpr unsigned kStepMemoryBytes = 1u << 20;

const ThreadStepper& this_thread_stepper() {
  thread_local ThreadStepper stepper;
  return stepper;
}

}  // namespace

void ensure_ode_ready_for_this_thread() {
  static std::once_flag process_once;
  std::call_once(process_once, [] { dInitODE2(0); });
  thread_local bool thread_ready = false;
  if (!thread_ready) {
    dAllocateODEDataForThread(dAllocateMaskAll);
    thread_ready = true;
  }
}

SimState::SimState(std::shared_ptr<const models::RobotModel> model) : model_(std::move(model)) {
  ensure_ode_ready_for_this_thread();
  const models::World& w = model_->world;
  world_ = dWorldCreate();
  this_thread_stepper().attach(world_);
  dWorldSetGravity(world_, 0, 0, w.gravity);
  dWorldSetERP(world_, w.erp);
  dWorldSetCFM(world_, w.cfm);
  dWorldSetQuickStepNumIterations(world_, w.quickstep_iterations);
  dWorldSetAutoDisableFlag(world_, 0);
  // The step's working memory at once for any number of contacts this robot can have:
  // ODE reallocates it whenever a step needs more than ever before (a robot lying in a
  // new way), which on the tick is an allocation (measured: at most 205 KB with every
  // geom on the floor; the default reservation is 64 KB).
  dWorldStepReserveInfo reserve{sizeof(dWorldStepReserveInfo), dWORLDSTEP_RESERVEFACTOR_DEFAULT, kStepMemoryBytes};
  dWorldSetStepMemoryReservationPolicy(world_, &reserve);
  ground_ = dCreatePlane(nullptr, 0, 0, 1, 0);
  contacts_ = dJointGroupCreate(0);

  // The body condition first: faults decide the start angles and torque limits.
  condition_ = models::body_condition(*model_);
  base_condition_ = condition_;
  channels_ = models::sensor_channels(*model_);
  frozen_.assign(channels_.size(), {});
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const auto& ch = channels_[c];
    const int index = static_cast<int>(c);
    switch (ch.kind) {
      case models::ChannelKind::imu_orientation: imu_channel_ = index; break;
      case models::ChannelKind::psd: psd_channel_ = index; break;
      case models::ChannelKind::camera: camera_channel_ = index; break;
      case models::ChannelKind::contact: contact_channel_.push_back(index); break;
      case models::ChannelKind::servo_position: servo_channel_[ch.index] = index; break;
      default: break;
    }
  }
  const double tick_s = 1.0 / w.control_hz;
  for (int k = 0; k < kJointCount; ++k) {
    const models::Servo& servo = model_->joints[k].servo;
    thermal_[k].temperature_c = w.ambient_c;
    thermal_k_[k] = thermal_constants(servo, tick_s);
  }

  build_bodies();
  build_joints();
  build_scene();
  place_start_pose();
  for (int k = 0; k < kJointCount; ++k) {
    start_angle_[k] = start_angle(k);
    lock_angle_[k] = start_angle_[k];
    servo_goal_[k] = start_angle_[k];
  }
  // Channels dead from the start read their start value for ever.
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    if (condition_.channels[c].dead) {
      condition_.channels[c].dead = false;
      frozen_[c] = channel_values(static_cast<int>(c));
      condition_.channels[c].dead = true;
    }
  }
}

double SimState::start_angle(int joint) const noexcept {
  const models::Joint& j = model_->joints[joint];
  const models::JointCondition& c = condition_.joints[joint];
  const double units = c.locked && !std::isnan(c.locked_units) ? c.locked_units : j.start_units + c.offset_units;
  return std::clamp(j.angle_of(units), j.lo, j.hi);
}

void SimState::build_scene() {
  for (const models::Obstacle& o : model_->scene.obstacles) {
    dGeomID box = dCreateBox(nullptr, o.size.x(), o.size.y(), o.size.z());
    dGeomSetPosition(box, o.position.x(), o.position.y(), o.position.z());
    obstacles_.push_back(box);
  }
  if (model_->sensors.psd) psd_ray_ = dCreateRay(nullptr, model_->sensors.psd->max_range);
}

SimState::~SimState() {
  for (auto& body_geoms : geoms_)
    for (dGeomID g : body_geoms) dGeomDestroy(g);
  dGeomDestroy(ground_);
  for (dGeomID g : obstacles_) dGeomDestroy(g);
  if (psd_ray_ != nullptr) dGeomDestroy(psd_ray_);
  dJointGroupDestroy(contacts_);
  dWorldDestroy(world_);  // destroys bodies and joints
}

void SimState::build_bodies() {
  const auto& bodies = model_->bodies;
  // Servo rotor inertia reflected through the gearbox, felt by the child link about
  // the joint axis. It also conditions the light links for the solver (PHYSICS-FACTS).
  std::vector<Eigen::Matrix3d> rotor(bodies.size(), Eigen::Matrix3d::Zero());
  for (const auto& joint : model_->joints)
    rotor[joint.child] += joint.servo.rotor_inertia * joint.axis * joint.axis.transpose();

  foot_of_body_.assign(bodies.size(), -1);
  geoms_.resize(bodies.size());
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const models::Body& b = bodies[i];
    dBodyID body = dBodyCreate(world_);
    dMass mass;
    switch (b.shape.kind) {
      case models::ShapeKind::box:
        dMassSetBoxTotal(&mass, b.mass, b.shape.size.x(), b.shape.size.y(), b.shape.size.z());
        break;
      case models::ShapeKind::capsule:
        dMassSetCapsuleTotal(&mass, b.mass, 3, b.shape.size.x(), b.shape.size.y());
        break;
      case models::ShapeKind::sphere:
        dMassSetSphereTotal(&mass, b.mass, b.shape.size.x());
        break;
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) mass.I[r * 4 + c] += rotor[i](r, c);
    dBodySetMass(body, &mass);
    dBodySetPosition(body, b.position.x(), b.position.y(), b.position.z());
    bodies_.push_back(body);

    auto attach = [&](const models::Shape& shape) {
      dGeomID g = create_geom(shape);
      dGeomSetBody(g, body);
      if (!shape.offset.isZero()) dGeomSetOffsetPosition(g, shape.offset.x(), shape.offset.y(), shape.offset.z());
      geoms_[i].push_back(g);
    };
    attach(b.shape);
    for (const auto& extra : b.extra_geoms) attach(extra);
    if (b.is_foot) {
      foot_of_body_[i] = static_cast<int>(feet_.size());
      feet_.push_back(static_cast<int>(i));
    }
  }
  foot_contact_.assign(feet_.size(), 0);
}

void SimState::build_joints() {
  feedback_ = std::make_unique<dJointFeedback[]>(model_->joints.size());
  for (const auto& j : model_->joints) {
    dJointID joint = dJointCreateHinge(world_, nullptr);
    dJointSetFeedback(joint, &feedback_[joints_.size()]);
    dJointAttach(joint, bodies_[j.parent], bodies_[j.child]);
    dJointSetHingeAnchor(joint, j.anchor.x(), j.anchor.y(), j.anchor.z());
    // ODE measures a hinge's angle as the parent's rotation relative to the child; the
    // model's angles are the child's rotation about the axis, so ODE gets the axis reversed.
    dJointSetHingeAxis(joint, -j.axis.x(), -j.axis.y(), -j.axis.z());
    dJointSetHingeParam(joint, dParamLoStop, j.lo);
    dJointSetHingeParam(joint, dParamHiStop, j.hi);
    dJointSetHingeParam(joint, dParamFMax, 0);
    dJointSetHingeParam(joint, dParamVel, 0);
    fmax_[joints_.size()] = 0;  // drive_servos sets the limit of the servo's condition
    joints_.push_back(joint);
  }
}

// The model is given at zero joint angles. Rotate each child subtree about its joint
// (parents first) to the start pose's angles, then rest the lowest point on the ground.
// The hinges were created at zero pose, so ODE reads these angles from now on.
void SimState::place_start_pose() {
  const auto& bodies = model_->bodies;
  const auto& joints = model_->joints;
  const std::size_t n = bodies.size();
  std::vector<Eigen::Vector3d> pos(n);
  std::vector<Eigen::Matrix3d> rot(n, Eigen::Matrix3d::Identity());
  for (std::size_t i = 0; i < n; ++i) pos[i] = bodies[i].position;
  std::vector<Eigen::Vector3d> anchor(joints.size()), axis(joints.size());
  std::vector<std::vector<int>> child_joints(n);
  for (std::size_t k = 0; k < joints.size(); ++k) {
    anchor[k] = joints[k].anchor;
    axis[k] = joints[k].axis;
    child_joints[joints[k].parent].push_back(static_cast<int>(k));
  }
  // Bodies of the subtree under `body`, itself included.
  auto subtree = [&](int body) {
    std::vector<int> out{body};
    for (std::size_t q = 0; q < out.size(); ++q)
      for (int k : child_joints[out[q]]) out.push_back(joints[k].child);
    return out;
  };
  // Parents before children: breadth-first from the root (the body no joint moves).
  std::vector<char> is_child(n, 0);
  for (const auto& j : joints) is_child[j.child] = 1;
  std::queue<int> order;
  for (std::size_t i = 0; i < n; ++i)
    if (!is_child[i]) order.push(static_cast<int>(i));
  while (!order.empty()) {
    const int body = order.front();
    order.pop();
    for (int k : child_joints[body]) {
      const double angle = start_angle(k);
      const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, axis[k]).toRotationMatrix();
      const Eigen::Vector3d a = anchor[k];
      for (int b : subtree(joints[k].child)) {
        pos[b] = a + r * (pos[b] - a);
        rot[b] = r * rot[b];
        for (int kk : child_joints[b]) {
          anchor[kk] = a + r * (anchor[kk] - a);
          axis[kk] = r * axis[kk];
        }
      }
      order.push(joints[k].child);
    }
  }
  double min_z = 1e9;
  for (std::size_t i = 0; i < n; ++i) {
    auto visit = [&](const models::Shape& s) {
      min_z = std::min(min_z, lowest_z(s, pos[i] + rot[i] * s.offset, rot[i]));
    };
    visit(bodies[i].shape);
    for (const auto& g : bodies[i].extra_geoms) visit(g);
  }
  for (std::size_t i = 0; i < n; ++i) pos[i].z() -= min_z;
  start_position_ = std::move(pos);
  start_rotation_ = std::move(rot);
  apply_start_pose();
}

// The bodies at the start pose, at rest.
void SimState::apply_start_pose() noexcept {
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    const Eigen::Vector3d& p = start_position_[i];
    dBodySetPosition(bodies_[i], p.x(), p.y(), p.z());
    dMatrix3 r;
    to_ode(start_rotation_[i], r);
    dBodySetRotation(bodies_[i], r);
    dBodySetLinearVel(bodies_[i], 0, 0, 0);
    dBodySetAngularVel(bodies_[i], 0, 0, 0);
    dBodySetForce(bodies_[i], 0, 0, 0);
    dBodySetTorque(bodies_[i], 0, 0, 0);
  }
}

void SimState::restart() noexcept {
  dJointGroupEmpty(contacts_);
  apply_start_pose();
  std::fill(foot_contact_.begin(), foot_contact_.end(), 0);
  for (std::size_t k = 0; k < joints_.size(); ++k) {
    feedback_[k] = dJointFeedback{};
    dJointSetHingeParam(joints_[k], dParamFMax, 0);
    dJointSetHingeParam(joints_[k], dParamVel, 0);
    fmax_[k] = 0;
  }
  tick_ = 0;
  diverged_ = false;
  imu_velocity_.setZero();
  imu_last_velocity_.setZero();
  lock_angle_ = start_angle_;
  servo_goal_ = start_angle_;
  // As a new SimState: the model's dead sensors read their start value (as they have
  // all along: no condition revives them), the others nothing until they die; then
  // the injected faults appear as inject_faults makes them appear on a new SimState,
  // from the model's own condition.
  for (std::size_t c = 0; c < channels_.size(); ++c)
    if (!base_condition_.channels[c].dead) frozen_[c] = {};
  std::swap(condition_, base_condition_);
  enter_condition(base_condition_);
  std::swap(condition_, base_condition_);
}

void SimState::stand_up() noexcept {
  const auto jammed_where_it_stood = [this](int k) {
    return condition_.joints[k].locked && std::isnan(condition_.joints[k].locked_units);
  };
  std::array<bool, kJointCount> jammed{};
  for (int k = 0; k < kJointCount; ++k) jammed[k] = jammed_where_it_stood(k);
  const std::array<double, kJointCount> angles = lock_angle_;
  restart();
  for (int k = 0; k < kJointCount; ++k)
    if (jammed[k] && jammed_where_it_stood(k)) lock_angle_[k] = angles[k];
}

void SimState::collide() noexcept {
  const models::World& w = model_->world;
  dJointGroupEmpty(contacts_);
  std::fill(foot_contact_.begin(), foot_contact_.end(), 0);
  constexpr int kMaxContactBuffer = 16;
  dContact contact[kMaxContactBuffer];
  const int max_contacts = std::min(w.max_contacts, kMaxContactBuffer);
  // Contact joints between body `b` and whatever its geom `g` touches in `other`;
  // returns how many.
  auto touch = [&](std::size_t b, dGeomID g, dGeomID other) {
    const int count = dCollide(g, other, max_contacts, &contact[0].geom, sizeof(dContact));
    for (int c = 0; c < count; ++c) {
      dSurfaceParameters& s = contact[c].surface;
      s.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
      s.mu = w.friction;
      s.soft_erp = w.contact_erp;
      s.soft_cfm = w.contact_cfm;
      dJointID j = dJointCreateContact(world_, contacts_, &contact[c]);
      dJointAttach(j, bodies_[b], nullptr);
    }
    return count;
  };
  for (std::size_t b = 0; b < geoms_.size(); ++b) {
    for (dGeomID g : geoms_[b]) {
      if (touch(b, g, ground_) > 0 && foot_of_body_[b] >= 0) foot_contact_[foot_of_body_[b]] = 1;
      for (dGeomID obstacle : obstacles_) touch(b, g, obstacle);
    }
  }
}

// A jammed gearbox holds far more than any servo of this robot can push (N·m).
constexpr double kLockedTorque = 20.0;

void SimState::drive_servos(const ServoTargets& targets) noexcept {
  const auto& joints = model_->joints;
  const double ambient = model_->world.ambient_c;
  for (std::size_t k = 0; k < joints.size(); ++k) {
    const models::Joint& j = joints[k];
    const models::JointCondition& c = condition_.joints[k];
    const double angle = dJointGetHingeAngle(joints_[k]);
    // The servo drives to its command shifted by its calibration error (offset, drift).
    const double drift = c.drift_units_per_c * (thermal_[k].temperature_c - ambient);
    servo_goal_[k] = std::clamp(j.angle_of(targets[k] + c.offset_units + drift), j.lo, j.hi);
    double speed = 0;
    double fmax = 0;
    if (c.locked) {
      speed = std::clamp(j.servo.gain * (lock_angle_[k] - angle), -j.servo.max_speed, j.servo.max_speed);
      fmax = kLockedTorque;
    } else {
      speed = std::clamp(j.servo.gain * (servo_goal_[k] - angle), -j.servo.max_speed, j.servo.max_speed);
      fmax = c.limp || thermal_[k].shut_down ? 0.0 : j.servo.stall_torque * c.torque_factor;
    }
    dJointSetHingeParam(joints_[k], dParamVel, speed);
    if (fmax != fmax_[k]) {
      dJointSetHingeParam(joints_[k], dParamFMax, fmax);
      fmax_[k] = fmax;
    }
  }
}

double SimState::servo_load(int joint) const noexcept {
  const models::Joint& j = model_->joints[joint];
  const models::JointCondition& c = condition_.joints[joint];
  if (c.limp || thermal_[joint].shut_down) return 0.0;
  if (c.locked) {
    // The jammed servo's controller pushes as its position error asks, up to stall.
    const double effort = j.servo.gain * (servo_goal_[joint] - joint_angle(joint)) / j.servo.max_speed;
    return std::clamp(effort, -1.0, 1.0);
  }
  const double stall = j.servo.stall_torque * c.torque_factor;
  if (!(stall > 0)) return 0.0;
  return std::clamp(joint_torque(joint) / stall, -1.0, 1.0);
}

double SimState::servo_error_units(int joint) const noexcept {
  const models::JointCondition& c = condition_.joints[joint];
  return c.offset_units + c.drift_units_per_c * (thermal_[joint].temperature_c - model_->world.ambient_c);
}

// After each tick: the servos' temperatures, and the IMU's velocity history.
void SimState::update_servos() noexcept {
  // Always, not only for servos that heat: the overload flag needs the load history.
  const double ambient = model_->world.ambient_c;
  for (int k = 0; k < kJointCount; ++k) {
    thermal_step(model_->joints[k].servo, thermal_k_[k], ambient, std::abs(servo_load(k)), thermal_[k]);
  }
  if (model_->sensors.imu) {
    imu_last_velocity_ = imu_velocity_;
    imu_velocity_ = body_linear_velocity(model_->sensors.imu->body);
  }
}

void SimState::step(const ServoTargets& targets) noexcept {
  if (diverged_) return;
  const models::World& w = model_->world;
  const double dt = 1.0 / (w.control_hz * w.substeps);
  for (int s = 0; s < w.substeps; ++s) {
    drive_servos(targets);
    collide();
    if (w.stepper == models::StepperKind::dantzig)
      dWorldStep(world_, dt);
    else
      dWorldQuickStep(world_, dt);
    if (!finite_and_bounded()) {
      diverged_ = true;
      return;
    }
  }
  update_servos();
  ++tick_;
}

bool SimState::finite_and_bounded() const noexcept {
  for (dBodyID b : bodies_) {
    const Eigen::Vector3d p = to_eigen(dBodyGetPosition(b));
    const Eigen::Vector3d v = to_eigen(dBodyGetLinearVel(b));
    const Eigen::Vector3d w = to_eigen(dBodyGetAngularVel(b));
    if (!p.allFinite() || !v.allFinite() || !w.allFinite()) return false;
    if (p.norm() > kMaxDistance || v.norm() > kMaxLinearSpeed || w.norm() > kMaxAngularSpeed)
      return false;
  }
  return true;
}

double SimState::joint_angle(int joint) const noexcept { return dJointGetHingeAngle(joints_[joint]); }
double SimState::joint_velocity(int joint) const noexcept {
  return dJointGetHingeAngleRate(joints_[joint]);
}

double SimState::joint_torque(int joint) const noexcept {
  // The hinge's own rows transmit no torque about its axis, so the axial part of the
  // wrench on the child, taken about the anchor, is the servo's (motor and stops).
  const dJointFeedback& f = feedback_[joint];
  dVector3 anchor;
  dJointGetHingeAnchor(joints_[joint], anchor);
  dVector3 axis;
  dJointGetHingeAxis(joints_[joint], axis);
  const Eigen::Vector3d lever = to_eigen(anchor) - body_position(model_->joints[joint].child);
  const Eigen::Vector3d about_anchor = to_eigen(f.t2) - lever.cross(to_eigen(f.f2));
  // ODE's axis is the model's reversed (build_joints).
  return -about_anchor.dot(to_eigen(axis));
}

JointUnits SimState::measured_units() const noexcept {
  JointUnits units{};
  for (int k = 0; k < kJointCount; ++k) units[k] = model_->joints[k].units_of(joint_angle(k));
  return units;
}

Eigen::Vector3d SimState::body_position(int body) const noexcept {
  return to_eigen(dBodyGetPosition(bodies_[body]));
}
Eigen::Matrix3d SimState::body_rotation(int body) const noexcept {
  return rotation_of(dBodyGetRotation(bodies_[body]));
}
Eigen::Vector3d SimState::body_linear_velocity(int body) const noexcept {
  return to_eigen(dBodyGetLinearVel(bodies_[body]));
}
Eigen::Vector3d SimState::body_angular_velocity(int body) const noexcept {
  return to_eigen(dBodyGetAngularVel(bodies_[body]));
}

Eigen::Vector3d SimState::head_position() const noexcept {
  return body_position(model_->head_body) + body_rotation(model_->head_body) * model_->head_offset;
}

double SimState::body_lowest_z(int body) const noexcept {
  const Eigen::Vector3d p = body_position(body);
  const Eigen::Matrix3d r = body_rotation(body);
  const models::Body& b = model_->bodies[body];
  double z = lowest_z(b.shape, p + r * b.shape.offset, r);
  for (const auto& g : b.extra_geoms) z = std::min(z, lowest_z(g, p + r * g.offset, r));
  return z;
}

double SimState::torso_tilt() const noexcept {
  const double up_z = body_rotation(model_->torso_body)(2, 2);
  return std::acos(std::clamp(up_z, -1.0, 1.0));
}

double SimState::torso_yaw() const noexcept {
  // The torso's forward axis is its -y column; yaw 0 faces -y.
  const Eigen::Vector3d forward = -body_rotation(model_->torso_body).col(1);
  return std::atan2(forward.x(), -forward.y());
}

}  // namespace regait::sim
