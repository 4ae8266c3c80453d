// GaitStrategy: the paper's second method (section 2), a steady-state evolution
// strategy over gait tables (docs/decisions.md, "The gait-table evolution strategy").
//
//   GaitStrategy es(config, evaluator, start_table, seed, threads);
//   es.on_new_best([](const GaitChampion& c) { ... });   // optional; after each step()
//   while (!stopped) { for (const GaitStatsRow& row : es.step()) ...; }
//   es.best(), es.population(), es.generations(), es.evaluations()
//
// As in the paper: a population stemming from one table (the hand-made gait) spread
// uniformly over a search range around it; a generation is one tournament of four
// distinct members: the two better breed, their two offspring replace the two worse.
// Offspring: discrete recombination of the parents' postures (each posture from one
// parent, the second child the complement), then sparse Gaussian mutation: each joint
// unit and each transition's ticks with probability mutation_rate (at least one gene),
// by a Gaussian step of self-adapted size (log-normal, Schwefel's rule) rounded away
// from zero to at least one unit (no clones), and with probability 1/2
// the table's tempo (every transition's ticks scaled by one log-normal factor).
//
// A symmetric start table (an even number m of postures, posture i + m/2 being posture
// i with every joint's value given to its mirror partner, as the hand-made gait is) is
// evolved as its first half: the second half is always the first half mirrored, so the
// gait stays symmetric and a straight course stays in reach.
//
// A step runs K = min(batch_tournaments, population_size / 4) tournaments on 4K distinct
// members, evaluates the unevaluated ones in parallel on `threads` threads, then applies
// the K selections in order. The Rng runs on the calling thread only: the run is
// bit-identical for every thread count (not across C libraries: normal() uses libm).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "evolution/controller.hpp"
#include "evolution/evaluator.hpp"
#include "evolution/rng.hpp"
#include "evolution/worker_pool.hpp"

namespace regait::evolution {

struct GaitStrategyConfig {
  int population_size = 30;         // the paper's; 4..10000
  double init_range_units = 2.0;    // initial members: every unit of the start table plus a
                                    // uniform integer in [-range, range]
  double init_tempo_range = 0.2;    // and every transition's ticks times one uniform factor
                                    // in [1 / (1 + r), 1 + r]
  double sigma_units = 1.5;         // initial mutation step size, units (sd of the Gaussian)
  double sigma_min = 0.5;           // bounds of the self-adapted step size, units
  double sigma_max = 16.0;
  double learning_rate = 0.3;       // tau: sigma' = sigma * exp(tau * N(0, 1))
  double mutation_rate = 0.04;      // probability that a gene (unit or ticks) is mutated
  double tempo_sigma = 0.05;        // sd of the log of a child's tempo factor
  int min_ticks = 4;                // bounds of a transition's duration, control ticks
  int max_ticks = 250;
  int batch_tournaments = 7;        // tournaments evaluated together, 1..64

  friend bool operator==(const GaitStrategyConfig&, const GaitStrategyConfig&) = default;
};

// Throws std::invalid_argument naming the field.
void validate(const GaitStrategyConfig& config);

struct GaitMember {
  GaitTable table;
  double sigma = 0.0;                // this member's mutation step size, units
  std::optional<Outcome> outcome;    // empty until first drawn for a tournament
  std::uint64_t born_in_generation = 0;  // 0 for the initial population
};

struct GaitChampion {
  GaitTable table;
  Outcome outcome;
  std::uint64_t generation = 0;  // the generation (1-based) in which it was evaluated
};

// One row of DIR/stats.csv: after every generation.
struct GaitStatsRow {
  std::uint64_t generation = 0;       // 1-based: tournaments so far
  double best_fitness = 0.0;          // best of all evaluations so far
  double generation_best_fitness = 0.0;  // best of this tournament's four
  double best_distance_m = 0.0;       // distance_m of the best so far
  double mean_sigma = 0.0;            // population's mean step size, units
  int best_cycle_ticks = 0;           // the best table's cycle, control ticks
  std::uint64_t evaluations = 0;      // evaluator calls so far

  friend bool operator==(const GaitStatsRow&, const GaitStatsRow&) = default;
};

// A table's cycle: the sum of its transitions' ticks.
int cycle_ticks(const GaitTable& table) noexcept;
// Whether `table` has an even number of postures and posture i + m/2 is posture i with
// each joint's units moved to its partner (and the same ticks).
bool is_mirror_symmetric(const GaitTable& table, const JointLayout& mirror) noexcept;

class GaitStrategy {
 public:
  // `evaluator` must outlive this object. Throws std::invalid_argument for a bad config,
  // an invalid start table or threads < 1.
  // `mirror`: each joint's mirror partner (JointLayout::partner; identity: no symmetry).
  GaitStrategy(GaitStrategyConfig config, const GaitEvaluator& evaluator, GaitTable start,
               std::uint64_t seed, int threads = 1, const JointLayout& mirror = JointLayout::identity());

  // Runs one batch of tournaments; one row per tournament, in order.
  std::vector<GaitStatsRow> step();

  // Called at the end of step() for each new best of that step (fitness strictly greater
  // than every earlier evaluation), in order.
  void on_new_best(std::function<void(const GaitChampion&)> observer) { observer_ = std::move(observer); }

  const std::optional<GaitChampion>& best() const noexcept { return best_; }
  const std::vector<GaitMember>& population() const noexcept { return population_; }
  const GaitStrategyConfig& config() const noexcept { return config_; }
  std::uint64_t generations() const noexcept { return generations_; }
  std::uint64_t evaluations() const noexcept { return evaluations_; }
  std::size_t batch_size() const noexcept { return batch_size_; }
  // The `count` best evaluated members, by fitness descending; ties by slot ascending
  // (as Population::top).
  std::vector<const GaitMember*> top(std::size_t count) const;
  // True when the start table was symmetric and only its first half evolves.
  bool symmetric() const noexcept { return evolved_postures_ * 2 == population_.front().table.postures.size(); }

 private:
  // Rounds and clamps every gene; in symmetric mode, rebuilds the second half.
  GaitTable normalised(GaitTable table) const;
  std::vector<GaitMember> initial_population(const GaitTable& start);
  GaitMember mutated(GaitTable table, double sigma);
  GaitStatsRow run_tournament(const std::size_t* slots, std::vector<GaitChampion>& new_bests);

  GaitStrategyConfig config_;
  const GaitEvaluator& evaluator_;
  Rng rng_;
  WorkerPool pool_;
  JointLayout mirror_;
  std::size_t evolved_postures_ = 0;  // the postures variation changes: m, or m/2 if symmetric
  std::vector<GaitMember> population_;
  std::size_t batch_size_;
  std::optional<GaitChampion> best_;
  std::function<void(const GaitChampion&)> observer_;
  std::uint64_t generations_ = 0;
  std::uint64_t evaluations_ = 0;
};

}  // namespace regait::evolution
