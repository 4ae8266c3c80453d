#include "sim/run_config.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace regait::sim {

using evolution::ConfigError;
using nlohmann::json;

namespace {

// What the evolution engine must know of the controller: a clock gives two more
// readable registers.
RunConfig& derive_source_registers(RunConfig& c) {
  c.evolution.source_registers =
      c.evaluation.controller.clock_period > 0 ? evolution::kRegisterCount : evolution::kPaperRegisterCount;
  return c;
}

}  // namespace

RunConfig run_preset(const std::string& name) {
  if (name != "default" && name != "paper")
    throw ConfigError("unknown configuration '" + name +
                      "' (expected default, paper or a JSON file that exists)");
  RunConfig c;
  c.preset = name;
  c.evolution = evolution::evolution_preset(name);
  c.evaluation = evaluation_preset(name);
  return derive_source_registers(c);
}

RunConfig run_config_from_json(const json& document) {
  if (!document.is_object()) throw ConfigError("expected a JSON object at the top level");
  std::string preset = "default";
  if (const auto it = document.find("preset"); it != document.end()) {
    if (!it->is_string()) throw ConfigError("preset: expected \"default\" or \"paper\"");
    preset = it->get<std::string>();
  }
  RunConfig c = run_preset(preset);
  for (const auto& [key, value] : document.items()) {
    if (key == "preset") continue;
    if (key == "evolution") {
      json section = value;
      if (section.is_object() && !section.contains("preset")) section["preset"] = preset;
      c.evolution = evolution::evolution_config_from_json(section);
    } else if (key == "evaluation") {
      c.evaluation = evaluation_config_from_json(value, c.evaluation);
    } else {
      throw ConfigError(key + ": unknown key (expected preset, evolution, evaluation)");
    }
  }
  return derive_source_registers(c);
}

RunConfig load_run_config(const std::string& name_or_path) {
  if (name_or_path == "default" || name_or_path == "paper") return run_preset(name_or_path);
  std::ifstream in(name_or_path);
  if (!in) {
    if (name_or_path.find('/') == std::string::npos && name_or_path.find('.') == std::string::npos)
      return run_preset(name_or_path);  // names the unknown preset
    throw ConfigError(name_or_path + ": cannot open the configuration file");
  }
  std::stringstream text;
  text << in.rdbuf();
  json document;
  try {
    document = json::parse(text.str());
  } catch (const json::exception& e) {  // parse_error, or out_of_range 406: a number like 1e999
    throw ConfigError(name_or_path + ": invalid JSON: " + e.what());
  }
  try {
    return run_config_from_json(document);
  } catch (const ConfigError& e) {
    throw ConfigError(name_or_path + ": " + e.what());
  }
}

json to_json(const RunConfig& c) {
  json evo = evolution::to_json(c.evolution);
  return json{{"preset", c.preset}, {"evolution", evo}, {"evaluation", to_json(c.evaluation)}};
}

}  // namespace regait::sim
