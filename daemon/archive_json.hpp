// The JSON form of archive values, the same for `regait archive ... --json` and the REST
// API (docs/archive.md, docs/api.md): one spelling of every key.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "storage/archive.hpp"

namespace regait::cli {

nlohmann::json optional_json(const std::optional<std::string>& value);
nlohmann::json optional_json(const std::optional<std::int64_t>& value);
nlohmann::json to_json(const storage::StoredGenome& genome);
nlohmann::json to_json(const storage::EvaluationNumbers& numbers);
// The numbers, flat, with the body condition and the simulator version.
nlohmann::json to_json(const storage::StoredEvaluation& evaluation);
nlohmann::json to_json(const storage::Lineage& lineage);
// `body`: the run's body condition, if it has one.
nlohmann::json to_json(const storage::Run& run, const std::optional<storage::BodyCondition>& body);

}  // namespace regait::cli
