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
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "models/fault_set.hpp"
#include "models/joint_count.hpp"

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

  // Thermal model (docs/model-format.md, "Servo thermal model"): dT/dt =
  // (thermal_rise_c * load² - (T - ambient)) / thermal_time_s, load = |torque| / stall.
  // The defaults heat nothing: a file without these keys simulates as before.
  double thermal_rise_c = 0.0;     // °C above ambient at continuous stall (load 1)
  double thermal_time_s = 180.0;   // s, time constant of heating and cooling (> 0)
  double drift_units_per_c = 0.0;  // servo units the reached position shifts per °C above ambient
  double shutdown_c = 70.0;        // °C: at or above, the servo goes limp (overheated) ...
  double resume_c = 60.0;          // °C: ... until it has cooled to this (< shutdown_c)
  // Noise (sigma) of the servo bus readouts; 0 = exact.
  double position_noise_units = 0.0;  // servo units
  double load_noise = 0.0;            // fraction of stall torque
  double temperature_noise_c = 0.0;   // °C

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
  double ambient_c = 25.0;   // °C, air temperature the servos cool towards

  bool operator==(const World&) const = default;
};

// ---- sensors (docs/model-format.md, "sensors"); each is optional ------------------

// Inertial unit at a body's centre of mass. Readings are in the robot frame
// (forward = -y, left = +x, up = +z at the start pose).
struct Imu {
  int body = -1;                  // body index
  double orientation_noise = 0.0; // rad, sigma of roll, pitch, yaw
  double rate_noise = 0.0;        // rad/s, sigma of each angular rate
  double accel_noise = 0.0;       // m/s², sigma of each specific-force component

  bool operator==(const Imu&) const = default;
};

// Infrared distance sensor (a Sharp GP2Y0A21-like PSD): one ray from the body.
struct Psd {
  int body = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();        // m, from the body's centre
  Eigen::Vector3d direction = -Eigen::Vector3d::UnitY();   // unit, world frame at the start pose
  double min_range = 0.1;  // m
  double max_range = 0.8;  // m
  double noise = 0.0;      // m, sigma

  bool operator==(const Psd&) const = default;
};

// Camera as a target tracker: a pinhole looking along `direction`.
struct Camera {
  int body = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();       // m, from the body's centre
  Eigen::Vector3d direction = -Eigen::Vector3d::UnitY();  // unit, optical axis, world frame at start
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();          // unit, image up, orthogonal to direction
  double hfov = 1.0;   // rad, full horizontal field of view
  double vfov = 0.75;  // rad, full vertical field of view
  double noise = 0.0;  // rad, sigma of each bearing

  bool operator==(const Camera&) const = default;
};

struct Sensors {
  std::optional<Imu> imu;
  std::optional<Psd> psd;
  std::optional<Camera> camera;
  // Seed of the sensor noise: the same seed gives the same noise, tick by tick.
  std::uint64_t noise_seed = 1;

  bool operator==(const Sensors&) const = default;
};

// ---- scene: what else is in the world ---------------------------------------------

struct Obstacle {  // a fixed box, e.g. a wall
  std::string name;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m, centre, world frame
  Eigen::Vector3d size = Eigen::Vector3d::Zero();      // m, full extents (axis-aligned)

  bool operator==(const Obstacle&) const = default;
};

struct Target {  // a coloured marker the camera tracks; not a collision object
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m, world frame
  double radius = 0.03;                                // m
  std::string colour = "red";

  bool operator==(const Target&) const = default;
};

struct Scene {
  std::vector<Obstacle> obstacles;
  std::optional<Target> target;

  bool operator==(const Scene&) const = default;
};

// The robot. Joint order is the order of the VRM's registers r0..r11.
struct RobotModel {
  std::string name;
  std::vector<Body> bodies;
  std::vector<Joint> joints;
  World world;
  int head_body = -1;            // body whose highest point is "the head" (fall test, eq. 2)
  Eigen::Vector3d head_offset = Eigen::Vector3d::Zero();  // m, head point from that body's centre
  int torso_body = -1;           // body tracked for distance, drift, heading and tilt
  Sensors sensors;
  Scene scene;
  // The body's damage (models/faults.hpp): what apply() added. Validated against this
  // model; part of the content hash, so it names the body condition.
  FaultSet faults;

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
// The content hash of the model without its faults: the archive's key of the robot
// (a body condition is this hash and a fault string).
std::string intact_content_hash(const RobotModel& model);

// A part's name on the other side: a trailing "_l" or "_r" of the joint or body part,
// before any ".channel", exchanged ("knee_l" -> "knee_r", "foot_r.contact" ->
// "foot_l.contact"); a name without a side is its own ("imu.rate", "torso").
std::string mirrored_name(std::string_view name);

}  // namespace regait::models
