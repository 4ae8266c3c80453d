#include "evolution/gait_strategy.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "evolution/population.hpp"

namespace regait::evolution {
namespace {

constexpr std::size_t kTournamentSize = 4;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("gait strategy: " + what);
}

const GaitStrategyConfig& validated(const GaitStrategyConfig& config) {
  validate(config);
  return config;
}

}  // namespace

void validate(const GaitStrategyConfig& c) {
  require(c.population_size >= 4 && c.population_size <= 10000, "population_size must be in 4..10000");
  require(c.init_range_units >= 0 && c.init_range_units <= 255, "init_range_units must be in 0..255");
  require(c.init_tempo_range >= 0 && c.init_tempo_range <= 4, "init_tempo_range must be in 0..4");
  require(c.sigma_min > 0 && c.sigma_min <= c.sigma_max && c.sigma_max <= 255,
          "sigma_min and sigma_max must satisfy 0 < sigma_min <= sigma_max <= 255");
  require(c.sigma_units >= c.sigma_min && c.sigma_units <= c.sigma_max,
          "sigma_units must lie in [sigma_min, sigma_max]");
  require(c.learning_rate >= 0 && c.learning_rate <= 2, "learning_rate must be in 0..2");
  require(c.mutation_rate >= 0 && c.mutation_rate <= 1, "mutation_rate must be in 0..1");
  require(c.tempo_sigma >= 0 && c.tempo_sigma <= 1, "tempo_sigma must be in 0..1");
  require(c.min_ticks >= 1 && c.min_ticks <= c.max_ticks && c.max_ticks <= 100000,
          "min_ticks and max_ticks must satisfy 1 <= min_ticks <= max_ticks <= 100000");
  require(c.batch_tournaments >= 1 && c.batch_tournaments <= 64, "batch_tournaments must be in 1..64");
}

int cycle_ticks(const GaitTable& table) noexcept {
  int ticks = 0;
  for (const GaitTable::Posture& posture : table.postures) ticks += posture.ticks;
  return ticks;
}

bool is_mirror_symmetric(const GaitTable& table, const JointLayout& mirror) noexcept {
  const std::size_t m = table.postures.size();
  if (m == 0 || m % 2 != 0) return false;
  for (std::size_t i = 0; i < m / 2; ++i) {
    const GaitTable::Posture& first = table.postures[i];
    const GaitTable::Posture& second = table.postures[i + m / 2];
    if (first.ticks != second.ticks) return false;
    for (int j = 0; j < kJointCount; ++j) {
      if (second.units[mirror.partner[j]] != first.units[j]) return false;
    }
  }
  return true;
}

GaitStrategy::GaitStrategy(GaitStrategyConfig config, const GaitEvaluator& evaluator, GaitTable start,
                           std::uint64_t seed, int threads, const JointLayout& mirror)
    : config_(validated(config)),
      evaluator_(evaluator),
      rng_(seed),
      pool_(threads),
      mirror_(mirror),
      batch_size_(std::min(static_cast<std::size_t>(config_.batch_tournaments),
                           static_cast<std::size_t>(config_.population_size) / kTournamentSize)) {
  GaitController check(start);  // throws std::invalid_argument for an invalid table
  const bool symmetric = is_mirror_symmetric(start, mirror_);
  evolved_postures_ = symmetric ? start.postures.size() / 2 : start.postures.size();
  population_ = initial_population(start);
}

std::vector<const GaitMember*> GaitStrategy::top(std::size_t count) const {
  std::vector<const GaitMember*> evaluated;
  for (const GaitMember& member : population_) {
    if (member.outcome) evaluated.push_back(&member);
  }
  std::stable_sort(evaluated.begin(), evaluated.end(), [](const GaitMember* x, const GaitMember* y) {
    return selection_fitness(*x->outcome) > selection_fitness(*y->outcome);
  });
  if (evaluated.size() > count) evaluated.resize(count);
  return evaluated;
}

GaitTable GaitStrategy::normalised(GaitTable table) const {
  for (GaitTable::Posture& posture : table.postures) {
    for (double& units : posture.units) units = std::clamp(std::round(units), 0.0, 255.0);
    posture.ticks = std::clamp(posture.ticks, config_.min_ticks, config_.max_ticks);
  }
  const std::size_t m = table.postures.size();
  if (evolved_postures_ * 2 == m) {
    for (std::size_t i = 0; i < evolved_postures_; ++i) {
      const GaitTable::Posture& first = table.postures[i];
      GaitTable::Posture& second = table.postures[i + evolved_postures_];
      second.ticks = first.ticks;
      for (int j = 0; j < kJointCount; ++j) second.units[mirror_.partner[j]] = first.units[j];
    }
  }
  return table;
}

std::vector<GaitMember> GaitStrategy::initial_population(const GaitTable& start) {
  // the paper: "a population stemming from a manually developed individual was created
  // with a uniform distribution over a given search range"; the start table itself is
  // the first member, so the best can never be worse than it
  std::vector<GaitMember> members;
  members.push_back(GaitMember{normalised(start), config_.sigma_units, std::nullopt, 0});
  const auto range = static_cast<std::int64_t>(std::floor(config_.init_range_units));
  const double tempo_log_range = std::log1p(config_.init_tempo_range);
  while (members.size() < static_cast<std::size_t>(config_.population_size)) {
    GaitTable table = start;
    const double tempo = std::exp(tempo_log_range * (2.0 * rng_.uniform01() - 1.0));
    for (std::size_t i = 0; i < evolved_postures_; ++i) {
      GaitTable::Posture& posture = table.postures[i];
      for (double& units : posture.units) units += static_cast<double>(rng_.uniform_int(-range, range));
      posture.ticks = static_cast<int>(std::lround(posture.ticks * tempo));
    }
    members.push_back(GaitMember{normalised(std::move(table)), config_.sigma_units, std::nullopt, 0});
  }
  return members;
}

GaitMember GaitStrategy::mutated(GaitTable table, double sigma) {
  sigma = std::clamp(sigma * std::exp(config_.learning_rate * rng_.normal(0.0, 1.0)), config_.sigma_min,
                     config_.sigma_max);
  // genes: 12 units and the ticks of each evolved posture; each mutated with
  // probability mutation_rate, and one drawn at random if none was
  constexpr std::size_t kGenesPerPosture = kJointCount + 1;
  const std::size_t genes = evolved_postures_ * kGenesPerPosture;
  // a mutated gene moves by at least one unit (or tick): a Gaussian step rounded to 0
  // would make a clone and waste an evaluation
  const auto step = [&] {
    const double x = rng_.normal(0.0, sigma);
    return std::copysign(std::max(1.0, std::round(std::fabs(x))), x);
  };
  const auto mutate_gene = [&](std::size_t gene) {
    GaitTable::Posture& posture = table.postures[gene / kGenesPerPosture];
    const std::size_t j = gene % kGenesPerPosture;
    if (j < static_cast<std::size_t>(kJointCount)) {
      posture.units[j] += step();
    } else {
      posture.ticks += static_cast<int>(step());
    }
  };
  bool any = false;
  for (std::size_t gene = 0; gene < genes; ++gene) {
    if (!rng_.bernoulli(config_.mutation_rate)) continue;
    mutate_gene(gene);
    any = true;
  }
  if (!any) mutate_gene(rng_.index(genes));
  if (rng_.bernoulli(0.5)) {
    const double tempo = std::exp(rng_.normal(0.0, config_.tempo_sigma));
    for (std::size_t i = 0; i < evolved_postures_; ++i) {
      GaitTable::Posture& posture = table.postures[i];
      posture.ticks = static_cast<int>(std::lround(posture.ticks * tempo));
    }
  }
  return GaitMember{normalised(std::move(table)), sigma, std::nullopt, generations_};
}

std::vector<GaitStatsRow> GaitStrategy::step() {
  const std::vector<std::size_t> slots =
      distinct_indices(rng_, batch_size_ * kTournamentSize, population_.size());

  // parallel part: reads tables, writes only outcomes[i]
  std::vector<std::size_t> pending;
  for (std::size_t slot : slots) {
    if (!population_[slot].outcome) pending.push_back(slot);
  }
  std::vector<Outcome> outcomes(pending.size());
  pool_.run(pending.size(), [&](std::size_t i) { outcomes[i] = evaluator_.evaluate(population_[pending[i]].table); });
  for (std::size_t i = 0; i < pending.size(); ++i) population_[pending[i]].outcome = outcomes[i];

  // tournament t's fresh evaluations are counted with it, in order
  std::vector<GaitStatsRow> rows;
  std::vector<GaitChampion> new_bests;
  for (std::size_t t = 0; t < batch_size_; ++t) {
    const std::size_t* tournament = slots.data() + t * kTournamentSize;
    for (std::size_t k = 0; k < kTournamentSize; ++k) {
      if (std::find(pending.begin(), pending.end(), tournament[k]) != pending.end()) ++evaluations_;
    }
    rows.push_back(run_tournament(tournament, new_bests));
  }
  if (observer_) {
    for (const GaitChampion& champion : new_bests) observer_(champion);
  }
  return rows;
}

GaitStatsRow GaitStrategy::run_tournament(const std::size_t* slots, std::vector<GaitChampion>& new_bests) {
  ++generations_;
  std::array<std::size_t, kTournamentSize> ranked;
  std::copy(slots, slots + kTournamentSize, ranked.begin());
  for (std::size_t slot : ranked) {
    const GaitMember& member = population_[slot];
    if (best_ && !(selection_fitness(*member.outcome) > selection_fitness(best_->outcome))) continue;
    best_ = GaitChampion{member.table, *member.outcome, generations_};
    new_bests.push_back(*best_);
  }
  // best first; stable, so ties keep the draw order
  std::stable_sort(ranked.begin(), ranked.end(), [this](std::size_t x, std::size_t y) {
    return selection_fitness(*population_[x].outcome) > selection_fitness(*population_[y].outcome);
  });
  const GaitMember& first = population_[ranked[0]];
  const GaitMember& second = population_[ranked[1]];
  const double generation_best = first.outcome->fitness;

  // discrete recombination per posture: child A takes each posture from either parent,
  // child B the other one; both start from the parents' geometric mean step size
  GaitTable a = first.table;
  GaitTable b = second.table;
  for (std::size_t i = 0; i < evolved_postures_; ++i) {
    if (rng_.bernoulli(0.5)) std::swap(a.postures[i], b.postures[i]);
  }
  const double sigma = std::sqrt(first.sigma * second.sigma);
  GaitMember child_a = mutated(std::move(a), sigma);
  GaitMember child_b = mutated(std::move(b), sigma);
  population_[ranked[2]] = std::move(child_a);
  population_[ranked[3]] = std::move(child_b);

  GaitStatsRow row;
  row.generation = generations_;
  row.best_fitness = best_->outcome.fitness;
  row.generation_best_fitness = generation_best;
  row.best_distance_m = best_->outcome.distance_m;
  double sigma_sum = 0.0;
  for (const GaitMember& member : population_) sigma_sum += member.sigma;
  row.mean_sigma = sigma_sum / static_cast<double>(population_.size());
  row.best_cycle_ticks = cycle_ticks(best_->table);
  row.evaluations = evaluations_;
  return row;
}

}  // namespace regait::evolution
