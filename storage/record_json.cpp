#include "storage/record_json.hpp"

namespace regait::storage {

nlohmann::json optional_json(const std::optional<std::string>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}
nlohmann::json optional_json(const std::optional<std::int64_t>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}

nlohmann::json to_json(const StoredGenome& g) {
  return {{"hash", g.hash},
          {"kind", to_string(g.kind)},
          {"length", g.length},
          {"text", g.text},
          {"parent1", optional_json(g.parent1)},
          {"parent2", optional_json(g.parent2)},
          {"origin_run", optional_json(g.origin_run)},
          {"created_at", g.created_at}};
}

nlohmann::json to_json(const EvaluationNumbers& n) {
  return {{"fitness", n.fitness},       {"distance_m", n.distance_m},
          {"lateral_m", n.lateral_m},   {"heading_deg", n.heading_deg},
          {"survived_ticks", n.survived_ticks}, {"fell", n.fell},
          {"steps", n.steps},           {"slip_m", n.slip_m},
          {"energy_j", n.energy_j},     {"diverged", n.diverged}};
}

nlohmann::json to_json(const StoredEvaluation& e) {
  nlohmann::json j = to_json(e.numbers);
  j["model_hash"] = e.body_condition.model_hash;
  j["model_name"] = e.body_condition.model_name;
  j["faults"] = e.body_condition.faults;
  j["sim_version"] = e.sim_version;
  j["evaluated_at"] = e.evaluated_at;
  return j;
}

nlohmann::json to_json(const Lineage& lineage) {
  nlohmann::json ancestors = nlohmann::json::array();
  for (const LineageEntry& a : lineage.ancestors) {
    ancestors.push_back({{"hash", a.hash},
                         {"depth", a.depth},
                         {"genome", a.genome ? to_json(*a.genome) : nlohmann::json(nullptr)}});
  }
  return {{"ancestors", ancestors}, {"truncated", lineage.truncated}};
}

nlohmann::json to_json(const Run& run, const std::optional<BodyCondition>& body) {
  nlohmann::json j = {{"id", run.id},
                      {"kind", to_string(run.kind)},
                      {"status", to_string(run.status)},
                      {"seed", run.seed},
                      {"started_at", run.started_at},
                      {"ended_at", optional_json(run.ended_at)},
                      {"best_genome", optional_json(run.best_genome_hash)},
                      {"body_condition", nullptr},
                      {"config", nlohmann::json::parse(run.config_json, nullptr, false)}};
  if (body) {
    j["body_condition"] = {{"id", body->id}, {"model_hash", body->model_hash},
                           {"model_name", body->model_name}, {"faults", body->faults}};
  }
  return j;
}

}  // namespace regait::storage
