// regait model validate | show | apply: robot model files and body conditions.
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "models/faults.hpp"

namespace regait::cli {

namespace {

using nlohmann::json;

constexpr const char* kModelUsage = R"(usage: regait model SUBCOMMAND [options]

Robot model files (docs/model-format.md) and faults applied to them (docs/faults.md).

subcommands:
  validate FILE                           check a model file; exit 0 if it loads
  show FILE [--faults SPEC] [--json]      print bodies, joints, servos, sensors
  apply FILE --faults SPEC --out FILE     write the damaged model

Run 'regait model SUBCOMMAND --help' for its options.
)";

std::string shape_text(const models::Shape& s) {
  std::ostringstream out;
  out << std::setprecision(3);
  switch (s.kind) {
    case models::ShapeKind::box: out << "box " << s.size.x() << "x" << s.size.y() << "x" << s.size.z(); break;
    case models::ShapeKind::capsule: out << "capsule r" << s.size.x() << " l" << s.size.y(); break;
    case models::ShapeKind::sphere: out << "sphere r" << s.size.x(); break;
  }
  return out.str();
}


// Pads to `width` columns counting UTF-8 code points (the units have ° and ²).
std::string pad(const std::string& text, std::size_t width) {
  std::size_t columns = 0;
  for (const char c : text) columns += (static_cast<unsigned char>(c) & 0xC0) != 0x80 ? 1 : 0;
  return text + std::string(columns < width ? width - columns : 1, ' ');
}

json condition_json(const models::JointCondition& c) {
  json out = {{"limp", c.limp}, {"locked", c.locked}, {"torque_factor", c.torque_factor},
              {"offset_units", c.offset_units}, {"drift_units_per_c", c.drift_units_per_c}};
  if (c.locked) out["locked_units"] = std::isnan(c.locked_units) ? json(nullptr) : json(c.locked_units);
  return out;
}

// The model as arrays of named elements, with the body condition resolved.
json model_json(const models::RobotModel& m) {
  const models::BodyCondition condition = models::body_condition(m);
  const std::vector<models::SensorChannel> channels = models::sensor_channels(m);
  const json canonical = json::parse(models::to_json(m, -1));
  json bodies = json::array();
  for (std::size_t b = 0; b < m.bodies.size(); ++b) {
    json body = canonical["bodies"][b];
    bodies.push_back(body);
  }
  json joints = json::array();
  json servos = json::array();
  for (std::size_t j = 0; j < m.joints.size(); ++j) {
    json joint = canonical["joints"][j];
    json servo = joint["servo"];
    joint.erase("servo");
    joints.push_back(joint);
    servo["name"] = m.joints[j].name;
    servo["condition"] = condition_json(condition.joints[j]);
    servo["effective_stall_torque"] = condition.joints[j].limp ? 0.0
                                                               : m.joints[j].servo.stall_torque *
                                                                     condition.joints[j].torque_factor;
    servos.push_back(servo);
  }
  json sensors = json::array();
  for (std::size_t c = 0; c < channels.size(); ++c) {
    sensors.push_back({{"name", channels[c].name},
                       {"unit", channels[c].unit},
                       {"noise", condition.channels[c].noise},
                       {"dead", condition.channels[c].dead}});
  }
  return {{"name", m.name},
          {"hash", models::content_hash(m)},
          {"faults", m.faults.to_string()},
          {"fault_list", m.faults.to_json()},
          {"total_mass_kg", m.total_mass()},
          {"world", canonical["world"]},
          {"bodies", bodies},
          {"joints", joints},
          {"servos", servos},
          {"sensors", sensors},
          {"sensor_config", canonical["sensors"]},
          {"scene", canonical["scene"]},
          {"head", canonical["head"]},
          {"torso", canonical["torso"]}};
}

void print_table(const models::RobotModel& m) {
  const models::BodyCondition condition = models::body_condition(m);
  const std::vector<models::SensorChannel> channels = models::sensor_channels(m);
  std::cout << "model   " << m.name << "\n"
            << "hash    " << models::content_hash(m) << "\n"
            << "faults  " << (m.faults.empty() ? "none (intact)" : m.faults.to_string()) << "\n"
            << std::fixed << std::setprecision(3) << "mass    " << m.total_mass() << " kg, "
            << m.bodies.size() << " bodies, " << m.joints.size() << " joints, " << channels.size()
            << " sensor channels\n\n";

  std::cout << "bodies\n  " << std::left << std::setw(14) << "name" << std::right << std::setw(8) << "kg"
            << "  " << std::left << std::setw(24) << "shape" << "position (m)\n";
  for (const models::Body& b : m.bodies) {
    std::cout << "  " << std::left << std::setw(14) << b.name << std::right << std::setw(8) << b.mass << "  "
              << std::left << std::setw(24) << shape_text(b.shape) << b.position.x() << " " << b.position.y()
              << " " << b.position.z() << (b.is_foot ? "  foot" : "") << "\n";
  }

  std::cout << "\njoints and servos\n  " << std::left << std::setw(15) << "name" << std::setw(12) << "parent"
            << std::setw(12) << "child" << std::right << std::setw(7) << "start" << std::setw(15)
            << "limits (rad)" << std::setw(9) << "N·m" << std::setw(8) << "rad/s" << std::setw(8) << "rise°C"
            << std::setw(8) << "drift" << "  condition\n";
  for (std::size_t j = 0; j < m.joints.size(); ++j) {
    const models::Joint& joint = m.joints[j];
    const models::JointCondition& c = condition.joints[j];
    std::string state;
    if (c.limp) state += "limp ";
    if (c.locked) {
      std::ostringstream l;
      l << "locked@";
      if (std::isnan(c.locked_units)) l << "start"; else l << std::defaultfloat << c.locked_units;
      state += l.str() + " ";
    }
    if (c.torque_factor != 1.0) state += "weak x" + json(c.torque_factor).dump() + " ";
    if (c.offset_units != 0.0) state += "offset " + json(c.offset_units).dump() + " ";
    if (c.drift_units_per_c != joint.servo.drift_units_per_c) state += "drift fault ";
    if (state.empty()) state = "ok";
    std::ostringstream limits;
    limits << std::fixed << std::setprecision(2) << joint.lo << ".." << joint.hi;
    std::cout << "  " << std::left << std::setw(15) << joint.name << std::setw(12)
              << m.bodies[static_cast<std::size_t>(joint.parent)].name << std::setw(12)
              << m.bodies[static_cast<std::size_t>(joint.child)].name << std::right << std::setprecision(0)
              << std::setw(7) << joint.start_units << std::setw(15) << limits.str() << std::setprecision(2)
              << std::setw(9) << joint.servo.stall_torque * (c.limp ? 0.0 : c.torque_factor) << std::setw(8)
              << joint.servo.max_speed << std::setprecision(0) << std::setw(8) << joint.servo.thermal_rise_c
              << std::setprecision(3) << std::setw(8) << c.drift_units_per_c << "  " << state << "\n";
  }

  std::cout << "\nsensors\n  " << pad("channel", 27) << pad("unit", 18) << std::right << std::setw(10) << "noise"
            << "  state\n";
  for (std::size_t c = 0; c < channels.size(); ++c) {
    std::cout << "  " << pad(channels[c].name, 27) << pad(std::string(channels[c].unit), 18) << std::right << std::setprecision(4) << std::setw(10) << condition.channels[c].noise << "  "
              << (condition.channels[c].dead ? "dead" : "ok") << "\n";
  }
  if (!m.scene.obstacles.empty() || m.scene.target) {
    std::cout << "\nscene\n" << std::setprecision(3);
    for (const models::Obstacle& o : m.scene.obstacles) {
      std::cout << "  obstacle " << o.name << ": box " << o.size.x() << "x" << o.size.y() << "x" << o.size.z()
                << " at " << o.position.x() << " " << o.position.y() << " " << o.position.z() << "\n";
    }
    if (const auto& t = m.scene.target) {
      std::cout << "  target: " << t->colour << " marker r" << t->radius << " at " << t->position.x() << " "
                << t->position.y() << " " << t->position.z() << "\n";
    }
  }
}

int model_validate(int argc, char** argv) {
  ArgParser args("model validate", "Checks a robot model file (and its faults); exit 0 if it loads, 2 if not.");
  args.positional("FILE", "a robot model file (JSON, docs/model-format.md)");
  if (!args.parse(argc, argv)) return 0;
  const auto model = models::load_model_file(args.positionals()[0]);
  std::cout << args.positionals()[0] << ": ok: model '" << model->name << "', " << model->bodies.size()
            << " bodies, " << model->joints.size() << " joints, " << models::sensor_channels(*model).size()
            << " sensor channels, faults " << (model->faults.empty() ? "none" : model->faults.to_string())
            << ", hash " << models::content_hash(*model) << "\n";
  return 0;
}

int model_show(int argc, char** argv) {
  ArgParser args("model show",
                 "Prints a robot model as tables of bodies, joints and servos, and sensor channels,\n"
                 "with faults applied.");
  args.positional("FILE", "a robot model file")
      .option("faults", "SPEC", "faults to apply: a canonical string (knee_l:locked@120) or a JSON file")
      .flag("json", "print JSON with arrays bodies, joints, servos, sensors (each element has \"name\")");
  if (!args.parse(argc, argv)) return 0;
  const auto model = load_model_with_faults(args.positionals()[0], args.get_or("faults", ""));
  if (args.has("json")) {
    std::cout << model_json(*model).dump(2) << "\n";
  } else {
    print_table(*model);
  }
  return 0;
}

int model_apply(int argc, char** argv) {
  ArgParser args("model apply",
                 "Writes the damaged model: FILE with the faults of SPEC added (docs/faults.md). The\n"
                 "output is a model file; its hash names the body condition.");
  args.positional("FILE", "a robot model file")
      .option("faults", "SPEC", "faults to apply: a canonical string or a JSON file (required)")
      .option("out", "FILE", "where to write the damaged model (required)");
  if (!args.parse(argc, argv)) return 0;
  if (!args.has("faults")) throw UsageError("missing --faults SPEC");
  if (!args.has("out")) throw UsageError("missing --out FILE");
  const auto model = load_model_with_faults(args.positionals()[0], *args.get("faults"));
  const std::string out_path = *args.get("out");
  {
    std::ofstream out(out_path);
    out << models::to_json(*model) << "\n";
    if (!out) throw std::runtime_error(out_path + ": cannot write");
  }
  std::cout << json{{"out", out_path}, {"faults", model->faults.to_string()}, {"hash", models::content_hash(*model)}}.dump()
            << "\n";
  return 0;
}

}  // namespace

int cmd_model(int argc, char** argv) {
  if (argc < 1 || std::strcmp(argv[0], "--help") == 0 || std::strcmp(argv[0], "help") == 0) {
    std::cout << kModelUsage;
    return argc < 1 ? 2 : 0;
  }
  const std::string sub = argv[0];
  if (sub == "validate") return model_validate(argc - 1, argv + 1);
  if (sub == "show") return model_show(argc - 1, argv + 1);
  if (sub == "apply") return model_apply(argc - 1, argv + 1);
  throw UsageError("unknown subcommand '" + sub + "' (validate, show, apply)");
}

}  // namespace regait::cli
