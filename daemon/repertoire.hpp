// The fault repertoire as the supervisor deploys from it (issue 12; docs/daemon.md,
// "Repertoire"): for every body condition the archive holds evaluations on, the genome
// that serves that body best by the damaged-body ranking (RecoveryPolicy), its outcome
// there and its controller compiled ahead; and what other genomes (the walkers the robot
// runs) are known to do on those conditions. On a diagnosis the supervisor looks up the
// nearest condition and swaps in its controller without simulating, compiling or asking
// SQLite: nearest() and known() are in-memory searches over a few hundred entries.
//
// `regait repertoire build` fills the archive with such conditions ahead of time; every
// recovery adds what it finds. One thread (the supervisor's).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "daemon/bounded_cache.hpp"
#include "daemon/control_tick.hpp"
#include "daemon/recovery_policy.hpp"
#include "evolution/evaluator.hpp"
#include "evolution/genome.hpp"
#include "evolution/population.hpp"
#include "models/fault_set.hpp"
#include "storage/archive.hpp"
#include "storage/fault_key.hpp"

namespace regait::daemon {

// evolution::Outcome <-> the archive's numbers, field for field.
storage::EvaluationNumbers to_numbers(const evolution::Outcome& outcome) noexcept;
// A genome as the archive stores it (hash, text, length, the parents' hashes if known).
storage::GenomeRecord genome_record(const evolution::Genome& genome,
                                    const std::optional<evolution::Parents>& parents = std::nullopt);
evolution::Outcome to_outcome(const storage::EvaluationNumbers& numbers) noexcept;

struct RepertoireEntry {
  std::string condition;                      // canonical FaultSet string, never "" (intact)
  std::vector<storage::FaultKeyEntry> faults;  // parsed, for the similarity
  std::shared_ptr<const DeployedController> controller;  // the genome, compiled
  evolution::Outcome outcome;                 // of that genome on this condition
};

struct RepertoireMatch {
  const RepertoireEntry* entry = nullptr;
  storage::ConditionSimilarity similarity;
};

struct RepertoireConfig {
  // The nearest condition is taken only if it has every diagnosed (target, kind), no
  // other fault, and parameters this close (storage::ConditionSimilarity::param_distance,
  // a sum of |a - b| / max(1, |a|, |b|): 0.1 is a knee locked 10 units from 100 away).
  double max_param_distance = 0.15;
  int candidates_per_condition = 20;  // archived genomes per condition ranked when loading
};

class Repertoire {
 public:
  static constexpr std::size_t kKnownCapacity = 16384;  // outcomes of (genome, condition) remembered

  Repertoire(sim::EvaluationConfig evaluation, evolution::JointLayout layout, RepertoireConfig config = {});

  // The outcome of `genome` on `condition` (canonical; "" intact is only remembered, never
  // an entry): remembered for known(), and the condition's entry if it serves that body
  // better than the entry's genome (compare_on_damaged_body, no margin; a tie keeps the
  // entry). Compiles the controller when it becomes an entry. Returns true if it did.
  bool add(const std::string& condition, const evolution::Genome& genome, const evolution::Outcome& outcome);
  // The same, for an already compiled controller.
  bool add(const std::string& condition, std::shared_ptr<const DeployedController> controller,
           const evolution::Outcome& outcome);

  // The entry for the condition nearest `diagnosed` that has every (target, kind) of it,
  // no other fault, and parameters within max_param_distance; none otherwise (and for an
  // intact `diagnosed`).
  std::optional<RepertoireMatch> nearest(const models::FaultSet& diagnosed) const;
  // What genome `hash` is known to do on `condition` (canonical), if anything.
  std::optional<evolution::Outcome> known(const std::string& genome_hash, const std::string& condition) const;

  std::size_t size() const noexcept { return entries_.size(); }
  const std::vector<RepertoireEntry>& entries() const noexcept { return entries_; }
  const RepertoireConfig& config() const noexcept { return config_; }

  // The archive's evaluations at `sim_version` on every body condition of model
  // `model_hash`: each condition's best `candidates_per_condition` genomes by fitness,
  // ranked again by the damaged-body ranking. Genomes that do not parse are skipped.
  // Throws storage::StorageError if the archive cannot be read.
  void load(const storage::Archive& archive, const std::string& model_hash, const std::string& sim_version);
  // Every evaluation of genome `hash` at `sim_version` in the archive (what the walker the
  // robot runs does on each condition).
  void remember(const storage::Archive& archive, const std::string& genome_hash, const std::string& sim_version);

 private:
  bool add(const std::string& condition, std::shared_ptr<const DeployedController> controller,
           const evolution::Outcome& outcome, const evolution::Genome* genome);

  sim::EvaluationConfig evaluation_;
  evolution::JointLayout layout_;
  RepertoireConfig config_;
  RecoveryPolicyConfig policy_;
  std::vector<RepertoireEntry> entries_;
  // hash + "|" + condition -> outcome; bounded (a daemon that runs for months evaluates
  // without end), least recently used out
  mutable BoundedCache<evolution::Outcome> known_{kKnownCapacity};
};

}  // namespace regait::daemon
