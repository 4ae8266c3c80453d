// The JSON form of archive values, the same for `regait archive ... --json` and the REST
// API (docs/archive.md, docs/api.md): one spelling of every key.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "storage/archive.hpp"

namespace regait::storage {

nlohmann::json optional_json(const std::optional<std::string>& value);
nlohmann::json optional_json(const std::optional<std::int64_t>& value);
nlohmann::json to_json(const StoredGenome& genome);
nlohmann::json to_json(const EvaluationNumbers& numbers);
// The numbers, flat, with the body condition and the simulator version.
nlohmann::json to_json(const StoredEvaluation& evaluation);
nlohmann::json to_json(const Lineage& lineage);
// `body`: the run's body condition, if it has one.
nlohmann::json to_json(const Run& run, const std::optional<BodyCondition>& body);

}  // namespace regait::storage
