// Population: the members of a run, each a genome with its outcome once evaluated.
// Changed only by the algorithm (SteadyStateTournament); read by everyone else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "evolution/evaluator.hpp"
#include "evolution/genome.hpp"

namespace regait::evolution {

struct Member {
  Genome genome;
  std::optional<Outcome> outcome;        // empty until the member is first drawn for a tournament
  std::uint64_t fingerprint = 0;         // fingerprint(genome), for the outcome cache
  std::uint64_t born_in_tournament = 0;  // 0 for the initial population
};

// The fitness selection compares: NaN counts as -infinity, so ordering stays strict.
inline double selection_fitness(const Outcome& outcome) noexcept {
  return outcome.fitness == outcome.fitness ? outcome.fitness
                                            : -std::numeric_limits<double>::infinity();
}

class Population {
 public:
  Population() = default;
  explicit Population(std::vector<Genome> genomes);

  std::size_t size() const noexcept { return members_.size(); }
  const Member& operator[](std::size_t slot) const { return members_.at(slot); }
  const std::vector<Member>& members() const noexcept { return members_; }

  // Mean genome length, instructions; O(1).
  double mean_length() const noexcept;

  // The `count` best evaluated members, by fitness descending; ties by slot ascending.
  std::vector<Member> top(std::size_t count) const;

  // A new genome in `slot`, with no outcome yet.
  void replace(std::size_t slot, Genome genome, std::uint64_t born_in_tournament);
  void set_outcome(std::size_t slot, const Outcome& outcome);

 private:
  std::vector<Member> members_;
  std::uint64_t total_length_ = 0;  // instructions over all members, kept incrementally
};

}  // namespace regait::evolution
