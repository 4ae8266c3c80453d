#include "daemon/repertoire.hpp"

#include <algorithm>

#include "base/log.hpp"
#include "evolution/genome.hpp"

namespace regait::daemon {

storage::EvaluationNumbers to_numbers(const evolution::Outcome& o) noexcept {
  return {o.fitness, o.distance_m, o.lateral_m, o.heading_deg, o.survived_ticks, o.fell, o.steps, o.slip_m,
          o.energy_j, o.diverged};
}

storage::GenomeRecord genome_record(const evolution::Genome& genome, const std::optional<evolution::Parents>& parents) {
  storage::GenomeRecord record;
  record.hash = evolution::content_hash(genome);
  record.text = evolution::to_text(genome);
  record.length = static_cast<int>(genome.size());
  if (parents) {
    record.parent1 = parents->first;
    record.parent2 = parents->second;
  }
  return record;
}

evolution::Outcome to_outcome(const storage::EvaluationNumbers& n) noexcept {
  return {n.fitness, n.distance_m, n.lateral_m, n.heading_deg, n.survived_ticks, n.fell, n.steps, n.slip_m,
          n.energy_j, n.diverged};
}

Repertoire::Repertoire(sim::EvaluationConfig evaluation, evolution::JointLayout layout, RepertoireConfig config)
    : evaluation_(std::move(evaluation)), layout_(layout), config_(config) {}

bool Repertoire::add(const std::string& condition, const evolution::Genome& genome, const evolution::Outcome& outcome) {
  return add(condition, nullptr, outcome, &genome);
}

bool Repertoire::add(const std::string& condition, std::shared_ptr<const DeployedController> controller,
                     const evolution::Outcome& outcome) {
  return add(condition, std::move(controller), outcome, nullptr);
}

bool Repertoire::add(const std::string& condition, std::shared_ptr<const DeployedController> controller,
                     const evolution::Outcome& outcome, const evolution::Genome* genome) {
  const std::string hash = controller ? controller->hash : evolution::content_hash(*genome);
  known_.put(hash + "|" + condition, outcome);
  if (condition.empty()) return false;
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const RepertoireEntry& e) { return e.condition == condition; });
  if (it != entries_.end()) {
    if (it->controller->hash == hash) {
      it->outcome = outcome;
      return false;
    }
    if (compare_on_damaged_body(outcome, it->outcome, policy_, 0.0) <= 0) return false;
  }
  if (!controller) controller = std::make_shared<const DeployedController>(*genome, evaluation_, layout_);
  if (it != entries_.end()) {
    it->controller = std::move(controller);
    it->outcome = outcome;
    return true;
  }
  RepertoireEntry entry;
  entry.condition = condition;
  entry.faults = storage::parse_fault_key(condition);
  entry.controller = std::move(controller);
  entry.outcome = outcome;
  entries_.push_back(std::move(entry));
  return true;
}

std::optional<RepertoireMatch> Repertoire::nearest(const models::FaultSet& diagnosed) const {
  if (diagnosed.empty()) return std::nullopt;
  const std::string wanted_text = diagnosed.to_string();
  const std::vector<storage::FaultKeyEntry> wanted = storage::parse_fault_key(wanted_text);
  std::optional<RepertoireMatch> best;
  for (const RepertoireEntry& e : entries_) {
    const storage::ConditionSimilarity s = storage::compare_fault_keys(wanted_text, wanted, e.condition, e.faults);
    const bool same_faults = s.same_targets && s.extra_faults == 0 &&
                             s.shared_kinds == static_cast<int>(wanted.size()) && e.faults.size() == wanted.size();
    if (!same_faults || s.param_distance > config_.max_param_distance) continue;
    if (!best || storage::nearer(s, best->similarity)) best = RepertoireMatch{&e, s};
  }
  return best;
}

std::optional<evolution::Outcome> Repertoire::known(const std::string& genome_hash, const std::string& condition) const {
  return known_.find(genome_hash + "|" + condition);
}

void Repertoire::load(const storage::Archive& archive, const std::string& model_hash, const std::string& sim_version) {
  for (const storage::NearCondition& near : archive.nearest_body_conditions(model_hash, "", 10000)) {
    const std::string& condition = near.condition.faults;
    if (condition.empty()) continue;
    for (const storage::RankedGenome& r :
         archive.best({near.condition.id, storage::RankBy::fitness, config_.candidates_per_condition, sim_version})) {
      try {
        add(condition, evolution::parse_genome(r.genome.text), to_outcome(r.evaluation.numbers));
      } catch (const std::exception& e) {
        log::warn("repertoire.genome_skipped", {{"genome", r.genome.hash.substr(0, 12)}, {"condition", condition},
                                                {"what", e.what()}});
      }
    }
  }
}

void Repertoire::remember(const storage::Archive& archive, const std::string& genome_hash,
                          const std::string& sim_version) {
  for (const storage::StoredEvaluation& e : archive.evaluations(genome_hash)) {
    if (e.sim_version != sim_version) continue;
    known_.put(genome_hash + "|" + e.body_condition.faults, to_outcome(e.numbers));
  }
}

}  // namespace regait::daemon
