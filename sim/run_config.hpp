// The configuration of an evolution or replay: a preset name ("default", "paper") or
// a JSON file {"preset": "...", "evolution": {...}, "evaluation": {...}}
// (docs/configuration.md). Both sections start from the preset's values.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "evolution/config.hpp"
#include "sim/evaluation_config.hpp"

namespace regait::sim {

struct RunConfig {
  std::string preset = "default";
  evolution::EvolutionConfig evolution;
  EvaluationConfig evaluation;
};

RunConfig run_preset(const std::string& name);  // throws evolution::ConfigError
// NAME or FILE: a preset name, else a JSON file; errors name the file and the key.
RunConfig load_run_config(const std::string& name_or_path);
RunConfig run_config_from_json(const nlohmann::json& document);
nlohmann::json to_json(const RunConfig& config);

}  // namespace regait::sim
