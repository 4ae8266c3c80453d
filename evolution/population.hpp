// Population: the members of a run, each a genome with its outcome once evaluated.
// Changed only by the algorithm (SteadyStateTournament); read by everyone else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "evolution/evaluator.hpp"
#include "evolution/genome.hpp"

namespace regait::evolution {

// The two tournament winners a genome was bred from, by content_hash(), for the
// archive's lineage. A child identical to one of its parents is that parent's genome
// and keeps that parent's Parents instead (no genome is its own parent).
struct Parents {
  std::string first;   // content hash of the better winner
  std::string second;  // content hash of the other winner

  friend bool operator==(const Parents&, const Parents&) = default;
};

struct Member {
  Genome genome;
  std::optional<Outcome> outcome;        // empty until the member is first drawn for a tournament
  std::uint64_t fingerprint = 0;         // fingerprint(genome), for the outcome cache
  std::uint64_t born_in_tournament = 0;  // 0 for the initial population
  std::optional<Parents> parents;        // none for the initial population (random or seeds)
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
  // The slots of the `count` worst members, worst first: the evaluated ones by fitness
  // ascending (ties: the higher slot first), then, if there are too few, the unevaluated
  // ones from the last slot down.
  std::vector<std::size_t> worst(std::size_t count) const;

  // A new genome in `slot`, with no outcome yet.
  void replace(std::size_t slot, Genome genome, std::uint64_t born_in_tournament,
               std::optional<Parents> parents = std::nullopt);
  void set_outcome(std::size_t slot, const Outcome& outcome);
  // `member` (another population's, outcome and lineage kept) in `slot`; its
  // fingerprint is computed here.
  void place(std::size_t slot, Member member);

 private:
  std::vector<Member> members_;
  std::uint64_t total_length_ = 0;  // instructions over all members, kept incrementally
};

}  // namespace regait::evolution
