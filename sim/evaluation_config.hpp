// The "evaluation" section of a configuration file: how a genome is simulated and
// scored. Keys are EvaluationConfig's fields; "fitness" is an object of FitnessConfig's.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string_view>

#include "sim/evaluation.hpp"

namespace regait::sim {

// "default" (regait's walking setup) or "paper" (the literal reading: one program run
// per tick, eq. 2, no settle time). Throws std::invalid_argument for other names.
EvaluationConfig evaluation_preset(std::string_view name);

// Rejects unknown keys, wrong types and out-of-range values with
// evolution::ConfigError("evaluation.<key>: ..."). Missing keys keep `base`'s value.
EvaluationConfig evaluation_config_from_json(const nlohmann::json& section,
                                             const EvaluationConfig& base);
nlohmann::json to_json(const EvaluationConfig& config);

}  // namespace regait::sim
