// StatsRow: what a run records after every tournament.
#pragma once

#include <cstdint>

namespace regait::evolution {

struct StatsRow {
  std::uint64_t tournament = 0;          // 1-based count of tournaments in this run
  double best_fitness = 0.0;             // best fitness of all evaluations so far
  double tournament_best_fitness = 0.0;  // best fitness of this tournament's 4 members
  double mean_length = 0.0;              // instructions, whole population after replacement
  double best_distance_m = 0.0;          // m, distance_m of the best-so-far individual
                                         // (the one with best_fitness, not the farthest)
  std::uint64_t evaluations = 0;         // Evaluator calls so far (cache hits not counted)

  friend bool operator==(const StatsRow&, const StatsRow&) = default;
};

}  // namespace regait::evolution
