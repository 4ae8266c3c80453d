// RobotModel: the immutable description of a simulated robot, loaded from a JSON file
// (models/elvina.json; format in docs/model-format.md).
//
// Like MuJoCo's mjModel, it never changes once built: everything that moves lives in
// sim::SimState. Positions and axes are given in the world frame at the start pose,
// with z up and the robot facing -y (the paper's forward direction).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace regait::models {

// Thrown for a model file that cannot be used. what() starts with the field path,
// e.g. "joints[3].axis: expected 3 numbers", prefixed by the input's name when one is
// given ("models/x.json: joints[3].axis: expected 3 numbers"; see parse_model).
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class ShapeKind { box, capsule, sphere };

struct Shape {
  ShapeKind kind = ShapeKind::box;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // m; box: full extents x,y,z;
                                                   // capsule: radius, length (z axis), 0;
                                                   //   length between the cap centres, as
                                                   //   in ODE's dCreateCapsule;
                                                   // sphere: radius, 0, 0
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // m, from the body's centre

  bool operator==(const Shape&) const = default;
};

struct Body {
  std::string name;
  double mass = 0.0;                                   // kg
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m, centre of mass at the start pose
  Shape shape;                       // mass distribution and collision geometry
  std::vector<Shape> extra_geoms;    // collision only (e.g. the head on the torso)
  bool is_foot = false;              // foot contacts count as steps and slip

  bool operator==(const Body&) const = default;
};

struct Servo {
  double neutral_units = 128.0;  // servo units at which the joint angle is 0
  double rad_per_unit = 0.0;     // rad per servo unit (> 0)
  int direction = 1;             // +1 or -1: sign of angle per unit
  double max_speed = 0.0;        // rad/s, no-load speed limit
  double stall_torque = 0.0;     // N·m, torque limit of the position controller
  double gain = 0.0;             // 1/s, position loop: speed = gain * angle error
  double rotor_inertia = 0.0;    // kg·m², reflected rotor inertia added to the child link

  bool operator==(const Servo&) const = default;
};

struct Joint {
  std::string name;
  int parent = -1;  // body index
  int child = -1;   // body index
  Eigen::Vector3d anchor = Eigen::Vector3d::Zero();  // m, world frame at the start pose
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();   // unit vector, world frame
  double lo = 0.0;  // rad, lower limit
  double hi = 0.0;  // rad, upper limit
  double start_units = 128.0;  // servo units of the start pose
  Servo servo;

  // Servo units -> joint angle (rad) and back, with the servo's calibration.
  double angle_of(double units) const noexcept {
    return servo.direction * (units - servo.neutral_units) * servo.rad_per_unit;
  }
  double units_of(double angle) const noexcept {
    return servo.neutral_units + angle / (servo.direction * servo.rad_per_unit);
  }

  bool operator==(const Joint&) const = default;
};

enum class StepperKind { dantzig, quickstep };  // dWorldStep or dWorldQuickStep

struct World {
  double gravity = -9.81;    // m/s², along z
  double friction = 1.0;     // Coulomb mu, foot and body against the ground
  double control_hz = 125.0; // control ticks per second
  int substeps = 1;          // physics steps per control tick
  StepperKind stepper = StepperKind::dantzig;
  int quickstep_iterations = 20;
  double erp = 0.2;
  double cfm = 1e-5;
  double contact_erp = 0.2;
  double contact_cfm = 1e-5;
  int max_contacts = 4;      // per geom pair

  bool operator==(const World&) const = default;
};

// A model has exactly this many joints: one per VRM I/O register r0..r11.
inline constexpr int kJointCount = 12;

// The robot. Joint order is the order of the VRM's registers r0..r11.
struct RobotModel {
  std::string name;
  std::vector<Body> bodies;
  std::vector<Joint> joints;
  World world;
  int head_body = -1;            // body whose highest point is "the head" (fall test, eq. 2)
  Eigen::Vector3d head_offset = Eigen::Vector3d::Zero();  // m, head point from that body's centre
  int torso_body = -1;           // body tracked for distance, drift, heading and tilt

  int body_index(const std::string& body_name) const;   // -1 if none
  int joint_index(const std::string& joint_name) const; // -1 if none
  double total_mass() const;                            // kg
  // m, lowest / highest z of any geom (shape or extra geom) at the start pose.
  double lowest_point_z() const;
  double highest_point_z() const;

  // Field by field; exact, as needed for the to_json / parse_model round trip.
  bool operator==(const RobotModel&) const = default;
};

// Parses and validates; throws ModelError naming the field. `source` names the input
// in messages (a file name): every message starts with "<source>: ", or with the field
// path alone when `source` is empty.
std::shared_ptr<const RobotModel> parse_model(const std::string& json_text,
                                              const std::string& source = "model");
// Reads and parses a file; every message starts with "<path>: ".
std::shared_ptr<const RobotModel> load_model_file(const std::string& path);

// The model as JSON in the file format (round-trips through parse_model). Servos are
// written inline per joint, fully resolved; keys in sorted order; indent < 0 is compact.
std::string to_json(const RobotModel& model, int indent = 2);

// Lowercase hex SHA-256 of the canonical JSON: identifies a body condition.
std::string content_hash(const RobotModel& model);

}  // namespace regait::models
