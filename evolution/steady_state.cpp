#include "evolution/steady_state.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "evolution/variation.hpp"

namespace regait::evolution {
namespace {

constexpr std::size_t kTournamentSize = 4;  // validate() pins tournament_size to 4

const EvolutionConfig& validated(const EvolutionConfig& config) {
  validate(config);
  return config;
}

void check_seeds(const std::vector<Genome>& seeds, const EvolutionConfig& config) {
  if (seeds.size() > static_cast<std::size_t>(config.population_size)) {
    throw std::invalid_argument(std::to_string(seeds.size()) +
                                " seed genomes for a population of " +
                                std::to_string(config.population_size));
  }
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    if (seeds[i].size() > static_cast<std::size_t>(config.max_length)) {
      throw std::invalid_argument(
          "seed genome " + std::to_string(i + 1) + " has " + std::to_string(seeds[i].size()) +
          " instructions, more than max_length " + std::to_string(config.max_length));
    }
  }
}

std::vector<Genome> initial_genomes(std::vector<Genome> seeds, const EvolutionConfig& config,
                                    Rng& rng) {
  check_seeds(seeds, config);
  std::vector<Genome> genomes = std::move(seeds);
  const std::size_t seeded = genomes.size();
  const auto size = static_cast<std::size_t>(config.population_size);
  genomes.reserve(size);
  // warm start: variants of the seeds, in turn, with 1, 2, 3, 1, ... point mutations
  const auto variants = seeded == 0 ? std::size_t{0}
                                    : static_cast<std::size_t>(std::lround(config.seed_variants * static_cast<double>(size - seeded)));
  for (std::size_t i = 0; i < variants; ++i) {
    Genome variant = genomes[i % seeded];
    for (std::size_t m = 0; m <= i % 3; ++m) variant = mutate(variant, rng, config.source_registers);
    genomes.push_back(std::move(variant));
  }
  while (genomes.size() < static_cast<std::size_t>(config.population_size)) {
    genomes.push_back(random_genome(rng, config));
  }
  return genomes;
}

}  // namespace

SteadyStateTournament::SteadyStateTournament(EvolutionConfig config, const Evaluator& evaluator,
                                             std::uint64_t seed, int threads,
                                             std::vector<Genome> seeds)
    : config_(validated(config)),
      evaluator_(evaluator),
      rng_(seed),
      pool_(threads),
      population_(initial_genomes(std::move(seeds), config_, rng_)),
      cache_(static_cast<std::size_t>(config_.cache_capacity)),
      batch_size_(std::min(static_cast<std::size_t>(config_.batch_tournaments),
                           static_cast<std::size_t>(config_.population_size) / kTournamentSize)) {}

std::vector<StatsRow> SteadyStateTournament::step() {
  const std::vector<std::size_t> slots = distinct_indices(rng_, batch_size_ * kTournamentSize, population_.size());
  const std::vector<bool> fresh = evaluate_batch(slots);
  std::vector<StatsRow> rows;
  std::vector<Champion> new_bests;
  for (std::size_t t = 0; t < batch_size_; ++t) {
    const auto first = slots.begin() + static_cast<std::ptrdiff_t>(t * kTournamentSize);
    Tournament tournament;
    std::copy(first, first + kTournamentSize, tournament.begin());
    const auto fresh_first = fresh.begin() + static_cast<std::ptrdiff_t>(t * kTournamentSize);
    const auto fresh_count =
        static_cast<std::size_t>(std::count(fresh_first, fresh_first + kTournamentSize, true));
    rows.push_back(run_tournament(tournament, fresh_count, new_bests));
  }
  if (observer_) {
    for (const Champion& champion : new_bests) observer_(champion);
  }
  return rows;
}

void SteadyStateTournament::immigrate(std::vector<Member> immigrants) {
  const std::vector<std::size_t> slots = population_.worst(immigrants.size());
  for (std::size_t i = 0; i < slots.size(); ++i) {
    Member& member = immigrants[i];
    if (!member.outcome) throw std::invalid_argument("an immigrant without an outcome");
    member.born_in_tournament = tournaments_;
    const Outcome outcome = *member.outcome;
    population_.place(slots[i], std::move(member));
    cache_.insert(population_[slots[i]].genome, population_[slots[i]].fingerprint, outcome);
  }
}

SteadyStateTournament::EvaluationPlan SteadyStateTournament::plan_evaluations(
    const std::vector<std::size_t>& slots) {
  EvaluationPlan plan;
  for (std::size_t position = 0; position < slots.size(); ++position) {
    const Member& member = population_[slots[position]];
    if (member.outcome) continue;
    if (const std::optional<Outcome> cached = cache_.find(member.genome, member.fingerprint)) {
      population_.set_outcome(slots[position], *cached);
      ++cache_hits_;
      continue;
    }
    // the same genome twice in one batch: evaluate it once
    const auto same =
        std::find_if(plan.pending.begin(), plan.pending.end(), [&](std::size_t other) {
          const Member& twin = population_[slots[other]];
          return twin.fingerprint == member.fingerprint && twin.genome == member.genome;
        });
    if (same != plan.pending.end()) {
      plan.copies.emplace_back(position, static_cast<std::size_t>(same - plan.pending.begin()));
      ++cache_hits_;
      continue;
    }
    plan.pending.push_back(position);
  }
  return plan;
}

std::vector<bool> SteadyStateTournament::evaluate_batch(const std::vector<std::size_t>& slots) {
  const EvaluationPlan plan = plan_evaluations(slots);

  // parallel part: reads genomes, writes only outcomes[i]
  std::vector<Outcome> outcomes(plan.pending.size());
  pool_.run(plan.pending.size(), [&](std::size_t i) {
    outcomes[i] = evaluator_.evaluate(population_[slots[plan.pending[i]]].genome);
  });

  // back on this thread, in position order: the cache sees the same sequence every run
  std::vector<bool> fresh(slots.size(), false);
  for (std::size_t i = 0; i < plan.pending.size(); ++i) {
    const std::size_t slot = slots[plan.pending[i]];
    population_.set_outcome(slot, outcomes[i]);
    cache_.insert(population_[slot].genome, population_[slot].fingerprint, outcomes[i]);
    fresh[plan.pending[i]] = true;
  }
  for (const auto& [position, index] : plan.copies) {
    population_.set_outcome(slots[position], outcomes[index]);
  }
  return fresh;
}

StatsRow SteadyStateTournament::run_tournament(const Tournament& tournament,
                                               std::size_t fresh_evaluations,
                                               std::vector<Champion>& new_bests) {
  ++tournaments_;
  evaluations_ += fresh_evaluations;
  for (std::size_t slot : tournament) update_best(slot, new_bests);

  // rank by fitness, best first; stable, so ties keep the draw order
  Tournament ranked = tournament;
  std::stable_sort(ranked.begin(), ranked.end(), [this](std::size_t x, std::size_t y) {
    return selection_fitness(*population_[x].outcome) > selection_fitness(*population_[y].outcome);
  });
  const double tournament_best = population_[ranked[0]].outcome->fitness;

  const Member& winner = population_[ranked[0]];
  const Member& runner_up = population_[ranked[1]];
  Children children = breed(winner.genome, runner_up.genome, rng_, config_);
  const Parents both{content_hash(winner.genome), content_hash(runner_up.genome)};
  // a child equal to a parent is that parent's genome: it keeps that parent's lineage
  const auto parents_of = [&](const Genome& child) -> std::optional<Parents> {
    if (child == winner.genome) return winner.parents;
    if (child == runner_up.genome) return runner_up.parents;
    return both;
  };
  std::optional<Parents> first_parents = parents_of(children.first);
  std::optional<Parents> second_parents = parents_of(children.second);
  population_.replace(ranked[2], std::move(children.first), tournaments_, std::move(first_parents));
  population_.replace(ranked[3], std::move(children.second), tournaments_,
                      std::move(second_parents));

  StatsRow row;
  row.tournament = tournaments_;
  row.best_fitness = best_->outcome.fitness;
  row.tournament_best_fitness = tournament_best;
  row.mean_length = population_.mean_length();
  row.best_distance_m = best_->outcome.distance_m;
  row.evaluations = evaluations_;
  return row;
}

void SteadyStateTournament::update_best(std::size_t slot, std::vector<Champion>& new_bests) {
  const Member& member = population_[slot];
  if (best_ && !(selection_fitness(*member.outcome) > selection_fitness(best_->outcome))) return;
  best_ = Champion{member.genome, *member.outcome, tournaments_, member.parents};
  new_bests.push_back(*best_);
}

}  // namespace regait::evolution
