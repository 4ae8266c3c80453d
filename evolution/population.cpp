#include "evolution/population.hpp"

#include <algorithm>

#include "evolution/outcome_cache.hpp"

namespace regait::evolution {

Population::Population(std::vector<Genome> genomes) {
  members_.reserve(genomes.size());
  for (Genome& genome : genomes) {
    total_length_ += genome.size();
    const std::uint64_t key = fingerprint(genome);
    members_.push_back(Member{std::move(genome), std::nullopt, key, 0, std::nullopt});
  }
}

double Population::mean_length() const noexcept {
  if (members_.empty()) return 0.0;
  return static_cast<double>(total_length_) / static_cast<double>(members_.size());
}

std::vector<Member> Population::top(std::size_t count) const {
  std::vector<std::size_t> evaluated;
  for (std::size_t slot = 0; slot < members_.size(); ++slot) {
    if (members_[slot].outcome) evaluated.push_back(slot);
  }
  const auto better = [this](std::size_t x, std::size_t y) {
    return selection_fitness(*members_[x].outcome) > selection_fitness(*members_[y].outcome);
  };
  std::stable_sort(evaluated.begin(), evaluated.end(), better);
  evaluated.resize(std::min(count, evaluated.size()));
  std::vector<Member> best;
  best.reserve(evaluated.size());
  for (std::size_t slot : evaluated) best.push_back(members_[slot]);
  return best;
}

std::vector<std::size_t> Population::worst(std::size_t count) const {
  std::vector<std::size_t> evaluated, unevaluated;
  for (std::size_t slot = members_.size(); slot-- > 0;) {
    (members_[slot].outcome ? evaluated : unevaluated).push_back(slot);
  }
  std::stable_sort(evaluated.begin(), evaluated.end(), [this](std::size_t x, std::size_t y) {
    return selection_fitness(*members_[x].outcome) < selection_fitness(*members_[y].outcome);
  });
  evaluated.insert(evaluated.end(), unevaluated.begin(), unevaluated.end());
  evaluated.resize(std::min(count, evaluated.size()));
  return evaluated;
}

void Population::place(std::size_t slot, Member member) {
  Member& old = members_.at(slot);
  total_length_ = total_length_ - old.genome.size() + member.genome.size();
  member.fingerprint = fingerprint(member.genome);
  old = std::move(member);
}

void Population::replace(std::size_t slot, Genome genome, std::uint64_t born_in_tournament,
                         std::optional<Parents> parents) {
  Member& member = members_.at(slot);
  total_length_ = total_length_ - member.genome.size() + genome.size();
  member.fingerprint = fingerprint(genome);
  member.genome = std::move(genome);
  member.outcome.reset();
  member.born_in_tournament = born_in_tournament;
  member.parents = std::move(parents);
}

void Population::set_outcome(std::size_t slot, const Outcome& outcome) {
  members_.at(slot).outcome = outcome;
}

}  // namespace regait::evolution
