// RobotModel: parsing, validation and canonical writing of the JSON model format
// (docs/model-format.md). Validation happens once, here; the rest of regait trusts a
// RobotModel. Every error names the JSON path of the bad field and the bad value.
#include "models/robot_model.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <span>
#include <string_view>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

#include "models/faults.hpp"
#include "models/sha256.hpp"

namespace regait::models {
namespace {

using nlohmann::json;

constexpr double kMaxServoUnits = 255.0;  // servo units: 8-bit R/C servo range 0..255
constexpr int kMaxContactsLimit = 16;     // per geom pair; more only costs step time
// A non-unit axis is normalized; one within this of unit length is kept bit for bit so
// that writing and re-reading a model does not perturb it.
constexpr double kUnitAxisTolerance = 1e-12;

// ---- paths and errors --------------------------------------------------------------

std::string member_path(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

std::string element_path(const std::string& path, std::size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw ModelError((path.empty() ? std::string("(top level)") : path) + ": " + problem);
}

// A number for a message: integral values without ".0", others as the shortest text
// that reads back to the same double (nlohmann prints round-trippable).
std::string format_number(double value) {
  constexpr double kExactIntegerLimit = 1e15;  // well inside a double's 53-bit mantissa
  if (value == std::trunc(value) && std::abs(value) < kExactIntegerLimit) {
    return std::to_string(static_cast<std::int64_t>(value));
  }
  return json(value).dump();
}

// A JSON value as text for an error message, cut short so a huge array stays readable.
std::string describe(const json& value) {
  constexpr std::size_t kMaxChars = 60;
  std::string text = value.dump();
  if (text.size() > kMaxChars) text = text.substr(0, kMaxChars) + "...";
  return text;
}

std::string single_quoted(const std::string& text) { return "'" + text + "'"; }

// ---- typed readers -----------------------------------------------------------------

// An object whose keys must all be in `allowed`: a typo is an error, never ignored.
class ObjectReader {
 public:
  ObjectReader(const json& value, std::string path, std::initializer_list<std::string_view> allowed)
      : ObjectReader(value, std::move(path), std::span(allowed.begin(), allowed.size())) {}

  ObjectReader(const json& value, std::string path, std::span<const std::string_view> allowed)
      : value_(value), path_(std::move(path)) {
    if (!value_.is_object()) fail(path_, "expected an object, got " + describe(value_));
    for (const auto& item : value_.items()) {
      if (std::find(allowed.begin(), allowed.end(), item.key()) == allowed.end()) {
        fail(member_path(path_, item.key()), "unknown key");
      }
    }
  }

  const json* find(std::string_view key) const {
    const auto it = value_.find(key);
    return it == value_.end() ? nullptr : &*it;
  }

  const json& require(std::string_view key) const {
    const json* found = find(key);
    if (found == nullptr) fail(path_of(key), "missing");
    return *found;
  }

  std::string path_of(std::string_view key) const { return member_path(path_, key); }
  const std::string& path() const { return path_; }

 private:
  const json& value_;
  std::string path_;
};

double read_number(const json& value, const std::string& path) {
  // Always finite: the JSON reader rejects literals that overflow a double (1e999).
  if (!value.is_number()) fail(path, "expected a number, got " + describe(value));
  return value.get<double>();
}

double read_positive(const json& value, const std::string& path) {
  const double number = read_number(value, path);
  if (!(number > 0.0)) fail(path, "must be > 0, got " + format_number(number));
  return number;
}

double read_non_negative(const json& value, const std::string& path) {
  const double number = read_number(value, path);
  if (number < 0.0) fail(path, "must be >= 0, got " + format_number(number));
  return number;
}

double read_number_in(const json& value, const std::string& path, double lo, double hi) {
  const double number = read_number(value, path);
  if (number < lo || number > hi) {
    fail(path, "must be in [" + format_number(lo) + ", " + format_number(hi) + "], got " +
                   format_number(number));
  }
  return number;
}

int read_integer_in(const json& value, const std::string& path, int lo, int hi) {
  if (!value.is_number_integer()) fail(path, "expected an integer, got " + describe(value));
  // Compare in 64 bits before narrowing: a huge literal must not wrap into range. The
  // reader stores every non-negative literal (0 included) as unsigned.
  bool in_range = false;
  if (value.is_number_unsigned()) {
    const std::uint64_t number = value.get<std::uint64_t>();
    in_range = number <= static_cast<std::uint64_t>(hi) &&
               (lo <= 0 || number >= static_cast<std::uint64_t>(lo));
  } else {
    const std::int64_t number = value.get<std::int64_t>();
    in_range = number >= lo && number <= hi;
  }
  if (!in_range) {
    fail(path, "must be in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " +
                   value.dump());
  }
  return static_cast<int>(value.get<std::int64_t>());
}

std::string read_string(const json& value, const std::string& path) {
  if (!value.is_string()) fail(path, "expected a string, got " + describe(value));
  return value.get<std::string>();
}

std::string read_name(const json& value, const std::string& path) {
  std::string name = read_string(value, path);
  if (name.empty()) fail(path, "must not be empty");
  return name;
}

bool read_bool(const json& value, const std::string& path) {
  if (!value.is_boolean()) fail(path, "expected true or false, got " + describe(value));
  return value.get<bool>();
}

// An array of exactly `count` numbers.
std::vector<double> read_numbers(const json& value, const std::string& path, std::size_t count) {
  const auto expected = "expected " + std::to_string(count) + " number" + (count == 1 ? "" : "s");
  if (!value.is_array() || value.size() != count) fail(path, expected + ", got " + describe(value));
  std::vector<double> numbers;
  numbers.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    if (!value[i].is_number()) fail(path, expected + ", got " + describe(value));
    numbers.push_back(read_number(value[i], element_path(path, i)));
  }
  return numbers;
}

Eigen::Vector3d read_vector3(const json& value, const std::string& path) {
  const std::vector<double> numbers = read_numbers(value, path, 3);
  return {numbers[0], numbers[1], numbers[2]};
}

Eigen::Vector3d read_optional_vector3(const ObjectReader& object, std::string_view key) {
  const json* value = object.find(key);
  return value == nullptr ? Eigen::Vector3d::Zero() : read_vector3(*value, object.path_of(key));
}

const json& read_array(const json& value, const std::string& path) {
  if (!value.is_array()) fail(path, "expected an array, got " + describe(value));
  return value;
}

// ---- shapes ------------------------------------------------------------------------

std::string_view shape_kind_name(ShapeKind kind) {
  switch (kind) {
    case ShapeKind::box: return "box";
    case ShapeKind::capsule: return "capsule";
    case ShapeKind::sphere: return "sphere";
  }
  return "box";
}

// Number of meaningful entries of Shape::size for each kind.
std::size_t size_count(ShapeKind kind) {
  switch (kind) {
    case ShapeKind::box: return 3;
    case ShapeKind::capsule: return 2;
    case ShapeKind::sphere: return 1;
  }
  return 3;
}

Shape read_shape(const json& value, const std::string& path) {
  const ObjectReader object(value, path, {"kind", "size", "offset"});
  Shape shape;

  const std::string kind_path = object.path_of("kind");
  const std::string kind = read_string(object.require("kind"), kind_path);
  if (kind == "box") {
    shape.kind = ShapeKind::box;
  } else if (kind == "capsule") {
    shape.kind = ShapeKind::capsule;
  } else if (kind == "sphere") {
    shape.kind = ShapeKind::sphere;
  } else {
    fail(kind_path, "expected \"box\", \"capsule\" or \"sphere\", got " + single_quoted(kind));
  }

  // Capsule and sphere may also be written padded to 3 entries with zeros ([r, 0, 0]).
  const std::string size_path = object.path_of("size");
  const json& size = object.require("size");
  const std::size_t used = size_count(shape.kind);
  const bool padded = size.is_array() && size.size() == 3 && used < 3;
  const std::string expected_size =
      shape.kind == ShapeKind::box       ? "expected 3 numbers [x, y, z]"
      : shape.kind == ShapeKind::capsule ? "expected 2 numbers [radius, length]"
                                         : "expected 1 number [radius]";
  if (!size.is_array() || (size.size() != used && !padded)) {
    fail(size_path, expected_size + ", got " + describe(size));
  }
  for (std::size_t i = 0; i < size.size(); ++i) {
    const std::string entry_path = element_path(size_path, i);
    if (i < used) {
      shape.size[static_cast<Eigen::Index>(i)] = read_positive(size[i], entry_path);
    } else if (read_number(size[i], entry_path) != 0.0) {
      fail(entry_path, "padding must be 0, got " + format_number(size[i].get<double>()));
    }
  }

  shape.offset = read_optional_vector3(object, "offset");
  return shape;
}

json write_shape(const Shape& shape) {
  json size = json::array();
  for (std::size_t i = 0; i < size_count(shape.kind); ++i) {
    size.push_back(shape.size[static_cast<Eigen::Index>(i)]);
  }
  return {{"kind", shape_kind_name(shape.kind)},
          {"size", size},
          {"offset", {shape.offset.x(), shape.offset.y(), shape.offset.z()}}};
}

// m, half of the shape's extent along z (shapes are axis-aligned at the start pose).
double half_height(const Shape& shape) {
  switch (shape.kind) {
    case ShapeKind::box: return shape.size.z() / 2.0;
    case ShapeKind::capsule: return shape.size.y() / 2.0 + shape.size.x();
    case ShapeKind::sphere: return shape.size.x();
  }
  return 0.0;
}

// ---- servos ------------------------------------------------------------------------

// Required in a full servo description; the optional keys keep the Servo defaults.
constexpr std::array<std::string_view, 7> kRequiredServoKeys = {
    "neutral_units", "rad_per_unit", "direction", "max_speed",
    "stall_torque",  "gain",         "rotor_inertia"};
constexpr std::array<std::string_view, 15> kServoKeys = {
    "neutral_units",  "rad_per_unit",      "direction",  "max_speed",
    "stall_torque",   "gain",              "rotor_inertia",
    "thermal_rise_c", "thermal_time_s",    "drift_units_per_c",
    "shutdown_c",     "resume_c",          "position_noise_units",
    "load_noise",     "temperature_noise_c"};

constexpr double kMaxTemperatureC = 500.0;  // °C; no servo survives this
constexpr double kMaxDriftUnitsPerC = 2.0;  // the fault kind's bound (models/fault_set.cpp)

void read_servo_field(Servo& servo, std::string_view key, const json& value,
                      const std::string& path) {
  if (key == "neutral_units") {
    servo.neutral_units = read_number_in(value, path, 0.0, kMaxServoUnits);
  } else if (key == "rad_per_unit") {
    servo.rad_per_unit = read_positive(value, path);
  } else if (key == "direction") {
    // Unsigned literals are compared unsigned: 2^64 - 1 must not wrap to -1.
    const bool is_plus_one = value.is_number_unsigned() && value.get<std::uint64_t>() == 1;
    const bool is_minus_one = value.is_number_integer() && !value.is_number_unsigned() &&
                              value.get<std::int64_t>() == -1;
    if (!is_plus_one && !is_minus_one) fail(path, "must be 1 or -1, got " + describe(value));
    servo.direction = is_plus_one ? 1 : -1;
  } else if (key == "max_speed") {
    servo.max_speed = read_positive(value, path);
  } else if (key == "stall_torque") {
    servo.stall_torque = read_non_negative(value, path);
  } else if (key == "gain") {
    servo.gain = read_positive(value, path);
  } else if (key == "rotor_inertia") {
    servo.rotor_inertia = read_non_negative(value, path);
  } else if (key == "thermal_rise_c") {
    servo.thermal_rise_c = read_number_in(value, path, 0.0, kMaxTemperatureC);
  } else if (key == "thermal_time_s") {
    servo.thermal_time_s = read_positive(value, path);
  } else if (key == "drift_units_per_c") {
    servo.drift_units_per_c = read_number_in(value, path, -kMaxDriftUnitsPerC, kMaxDriftUnitsPerC);
  } else if (key == "shutdown_c") {
    servo.shutdown_c = read_number_in(value, path, -kMaxTemperatureC, kMaxTemperatureC);
  } else if (key == "resume_c") {
    servo.resume_c = read_number_in(value, path, -kMaxTemperatureC, kMaxTemperatureC);
  } else if (key == "position_noise_units") {
    servo.position_noise_units = read_non_negative(value, path);
  } else if (key == "load_noise") {
    servo.load_noise = read_non_negative(value, path);
  } else if (key == "temperature_noise_c") {
    servo.temperature_noise_c = read_non_negative(value, path);
  }
}

// Checks between a servo's fields, once it is complete.
void check_servo(const Servo& servo, const std::string& path) {
  if (!(servo.resume_c < servo.shutdown_c)) {
    fail(member_path(path, "resume_c"), "must be < shutdown_c " + format_number(servo.shutdown_c) +
                                            ", got " + format_number(servo.resume_c));
  }
}

// A full servo description: the required keys must all be there.
Servo read_servo(const json& value, const std::string& path) {
  const ObjectReader object(value, path, kServoKeys);
  Servo servo;
  for (const std::string_view key : kRequiredServoKeys) {
    read_servo_field(servo, key, object.require(key), object.path_of(key));
  }
  for (const std::string_view key : kServoKeys) {
    if (const json* field = object.find(key)) read_servo_field(servo, key, *field, object.path_of(key));
  }
  check_servo(servo, path);
  return servo;
}

// Per-joint changes to a servo: any subset of the fields.
Servo apply_servo_overrides(Servo servo, const json& value, const std::string& path) {
  const ObjectReader object(value, path, kServoKeys);
  for (const std::string_view key : kServoKeys) {
    if (const json* field = object.find(key)) {
      read_servo_field(servo, key, *field, object.path_of(key));
    }
  }
  check_servo(servo, path);
  return servo;
}

json write_servo(const Servo& servo) {
  return {{"neutral_units", servo.neutral_units},
          {"rad_per_unit", servo.rad_per_unit},
          {"direction", servo.direction},
          {"max_speed", servo.max_speed},
          {"stall_torque", servo.stall_torque},
          {"gain", servo.gain},
          {"rotor_inertia", servo.rotor_inertia},
          {"thermal_rise_c", servo.thermal_rise_c},
          {"thermal_time_s", servo.thermal_time_s},
          {"drift_units_per_c", servo.drift_units_per_c},
          {"shutdown_c", servo.shutdown_c},
          {"resume_c", servo.resume_c},
          {"position_noise_units", servo.position_noise_units},
          {"load_noise", servo.load_noise},
          {"temperature_noise_c", servo.temperature_noise_c}};
}

// ---- world -------------------------------------------------------------------------

std::string_view stepper_name(StepperKind stepper) {
  return stepper == StepperKind::quickstep ? "quickstep" : "dantzig";
}

World read_world(const json& value, const std::string& path) {
  const ObjectReader object(value, path,
                            {"gravity", "friction", "control_hz", "substeps", "stepper",
                             "quickstep_iterations", "erp", "cfm", "contact_erp", "contact_cfm",
                             "max_contacts", "ambient_c"});
  World world;  // absent keys keep the struct's defaults
  constexpr int kMaxIntegerSetting = 1'000'000;
  if (const json* v = object.find("gravity")) world.gravity = read_number(*v, object.path_of("gravity"));
  if (const json* v = object.find("friction")) {
    world.friction = read_non_negative(*v, object.path_of("friction"));
  }
  if (const json* v = object.find("control_hz")) {
    world.control_hz = read_positive(*v, object.path_of("control_hz"));
  }
  if (const json* v = object.find("substeps")) {
    world.substeps = read_integer_in(*v, object.path_of("substeps"), 1, kMaxIntegerSetting);
  }
  if (const json* v = object.find("stepper")) {
    const std::string name = read_string(*v, object.path_of("stepper"));
    if (name == "dantzig") {
      world.stepper = StepperKind::dantzig;
    } else if (name == "quickstep") {
      world.stepper = StepperKind::quickstep;
    } else {
      fail(object.path_of("stepper"), "expected \"dantzig\" or \"quickstep\", got " + single_quoted(name));
    }
  }
  if (const json* v = object.find("quickstep_iterations")) {
    world.quickstep_iterations =
        read_integer_in(*v, object.path_of("quickstep_iterations"), 1, kMaxIntegerSetting);
  }
  // ERP is a fraction of the joint error corrected per step; CFM a softness (>= 0).
  if (const json* v = object.find("erp")) world.erp = read_number_in(*v, object.path_of("erp"), 0.0, 1.0);
  if (const json* v = object.find("cfm")) world.cfm = read_non_negative(*v, object.path_of("cfm"));
  if (const json* v = object.find("contact_erp")) {
    world.contact_erp = read_number_in(*v, object.path_of("contact_erp"), 0.0, 1.0);
  }
  if (const json* v = object.find("contact_cfm")) {
    world.contact_cfm = read_non_negative(*v, object.path_of("contact_cfm"));
  }
  if (const json* v = object.find("max_contacts")) {
    world.max_contacts = read_integer_in(*v, object.path_of("max_contacts"), 1, kMaxContactsLimit);
  }
  if (const json* v = object.find("ambient_c")) {
    world.ambient_c = read_number_in(*v, object.path_of("ambient_c"), -100.0, 100.0);
  }
  return world;
}

json write_world(const World& world) {
  return {{"gravity", world.gravity},
          {"friction", world.friction},
          {"control_hz", world.control_hz},
          {"substeps", world.substeps},
          {"stepper", stepper_name(world.stepper)},
          {"quickstep_iterations", world.quickstep_iterations},
          {"erp", world.erp},
          {"cfm", world.cfm},
          {"contact_erp", world.contact_erp},
          {"contact_cfm", world.contact_cfm},
          {"max_contacts", world.max_contacts},
          {"ambient_c", world.ambient_c}};
}

// ---- bodies ------------------------------------------------------------------------

std::vector<Body> read_bodies(const json& value, const std::string& path) {
  const json& array = read_array(value, path);
  std::vector<Body> bodies;
  std::map<std::string, std::size_t> index_by_name;
  for (std::size_t i = 0; i < array.size(); ++i) {
    const ObjectReader object(array[i], element_path(path, i),
                              {"name", "mass", "position", "shape", "extra_geoms", "foot"});
    Body body;
    body.name = read_name(object.require("name"), object.path_of("name"));
    if (const auto [it, inserted] = index_by_name.emplace(body.name, i); !inserted) {
      fail(object.path_of("name"),
           "duplicate body name " + single_quoted(body.name) + " (also " + element_path(path, it->second) + ")");
    }
    body.mass = read_positive(object.require("mass"), object.path_of("mass"));
    body.position = read_vector3(object.require("position"), object.path_of("position"));
    body.shape = read_shape(object.require("shape"), object.path_of("shape"));
    if (const json* geoms = object.find("extra_geoms")) {
      const std::string geoms_path = object.path_of("extra_geoms");
      read_array(*geoms, geoms_path);
      for (std::size_t g = 0; g < geoms->size(); ++g) {
        body.extra_geoms.push_back(read_shape((*geoms)[g], element_path(geoms_path, g)));
      }
    }
    if (const json* foot = object.find("foot")) body.is_foot = read_bool(*foot, object.path_of("foot"));
    bodies.push_back(std::move(body));
  }
  return bodies;
}

int require_body(const RobotModel& model, const json& value, const std::string& path) {
  const std::string name = read_name(value, path);
  const int index = model.body_index(name);
  if (index < 0) fail(path, "unknown body " + single_quoted(name));
  return index;
}

// ---- joints ------------------------------------------------------------------------

Joint read_joint(const RobotModel& model, const std::map<std::string, Servo>& servo_types,
                 const json& value, const std::string& path) {
  const ObjectReader object(value, path,
                            {"name", "parent", "child", "anchor", "axis", "limits", "start_units",
                             "servo", "servo_overrides"});
  Joint joint;
  joint.name = read_name(object.require("name"), object.path_of("name"));
  joint.parent = require_body(model, object.require("parent"), object.path_of("parent"));
  joint.child = require_body(model, object.require("child"), object.path_of("child"));
  if (joint.child == joint.parent) {
    fail(object.path_of("child"),
         "same body as parent " + single_quoted(model.bodies[static_cast<std::size_t>(joint.parent)].name));
  }
  joint.anchor = read_vector3(object.require("anchor"), object.path_of("anchor"));

  const std::string axis_path = object.path_of("axis");
  joint.axis = read_vector3(object.require("axis"), axis_path);
  const double axis_length = joint.axis.norm();
  if (!(axis_length > 0.0)) fail(axis_path, "zero length");
  if (std::abs(axis_length - 1.0) > kUnitAxisTolerance) joint.axis /= axis_length;

  const std::string limits_path = object.path_of("limits");
  const std::vector<double> limits = read_numbers(object.require("limits"), limits_path, 2);
  for (std::size_t i = 0; i < 2; ++i) {
    if (std::abs(limits[i]) > std::numbers::pi) {
      fail(element_path(limits_path, i),
           "must be within [-pi, pi] rad, got " + format_number(limits[i]));
    }
  }
  joint.lo = limits[0];
  joint.hi = limits[1];
  if (!(joint.lo < joint.hi)) {
    fail(limits_path, "lower limit " + format_number(joint.lo) + " must be < upper limit " +
                          format_number(joint.hi));
  }

  const std::string servo_path = object.path_of("servo");
  const json& servo = object.require("servo");
  if (servo.is_string()) {
    const std::string type = servo.get<std::string>();
    const auto it = servo_types.find(type);
    if (it == servo_types.end()) fail(servo_path, "unknown servo type " + single_quoted(type));
    joint.servo = it->second;
  } else if (servo.is_object()) {
    joint.servo = read_servo(servo, servo_path);
  } else {
    fail(servo_path, "expected a servo_types name or a servo object, got " + describe(servo));
  }
  if (const json* overrides = object.find("servo_overrides")) {
    joint.servo = apply_servo_overrides(joint.servo, *overrides, object.path_of("servo_overrides"));
  }

  // The start pose must be a posture the servo can hold inside the joint's limits.
  const std::string start_path = object.path_of("start_units");
  joint.start_units = read_number_in(object.require("start_units"), start_path, 0.0, kMaxServoUnits);
  const double start_angle = joint.angle_of(joint.start_units);
  if (start_angle < joint.lo || start_angle > joint.hi) {
    fail(start_path, "angle " + format_number(start_angle) + " rad of " +
                         format_number(joint.start_units) + " units is outside the limits [" +
                         format_number(joint.lo) + ", " + format_number(joint.hi) + "]");
  }
  return joint;
}

// Every body but one root is the child of exactly one joint, and all are reachable from
// the root: the joints form a tree, as ODE's articulated bodies and the fall test assume.
void check_tree(const RobotModel& model, const std::string& joints_path) {
  const std::size_t body_count = model.bodies.size();
  std::vector<int> joint_of_child(body_count, -1);
  for (std::size_t j = 0; j < model.joints.size(); ++j) {
    const auto child = static_cast<std::size_t>(model.joints[j].child);
    if (joint_of_child[child] >= 0) {
      fail(member_path(element_path(joints_path, j), "child"),
           "body " + single_quoted(model.bodies[child].name) + " is already the child of " +
               element_path(joints_path, static_cast<std::size_t>(joint_of_child[child])) + " (" +
               single_quoted(model.joints[static_cast<std::size_t>(joint_of_child[child])].name) + ")");
    }
    joint_of_child[child] = static_cast<int>(j);
  }

  std::vector<std::size_t> roots;
  for (std::size_t b = 0; b < body_count; ++b) {
    if (joint_of_child[b] < 0) roots.push_back(b);
  }
  if (roots.empty()) fail(joints_path, "no root body: every body is a joint's child (a cycle)");
  if (roots.size() > 1) {
    std::string names;
    for (const std::size_t b : roots) names += (names.empty() ? "" : ", ") + single_quoted(model.bodies[b].name);
    fail("bodies", "expected exactly one root body (the child of no joint), got " +
                       std::to_string(roots.size()) + ": " + names);
  }

  // Breadth-first from the root; with one parent per body, anything unreached is on a cycle.
  std::vector<bool> reached(body_count, false);
  std::vector<std::size_t> frontier = {roots.front()};
  reached[roots.front()] = true;
  while (!frontier.empty()) {
    const std::size_t body = frontier.back();
    frontier.pop_back();
    for (const Joint& joint : model.joints) {
      const auto child = static_cast<std::size_t>(joint.child);
      if (static_cast<std::size_t>(joint.parent) == body && !reached[child]) {
        reached[child] = true;
        frontier.push_back(child);
      }
    }
  }
  for (std::size_t b = 0; b < body_count; ++b) {
    if (!reached[b]) {
      fail(member_path(element_path(joints_path, static_cast<std::size_t>(joint_of_child[b])), "child"),
           "body " + single_quoted(model.bodies[b].name) + " is on a cycle, not connected to the root " +
               single_quoted(model.bodies[roots.front()].name));
    }
  }
}

// ---- sensors and scene -------------------------------------------------------------

Eigen::Vector3d read_unit_vector3(const json& value, const std::string& path) {
  Eigen::Vector3d v = read_vector3(value, path);
  const double length = v.norm();
  if (!(length > 0.0)) fail(path, "zero length");
  if (std::abs(length - 1.0) > kUnitAxisTolerance) v /= length;
  return v;
}

double read_noise(const ObjectReader& object, std::string_view key) {
  const json* value = object.find(key);
  return value == nullptr ? 0.0 : read_non_negative(*value, object.path_of(key));
}

Sensors read_sensors(const RobotModel& model, const json& value, const std::string& path) {
  const ObjectReader object(value, path, {"imu", "psd", "camera", "noise_seed"});
  Sensors sensors;
  if (const json* v = object.find("noise_seed")) {
    sensors.noise_seed = static_cast<std::uint64_t>(
        read_integer_in(*v, object.path_of("noise_seed"), 0, std::numeric_limits<int>::max()));
  }
  if (const json* v = object.find("imu")) {
    const ObjectReader imu_object(*v, object.path_of("imu"),
                                  {"body", "orientation_noise", "rate_noise", "accel_noise"});
    Imu imu;
    imu.body = require_body(model, imu_object.require("body"), imu_object.path_of("body"));
    imu.orientation_noise = read_noise(imu_object, "orientation_noise");
    imu.rate_noise = read_noise(imu_object, "rate_noise");
    imu.accel_noise = read_noise(imu_object, "accel_noise");
    sensors.imu = imu;
  }
  if (const json* v = object.find("psd")) {
    const ObjectReader psd_object(*v, object.path_of("psd"),
                                  {"body", "offset", "direction", "min_range", "max_range", "noise"});
    Psd psd;
    psd.body = require_body(model, psd_object.require("body"), psd_object.path_of("body"));
    psd.offset = read_optional_vector3(psd_object, "offset");
    if (const json* d = psd_object.find("direction")) psd.direction = read_unit_vector3(*d, psd_object.path_of("direction"));
    if (const json* r = psd_object.find("min_range")) psd.min_range = read_non_negative(*r, psd_object.path_of("min_range"));
    if (const json* r = psd_object.find("max_range")) psd.max_range = read_positive(*r, psd_object.path_of("max_range"));
    if (!(psd.min_range < psd.max_range)) {
      fail(psd_object.path_of("max_range"), "must be > min_range " + format_number(psd.min_range) + ", got " +
                                                format_number(psd.max_range));
    }
    psd.noise = read_noise(psd_object, "noise");
    sensors.psd = psd;
  }
  if (const json* v = object.find("camera")) {
    const ObjectReader camera_object(*v, object.path_of("camera"),
                                     {"body", "offset", "direction", "up", "hfov", "vfov", "noise"});
    Camera camera;
    camera.body = require_body(model, camera_object.require("body"), camera_object.path_of("body"));
    camera.offset = read_optional_vector3(camera_object, "offset");
    if (const json* d = camera_object.find("direction")) {
      camera.direction = read_unit_vector3(*d, camera_object.path_of("direction"));
    }
    if (const json* u = camera_object.find("up")) camera.up = read_unit_vector3(*u, camera_object.path_of("up"));
    if (std::abs(camera.up.dot(camera.direction)) > 1e-6) {
      fail(camera_object.path_of("up"), "must be orthogonal to direction");
    }
    constexpr double kMaxFov = 3.1;  // rad; a pinhole cannot see 180 degrees
    if (const json* f = camera_object.find("hfov")) camera.hfov = read_number_in(*f, camera_object.path_of("hfov"), 1e-3, kMaxFov);
    if (const json* f = camera_object.find("vfov")) camera.vfov = read_number_in(*f, camera_object.path_of("vfov"), 1e-3, kMaxFov);
    camera.noise = read_noise(camera_object, "noise");
    sensors.camera = camera;
  }
  return sensors;
}

json write_sensors(const RobotModel& model) {
  const auto vector3 = [](const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); };
  const auto body_name = [&model](int index) { return model.bodies.at(static_cast<std::size_t>(index)).name; };
  const Sensors& sensors = model.sensors;
  json out = {{"noise_seed", sensors.noise_seed}};
  if (sensors.imu) {
    out["imu"] = {{"body", body_name(sensors.imu->body)},
                  {"orientation_noise", sensors.imu->orientation_noise},
                  {"rate_noise", sensors.imu->rate_noise},
                  {"accel_noise", sensors.imu->accel_noise}};
  }
  if (sensors.psd) {
    const Psd& p = *sensors.psd;
    out["psd"] = {{"body", body_name(p.body)}, {"offset", vector3(p.offset)},  {"direction", vector3(p.direction)},
                  {"min_range", p.min_range},  {"max_range", p.max_range},   {"noise", p.noise}};
  }
  if (sensors.camera) {
    const Camera& c = *sensors.camera;
    out["camera"] = {{"body", body_name(c.body)}, {"offset", vector3(c.offset)}, {"direction", vector3(c.direction)},
                     {"up", vector3(c.up)},       {"hfov", c.hfov},              {"vfov", c.vfov},
                     {"noise", c.noise}};
  }
  return out;
}

Scene read_scene(const json& value, const std::string& path) {
  const ObjectReader object(value, path, {"obstacles", "target"});
  Scene scene;
  if (const json* obstacles = object.find("obstacles")) {
    const std::string obstacles_path = object.path_of("obstacles");
    read_array(*obstacles, obstacles_path);
    for (std::size_t i = 0; i < obstacles->size(); ++i) {
      const std::string element = element_path(obstacles_path, i);
      const ObjectReader o((*obstacles)[i], element, {"name", "position", "size"});
      Obstacle obstacle;
      obstacle.name = read_name(o.require("name"), o.path_of("name"));
      obstacle.position = read_vector3(o.require("position"), o.path_of("position"));
      const std::vector<double> size = read_numbers(o.require("size"), o.path_of("size"), 3);
      for (std::size_t k = 0; k < 3; ++k) {
        obstacle.size[static_cast<Eigen::Index>(k)] = read_positive(json(size[k]), element_path(o.path_of("size"), k));
      }
      scene.obstacles.push_back(std::move(obstacle));
    }
  }
  if (const json* target = object.find("target")) {
    const ObjectReader t(*target, object.path_of("target"), {"position", "radius", "colour"});
    Target marker;
    marker.position = read_vector3(t.require("position"), t.path_of("position"));
    if (const json* r = t.find("radius")) marker.radius = read_positive(*r, t.path_of("radius"));
    if (const json* c = t.find("colour")) marker.colour = read_name(*c, t.path_of("colour"));
    scene.target = marker;
  }
  return scene;
}

json write_scene(const Scene& scene) {
  const auto vector3 = [](const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); };
  json obstacles = json::array();
  for (const Obstacle& o : scene.obstacles) {
    obstacles.push_back({{"name", o.name}, {"position", vector3(o.position)}, {"size", vector3(o.size)}});
  }
  json out = {{"obstacles", obstacles}};
  if (scene.target) {
    out["target"] = {{"position", vector3(scene.target->position)},
                     {"radius", scene.target->radius},
                     {"colour", scene.target->colour}};
  }
  return out;
}

// ---- the document ------------------------------------------------------------------

RobotModel read_model(const json& document) {
  const ObjectReader root(document, "",
                          {"name", "world", "servo_types", "bodies", "joints", "head", "torso", "sensors",
                           "scene", "faults"});
  RobotModel model;
  model.name = read_name(root.require("name"), root.path_of("name"));
  if (const json* world = root.find("world")) model.world = read_world(*world, root.path_of("world"));

  std::map<std::string, Servo> servo_types;
  if (const json* types = root.find("servo_types")) {
    const std::string types_path = root.path_of("servo_types");
    if (!types->is_object()) fail(types_path, "expected an object, got " + describe(*types));
    for (const auto& item : types->items()) {
      servo_types.emplace(item.key(), read_servo(item.value(), member_path(types_path, item.key())));
    }
  }

  model.bodies = read_bodies(root.require("bodies"), root.path_of("bodies"));

  const std::string joints_path = root.path_of("joints");
  const json& joints = read_array(root.require("joints"), joints_path);
  if (joints.size() != static_cast<std::size_t>(kJointCount)) {
    fail(joints_path, "expected " + std::to_string(kJointCount) + " joints, got " +
                          std::to_string(joints.size()));
  }
  std::map<std::string, std::size_t> joint_by_name;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const std::string joint_path = element_path(joints_path, j);
    Joint joint = read_joint(model, servo_types, joints[j], joint_path);
    if (const auto [it, inserted] = joint_by_name.emplace(joint.name, j); !inserted) {
      fail(member_path(joint_path, "name"), "duplicate joint name " + single_quoted(joint.name) + " (also " +
                                                element_path(joints_path, it->second) + ")");
    }
    model.joints.push_back(std::move(joint));
  }
  check_tree(model, joints_path);

  const ObjectReader head(root.require("head"), root.path_of("head"), {"body", "offset"});
  model.head_body = require_body(model, head.require("body"), head.path_of("body"));
  model.head_offset = read_optional_vector3(head, "offset");
  model.torso_body = require_body(model, root.require("torso"), root.path_of("torso"));
  if (const json* sensors = root.find("sensors")) {
    model.sensors = read_sensors(model, *sensors, root.path_of("sensors"));
  }
  if (const json* scene = root.find("scene")) model.scene = read_scene(*scene, root.path_of("scene"));
  if (const json* faults = root.find("faults")) {
    // The canonical string; faults that do not fit this robot are refused like any field.
    const std::string faults_path = root.path_of("faults");
    try {
      const FaultSet set = FaultSet::parse(read_string(*faults, faults_path));
      validate_faults(model, set);
      model.faults = set;
    } catch (const FaultError& error) {
      fail(faults_path, error.what());
    }
  }
  return model;
}

// Rejects a key given twice in one object, which nlohmann would silently resolve to the
// last value; one level of set per open object.
json parse_json_rejecting_duplicate_keys(const std::string& text) {
  std::vector<std::set<std::string>> keys_per_open_object;
  const json::parser_callback_t callback = [&keys_per_open_object](int /*depth*/,
                                                                   json::parse_event_t event,
                                                                   json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        keys_per_open_object.emplace_back();
        break;
      case json::parse_event_t::object_end:
        keys_per_open_object.pop_back();
        break;
      case json::parse_event_t::key: {
        const std::string key = parsed.get<std::string>();
        if (!keys_per_open_object.back().insert(key).second) {
          throw ModelError("invalid JSON: duplicate key " + single_quoted(key));
        }
        break;
      }
      default:
        break;
    }
    return true;
  };
  try {
    return json::parse(text, callback);
  } catch (const json::parse_error& error) {
    // what() is "[json.exception.parse_error.101] parse error at line 1, column 2: ...".
    std::string detail = error.what();
    if (const auto bracket = detail.find("] "); bracket != std::string::npos) {
      detail = detail.substr(bracket + 2);
    }
    throw ModelError("invalid JSON at byte " + std::to_string(error.byte) + ": " + detail);
  } catch (const json::out_of_range& error) {
    // A number literal too large for a double; the reader gives no byte position.
    std::string detail = error.what();
    if (const auto bracket = detail.find("] "); bracket != std::string::npos) {
      detail = detail.substr(bracket + 2);
    }
    throw ModelError("invalid JSON: " + detail);
  }
}

double lowest_or_highest_z(const RobotModel& model, bool highest) {
  double extreme = highest ? -std::numeric_limits<double>::infinity()
                           : std::numeric_limits<double>::infinity();
  for (const Body& body : model.bodies) {
    const auto consider = [&](const Shape& shape) {
      const double centre = body.position.z() + shape.offset.z();
      const double half = half_height(shape);
      extreme = highest ? std::max(extreme, centre + half) : std::min(extreme, centre - half);
    };
    consider(body.shape);
    for (const Shape& geom : body.extra_geoms) consider(geom);
  }
  return extreme;
}

}  // namespace

int RobotModel::body_index(const std::string& body_name) const {
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    if (bodies[i].name == body_name) return static_cast<int>(i);
  }
  return -1;
}

int RobotModel::joint_index(const std::string& joint_name) const {
  for (std::size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == joint_name) return static_cast<int>(i);
  }
  return -1;
}

double RobotModel::total_mass() const {
  double mass = 0.0;
  for (const Body& body : bodies) mass += body.mass;
  return mass;
}

double RobotModel::lowest_point_z() const { return lowest_or_highest_z(*this, false); }
double RobotModel::highest_point_z() const { return lowest_or_highest_z(*this, true); }

std::shared_ptr<const RobotModel> parse_model(const std::string& json_text,
                                              const std::string& source) {
  try {
    return std::make_shared<const RobotModel>(read_model(parse_json_rejecting_duplicate_keys(json_text)));
  } catch (const ModelError& error) {
    if (source.empty()) throw;
    throw ModelError(source + ": " + error.what());
  }
}

std::shared_ptr<const RobotModel> load_model_file(const std::string& path) {
  // C stdio rather than iostreams: errno then says why an open or read failed.
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) {
    throw ModelError(path + ": cannot open: " + std::generic_category().message(errno));
  }
  std::string text;
  std::array<char, 65536> buffer{};
  std::size_t got = 0;
  while ((got = std::fread(buffer.data(), 1, buffer.size(), file)) > 0) text.append(buffer.data(), got);
  const bool read_failed = std::ferror(file) != 0;
  const int read_errno = errno;
  std::fclose(file);
  if (read_failed) throw ModelError(path + ": cannot read: " + std::generic_category().message(read_errno));
  return parse_model(text, path);
}

std::string to_json(const RobotModel& model, int indent) {
  const auto vector3 = [](const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); };
  const auto body_name = [&model](int index) { return model.bodies.at(static_cast<std::size_t>(index)).name; };

  json bodies = json::array();
  for (const Body& body : model.bodies) {
    json extra_geoms = json::array();
    for (const Shape& geom : body.extra_geoms) extra_geoms.push_back(write_shape(geom));
    bodies.push_back({{"name", body.name},
                      {"mass", body.mass},
                      {"position", vector3(body.position)},
                      {"shape", write_shape(body.shape)},
                      {"extra_geoms", extra_geoms},
                      {"foot", body.is_foot}});
  }
  json joints = json::array();
  for (const Joint& joint : model.joints) {
    joints.push_back({{"name", joint.name},
                      {"parent", body_name(joint.parent)},
                      {"child", body_name(joint.child)},
                      {"anchor", vector3(joint.anchor)},
                      {"axis", vector3(joint.axis)},
                      {"limits", {joint.lo, joint.hi}},
                      {"start_units", joint.start_units},
                      {"servo", write_servo(joint.servo)}});
  }
  const json document = {{"name", model.name},
                         {"world", write_world(model.world)},
                         {"bodies", bodies},
                         {"joints", joints},
                         {"head", {{"body", body_name(model.head_body)}, {"offset", vector3(model.head_offset)}}},
                         {"torso", body_name(model.torso_body)},
                         {"sensors", write_sensors(model)},
                         {"scene", write_scene(model.scene)},
                         {"faults", model.faults.to_string()}};
  return document.dump(indent);
}

std::string content_hash(const RobotModel& model) { return sha256_hex(to_json(model, -1)); }

std::string intact_content_hash(const RobotModel& model) {
  RobotModel intact = model;
  intact.faults = FaultSet{};
  return content_hash(intact);
}

std::string mirrored_name(std::string_view name) {
  const std::size_t part_end = std::min(name.find('.'), name.size());
  std::string out(name);
  if (part_end > 2 && name[part_end - 2] == '_' && (name[part_end - 1] == 'l' || name[part_end - 1] == 'r'))
    out[part_end - 1] = name[part_end - 1] == 'l' ? 'r' : 'l';
  return out;
}

}  // namespace regait::models
