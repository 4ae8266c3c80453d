#include "sim/evaluation_config.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "evolution/config.hpp"

namespace regait::sim {

namespace {

using evolution::ConfigError;
using nlohmann::json;

[[noreturn]] void fail(const std::string& key, const std::string& what) {
  throw ConfigError("evaluation." + key + ": " + what);
}

std::string shown(const json& v) { return v.dump(); }

int read_int(const json& v, const std::string& key, int min, int max) {
  if (!v.is_number_integer()) fail(key, "expected an integer, got " + shown(v));
  const auto x = v.get<long long>();
  if (x < min || x > max)
    fail(key, "expected an integer in " + std::to_string(min) + ".." + std::to_string(max) +
                  ", got " + shown(v));
  return static_cast<int>(x);
}

double read_number(const json& v, const std::string& key, double min, double max) {
  if (!v.is_number()) fail(key, "expected a number, got " + shown(v));
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < min || x > max) {
    std::ostringstream range;
    range << min << ".." << max;
    fail(key, "expected a number in " + range.str() + ", got " + shown(v));
  }
  return x;
}

constexpr double kDegree = std::numbers::pi / 180.0;

FitnessConfig fitness_from_json(const json& section, FitnessConfig f) {
  if (!section.is_object()) fail("fitness", "expected an object, got " + shown(section));
  for (const auto& [key, v] : section.items()) {
    const std::string path = "fitness." + key;
    if (key == "kind") {
      if (!v.is_string()) fail(path, "expected \"walk\" or \"paper\", got " + shown(v));
      try {
        f.kind = fitness_kind_from_string(v.get<std::string>());
      } catch (const std::invalid_argument& e) {
        fail(path, e.what());
      }
    } else if (key == "paper_w") {
      f.paper_w = read_number(v, path, 0, 1e6);
    } else if (key == "step_length_m") {
      f.step_length_m = read_number(v, path, 0, 1);
    } else if (key == "slip_weight") {
      f.slip_weight = read_number(v, path, 0, 1e3);
    } else if (key == "lateral_weight") {
      f.lateral_weight = read_number(v, path, 0, 1e3);
    } else if (key == "heading_weight") {
      f.heading_weight = read_number(v, path, 0, 1e3);
    } else if (key == "fall_penalty") {
      f.fall_penalty = read_number(v, path, 0, 1e3);
    } else if (key == "step_bonus_m") {
      f.step_bonus_m = read_number(v, path, 0, 1);
    } else if (key == "forward_step_bonus_m") {
      f.forward_step_bonus_m = read_number(v, path, 0, 1);
    } else if (key == "step_bonus_max") {
      f.step_bonus_max = read_int(v, path, 0, 1'000'000);
    } else {
      fail(path, "unknown key");
    }
  }
  return f;
}

}  // namespace

EvaluationConfig evaluation_preset(std::string_view name) {
  EvaluationConfig c;
  if (name == "default") return c;
  if (name == "paper") {
    c.controller = {.transition_ticks = 1,
                    .inputs = evolution::ControllerInputs::commanded,
                    .origin = evolution::StateOrigin::zero,
                    .units_per_register = 1.0,
                    .clock_period = 0,
                    .mirror = false,
                    .flat_feet = false};
    c.settle_ticks = 0;
    c.stall_ticks = 0;
    c.fitness.kind = FitnessKind::paper;
    return c;
  }
  throw std::invalid_argument("unknown preset '" + std::string(name) + "' (expected default or paper)");
}

EvaluationConfig evaluation_config_from_json(const json& section, const EvaluationConfig& base) {
  if (!section.is_object()) throw ConfigError("evaluation: expected an object, got " + shown(section));
  EvaluationConfig c = base;
  for (const auto& [key, v] : section.items()) {
    if (key == "ticks") {
      c.ticks = read_int(v, key, 1, 10'000'000);
    } else if (key == "settle_ticks") {
      c.settle_ticks = read_int(v, key, 0, 100'000);
    } else if (key == "transition_ticks") {
      c.controller.transition_ticks = read_int(v, key, 1, 10'000);
    } else if (key == "inputs") {
      if (v == "commanded") c.controller.inputs = evolution::ControllerInputs::commanded;
      else if (v == "measured") c.controller.inputs = evolution::ControllerInputs::measured;
      else fail(key, "expected \"commanded\" or \"measured\", got " + shown(v));
    } else if (key == "state_origin") {
      if (v == "zero") c.controller.origin = evolution::StateOrigin::zero;
      else if (v == "start_pose") c.controller.origin = evolution::StateOrigin::start_pose;
      else fail(key, "expected \"zero\" or \"start_pose\", got " + shown(v));
    } else if (key == "units_per_register") {
      c.controller.units_per_register = read_number(v, key, 1e-3, 255);
    } else if (key == "clock_period") {
      c.controller.clock_period = read_int(v, key, 0, 10'000);
    } else if (key == "flat_feet") {
      if (!v.is_boolean()) fail(key, "expected true or false, got " + shown(v));
      c.controller.flat_feet = v.get<bool>();
    } else if (key == "mirror") {
      if (!v.is_boolean()) fail(key, "expected true or false, got " + shown(v));
      c.controller.mirror = v.get<bool>();
    } else if (key == "fall_height_fraction") {
      c.fall_height_fraction = read_number(v, key, 0, 1);
    } else if (key == "fall_tilt_deg") {
      c.fall_tilt_rad = read_number(v, key, 1, 180) * kDegree;
    } else if (key == "step_min_air_ticks") {
      c.step_min_air_ticks = read_int(v, key, 1, 10'000);
    } else if (key == "step_min_clearance_m") {
      c.step_min_clearance_m = read_number(v, key, 0, 1);
    } else if (key == "forward_step_min_m") {
      c.forward_step_min_m = read_number(v, key, 0, 1);
    } else if (key == "stop_at_rest") {
      if (!v.is_boolean()) fail(key, "expected true or false, got " + shown(v));
      c.stop_at_rest = v.get<bool>();
    } else if (key == "stall_ticks") {
      c.stall_ticks = read_int(v, key, 0, 10'000'000);
    } else if (key == "rest_ticks") {
      c.rest_ticks = read_int(v, key, 1, 1'000'000);
    } else if (key == "rest_speed_m_s") {
      c.rest_speed_m_s = read_number(v, key, 0, 1);
    } else if (key == "rest_angular_speed_rad_s") {
      c.rest_angular_speed_rad_s = read_number(v, key, 0, 10);
    } else if (key == "fitness") {
      c.fitness = fitness_from_json(v, c.fitness);
    } else {
      fail(key, "unknown key");
    }
  }
  try {
    evolution::validate(c.controller);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(std::string("evaluation: ") + e.what());
  }
  return c;
}

json to_json(const EvaluationConfig& c) {
  return json{
      {"ticks", c.ticks},
      {"settle_ticks", c.settle_ticks},
      {"transition_ticks", c.controller.transition_ticks},
      {"inputs", c.controller.inputs == evolution::ControllerInputs::measured ? "measured" : "commanded"},
      {"state_origin", c.controller.origin == evolution::StateOrigin::zero ? "zero" : "start_pose"},
      {"units_per_register", c.controller.units_per_register},
      {"clock_period", c.controller.clock_period},
      {"mirror", c.controller.mirror},
      {"flat_feet", c.controller.flat_feet},
      {"fall_height_fraction", c.fall_height_fraction},
      {"fall_tilt_deg", c.fall_tilt_rad / kDegree},
      {"step_min_air_ticks", c.step_min_air_ticks},
      {"step_min_clearance_m", c.step_min_clearance_m},
      {"forward_step_min_m", c.forward_step_min_m},
      {"stop_at_rest", c.stop_at_rest},
      {"stall_ticks", c.stall_ticks},
      {"rest_ticks", c.rest_ticks},
      {"rest_speed_m_s", c.rest_speed_m_s},
      {"rest_angular_speed_rad_s", c.rest_angular_speed_rad_s},
      {"fitness",
       {{"kind", to_string(c.fitness.kind)},
        {"paper_w", c.fitness.paper_w},
        {"step_length_m", c.fitness.step_length_m},
        {"slip_weight", c.fitness.slip_weight},
        {"lateral_weight", c.fitness.lateral_weight},
        {"heading_weight", c.fitness.heading_weight},
        {"fall_penalty", c.fitness.fall_penalty},
        {"step_bonus_m", c.fitness.step_bonus_m},
        {"step_bonus_max", c.fitness.step_bonus_max},
        {"forward_step_bonus_m", c.fitness.forward_step_bonus_m}}},
  };
}

}  // namespace regait::sim
