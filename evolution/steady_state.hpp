// SteadyStateTournament: the paper's steady-state tournament algorithm (section 3.6).
//
// API (all calls from one thread, the "main" thread of the run):
//
//   SteadyStateTournament run(config, evaluator, seed, threads, seeds);
//   run.on_new_best([](const Champion& c) { ... });  // optional; after each step()
//   while (!stopped) {
//     std::vector<StatsRow> rows = run.step();   // one batch: batch_size() tournaments
//   }
//   run.best()          -> const std::optional<Champion>&  (best of all evaluations)
//   run.population()    -> const Population&  (population().top(n) for the archive)
//   run.evaluations(), run.cache_hits(), run.tournaments(), run.batch_size()
//
// One tournament: 4 distinct members, evaluated unless they already have an outcome,
// ordered by fitness descending (ties keep the draw order); the best two breed two
// children (breed() in variation.hpp); child 1 replaces the third, child 2 the fourth.
// Children get their outcome when they are first drawn. Each child records its parents'
// content hashes (Member::parents), which costs two SHA-256 of short texts per tournament.
//
// A step runs K = batch_size() tournaments whose 4K members are all distinct (drawn in
// order), evaluates every member of the batch that has no outcome in parallel on
// `threads` threads, then applies the K selections and variations in tournament order.
// The Rng is used only on the calling thread, so the run is bit-identical for every
// thread count. K = min(batch_tournaments, population_size / 4); batch_tournaments = 1
// is the paper's strictly sequential steady state.
//
// Genomes are never evaluated twice while their outcome is in the cache (evaluation is
// deterministic; the cache changes only speed). An Evaluator exception propagates out
// of step(); the population is left valid, but the run no longer matches an
// uninterrupted run of the same seed (the batch's draws are spent), so abandon it.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "evolution/config.hpp"
#include "evolution/evaluator.hpp"
#include "evolution/outcome_cache.hpp"
#include "evolution/population.hpp"
#include "evolution/rng.hpp"
#include "evolution/stats.hpp"
#include "evolution/worker_pool.hpp"

namespace regait::evolution {

// The best individual so far and the tournament (1-based) in which it was evaluated.
struct Champion {
  Genome genome;
  Outcome outcome;
  std::uint64_t tournament = 0;
  std::optional<Parents> parents;  // as its Member's: none for the initial population
};

using NewBestObserver = std::function<void(const Champion&)>;

class SteadyStateTournament {
 public:
  // `evaluator` must outlive this object. `seeds` fill the first slots of the initial
  // population (at most population_size of them, each at most max_length long); the rest
  // are random_genome() draws. Throws ConfigError for a bad config and
  // std::invalid_argument for bad seeds or threads < 1.
  SteadyStateTournament(EvolutionConfig config, const Evaluator& evaluator, std::uint64_t seed,
                        int threads = 1, std::vector<Genome> seeds = {});

  // Runs one batch; returns one row per tournament, in order.
  std::vector<StatsRow> step();

  // Called at the end of step() for each new best of that step, in order (new best =
  // fitness strictly greater than every earlier evaluation).
  void on_new_best(NewBestObserver observer) { observer_ = std::move(observer); }

  // The island model (cli/evolve_islands.cpp, docs/cluster.md): the `count` best
  // evaluated members, best first (Population::top), sent to another island; and
  // members received from one, evaluated there on the same body with the same
  // deterministic evaluation, which take the places of this population's worst
  // (Population::worst) with their outcomes (also into the outcome cache), as if born in
  // the last tournament. The best so far changes only when an immigrant wins a
  // tournament here. Deterministic: no draw of the Rng.
  std::vector<Member> emigrants(std::size_t count) const { return population_.top(count); }
  void immigrate(std::vector<Member> immigrants);

  const std::optional<Champion>& best() const noexcept { return best_; }
  const Population& population() const noexcept { return population_; }
  const EvolutionConfig& config() const noexcept { return config_; }
  std::uint64_t evaluations() const noexcept { return evaluations_; }  // Evaluator calls
  std::uint64_t cache_hits() const noexcept { return cache_hits_; }    // calls avoided
  std::uint64_t tournaments() const noexcept { return tournaments_; }
  std::size_t batch_size() const noexcept { return batch_size_; }

 private:
  using Tournament = std::array<std::size_t, 4>;  // population slots, in draw order

  // Which members of a batch need the Evaluator; the rest get their outcome from the
  // cache here. Positions index the batch's slot list.
  struct EvaluationPlan {
    std::vector<std::size_t> pending;  // positions to evaluate, distinct genomes
    std::vector<std::pair<std::size_t, std::size_t>> copies;  // (position, pending index)
  };

  EvaluationPlan plan_evaluations(const std::vector<std::size_t>& slots);
  // Gives every slot an outcome; fresh[i] tells whether slots[i] was really evaluated.
  std::vector<bool> evaluate_batch(const std::vector<std::size_t>& slots);
  StatsRow run_tournament(const Tournament& tournament, std::size_t fresh_evaluations,
                          std::vector<Champion>& new_bests);
  void update_best(std::size_t slot, std::vector<Champion>& new_bests);

  EvolutionConfig config_;
  const Evaluator& evaluator_;
  Rng rng_;
  WorkerPool pool_;
  Population population_;
  OutcomeCache cache_;
  std::size_t batch_size_;
  std::optional<Champion> best_;
  NewBestObserver observer_;
  std::uint64_t evaluations_ = 0;
  std::uint64_t cache_hits_ = 0;
  std::uint64_t tournaments_ = 0;
};

}  // namespace regait::evolution
