#include "evolution/steady_state.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <set>
#include <stdexcept>

#include "evolution/program.hpp"

namespace regait::evolution {
namespace {

// A deterministic stand-in for the simulator: the fitness is how close the program maps
// a fixed input posture to a fixed target posture. Thread-safe (no state).
class PostureMatchEvaluator : public Evaluator {
 public:
  Outcome evaluate(const Genome& genome) const override {
    Registers regs{};
    for (int j = 0; j < kIoRegisterCount; ++j)
      regs[j] = regs[kFirstWorkRegister + j] = 10.0 * j + 5.0;
    Program(genome).run(regs);
    double error = 0.0;
    for (int j = 0; j < kIoRegisterCount; ++j)
      error += std::fabs(regs[kFirstWorkRegister + j] - 20.0 * j);
    Outcome outcome;
    outcome.fitness = -error / 100.0;
    outcome.distance_m = regs[kFirstWorkRegister] / 100.0;
    outcome.survived_ticks = static_cast<int>(genome.size());
    return outcome;
  }
};

// Records every call (genome and order), and can be told to fail on long genomes.
class RecordingEvaluator : public Evaluator {
 public:
  explicit RecordingEvaluator(bool constant_fitness = false, std::size_t fail_above = 1000)
      : constant_fitness_(constant_fitness), fail_above_(fail_above) {}

  Outcome evaluate(const Genome& genome) const override {
    if (genome.size() > fail_above_) throw std::runtime_error("simulator exploded");
    Outcome outcome = inner_.evaluate(genome);
    if (constant_fitness_) outcome.fitness = 1.0;
    const std::lock_guard lock(mutex_);
    calls_.push_back(genome);
    return outcome;
  }
  std::vector<Genome> calls() const {
    const std::lock_guard lock(mutex_);
    return calls_;
  }

 private:
  PostureMatchEvaluator inner_;
  bool constant_fitness_;
  std::size_t fail_above_;
  mutable std::mutex mutex_;
  mutable std::vector<Genome> calls_;
};

EvolutionConfig small_config(int population_size, int batch_tournaments) {
  EvolutionConfig config;
  config.population_size = population_size;
  config.batch_tournaments = batch_tournaments;
  config.initial_length_mean = 6.0;
  config.initial_length_sd = 2.0;
  return config;
}

struct RunRecord {
  std::vector<StatsRow> rows;
  std::vector<Genome> final_genomes;
  std::optional<Champion> best;
};

RunRecord run_steps(const EvolutionConfig& config, std::uint64_t seed, int threads, int steps) {
  const PostureMatchEvaluator evaluator;
  SteadyStateTournament run(config, evaluator, seed, threads);
  RunRecord record;
  for (int i = 0; i < steps; ++i) {
    for (const StatsRow& row : run.step()) record.rows.push_back(row);
  }
  for (const Member& member : run.population().members())
    record.final_genomes.push_back(member.genome);
  record.best = run.best();
  return record;
}

std::vector<Genome> genomes_of(const Population& population) {
  std::vector<Genome> genomes;
  for (const Member& member : population.members()) genomes.push_back(member.genome);
  return genomes;
}

TEST(SteadyStateTournament, ChildrenReplaceExactlyTheTwoWorst) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const RecordingEvaluator evaluator;
    SteadyStateTournament run(small_config(12, 1), evaluator, seed, 1);
    const std::vector<Genome> before = genomes_of(run.population());
    run.step();
    const std::vector<Genome> drawn = evaluator.calls();  // the 4 members, in draw order
    ASSERT_EQ(drawn.size(), 4u);
    // rank the four by the evaluator's fitness (ties: draw order)
    std::vector<std::pair<double, std::size_t>> ranked;
    for (std::size_t i = 0; i < 4; ++i)
      ranked.emplace_back(-evaluator.evaluate(drawn[i]).fitness, i);
    std::stable_sort(ranked.begin(), ranked.end(),
                     [](const auto& x, const auto& y) { return x.first < y.first; });
    std::set<std::size_t> replaced;
    for (std::size_t slot = 0; slot < before.size(); ++slot) {
      const Member& member = run.population()[slot];
      if (member.born_in_tournament == 1) {
        replaced.insert(slot);
        EXPECT_FALSE(member.outcome);
      } else {
        EXPECT_EQ(member.genome, before[slot]);
      }
    }
    ASSERT_EQ(replaced.size(), 2u);
    std::multiset<std::string> losers, replaced_genomes;
    losers.insert(to_text(drawn[ranked[2].second]));
    losers.insert(to_text(drawn[ranked[3].second]));
    for (std::size_t slot : replaced) replaced_genomes.insert(to_text(before[slot]));
    EXPECT_EQ(losers, replaced_genomes) << "seed " << seed;
  }
}

TEST(SteadyStateTournament, TiesKeepTheDrawOrder) {
  const RecordingEvaluator evaluator(/*constant_fitness=*/true);
  SteadyStateTournament run(small_config(12, 1), evaluator, 5, 1);
  const std::vector<Genome> before = genomes_of(run.population());
  run.step();
  const std::vector<Genome> drawn = evaluator.calls();
  ASSERT_EQ(drawn.size(), 4u);
  for (std::size_t slot = 0; slot < before.size(); ++slot) {
    const bool replaced = run.population()[slot].born_in_tournament == 1;
    const bool drawn_third_or_fourth = before[slot] == drawn[2] || before[slot] == drawn[3];
    EXPECT_EQ(replaced, drawn_third_or_fourth) << "slot " << slot;
  }
}

TEST(SteadyStateTournament, BitIdenticalForAnyThreadCount) {
  const EvolutionConfig config = small_config(40, 4);
  const RunRecord one = run_steps(config, 77, 1, 60);
  const RunRecord two = run_steps(config, 77, 2, 60);
  const RunRecord three = run_steps(config, 77, 3, 60);
  ASSERT_EQ(one.rows.size(), 240u);
  EXPECT_EQ(one.rows, two.rows);
  EXPECT_EQ(one.rows, three.rows);
  EXPECT_EQ(one.final_genomes, two.final_genomes);
  EXPECT_EQ(one.final_genomes, three.final_genomes);
  ASSERT_TRUE(one.best && three.best);
  EXPECT_EQ(one.best->genome, three.best->genome);
  EXPECT_EQ(one.best->outcome, three.best->outcome);
}

TEST(SteadyStateTournament, SameSeedSameRunDifferentSeedDifferentRun) {
  const EvolutionConfig config = small_config(40, 4);
  const RunRecord first = run_steps(config, 3, 2, 30);
  EXPECT_EQ(first.rows, run_steps(config, 3, 2, 30).rows);
  const RunRecord other = run_steps(config, 4, 2, 30);
  EXPECT_NE(first.rows, other.rows);
  EXPECT_NE(first.final_genomes, other.final_genomes);
}

TEST(SteadyStateTournament, CacheChangesSpeedNotResults) {
  EvolutionConfig cached = small_config(24, 3);
  cached.mutation_rate = 0.2;  // clones are common: the cache has work to do
  EvolutionConfig uncached = cached;
  uncached.cache_capacity = 0;
  const RunRecord with_cache = run_steps(cached, 9, 2, 80);
  const RunRecord without = run_steps(uncached, 9, 2, 80);
  ASSERT_EQ(with_cache.rows.size(), without.rows.size());
  for (std::size_t i = 0; i < with_cache.rows.size(); ++i) {
    StatsRow a = with_cache.rows[i], b = without.rows[i];
    EXPECT_LE(a.evaluations, b.evaluations);
    a.evaluations = b.evaluations = 0;
    EXPECT_EQ(a, b) << "tournament " << i + 1;
  }
  EXPECT_EQ(with_cache.final_genomes, without.final_genomes);
  EXPECT_LT(with_cache.rows.back().evaluations, without.rows.back().evaluations);
}

TEST(SteadyStateTournament, NeverEvaluatesAGenomeTwiceWhileCached) {
  EvolutionConfig config = small_config(16, 2);
  config.mutation_rate = 0.1;
  const RecordingEvaluator evaluator;
  SteadyStateTournament run(config, evaluator, 21, 2);
  for (int i = 0; i < 200; ++i) run.step();
  const std::vector<Genome> calls = evaluator.calls();
  std::set<std::string> distinct;
  for (const Genome& genome : calls) distinct.insert(to_text(genome));
  EXPECT_EQ(distinct.size(), calls.size());
  EXPECT_EQ(run.evaluations(), calls.size());
  EXPECT_GT(run.cache_hits(), 0u);
}

TEST(SteadyStateTournament, StatsRowsAreConsistent) {
  const PostureMatchEvaluator evaluator;
  SteadyStateTournament run(small_config(32, 4), evaluator, 13, 2);
  std::vector<StatsRow> rows;
  for (int i = 0; i < 40; ++i) {
    for (const StatsRow& row : run.step()) {
      rows.push_back(row);
    }
    double total = 0.0;
    for (const Member& member : run.population().members())
      total += static_cast<double>(member.genome.size());
    EXPECT_DOUBLE_EQ(rows.back().mean_length, total / 32.0);
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].tournament, i + 1);
    EXPECT_LE(rows[i].tournament_best_fitness, rows[i].best_fitness);
    if (i > 0) {
      EXPECT_GE(rows[i].best_fitness, rows[i - 1].best_fitness);
      EXPECT_GE(rows[i].evaluations, rows[i - 1].evaluations);
    }
  }
  EXPECT_EQ(rows.front().evaluations, 4u);  // the first tournament evaluates its 4 members
  EXPECT_EQ(rows.back().evaluations, run.evaluations());
  EXPECT_EQ(run.tournaments(), rows.size());
  ASSERT_TRUE(run.best());
  EXPECT_EQ(rows.back().best_fitness, run.best()->outcome.fitness);
  EXPECT_EQ(rows.back().best_distance_m, run.best()->outcome.distance_m);
  EXPECT_EQ(run.best()->outcome, evaluator.evaluate(run.best()->genome));
}

TEST(SteadyStateTournament, ReportsEachNewBestInOrder) {
  const PostureMatchEvaluator evaluator;
  SteadyStateTournament run(small_config(32, 4), evaluator, 17, 2);
  std::vector<Champion> reported;
  run.on_new_best([&](const Champion& champion) { reported.push_back(champion); });
  for (int i = 0; i < 50; ++i) run.step();
  ASSERT_FALSE(reported.empty());
  for (std::size_t i = 1; i < reported.size(); ++i) {
    EXPECT_GT(reported[i].outcome.fitness, reported[i - 1].outcome.fitness);
    EXPECT_GE(reported[i].tournament, reported[i - 1].tournament);
  }
  EXPECT_EQ(reported.back().genome, run.best()->genome);
  EXPECT_EQ(reported.back().tournament, run.best()->tournament);
}

TEST(SteadyStateTournament, BatchShrinksToFitThePopulation) {
  const PostureMatchEvaluator evaluator;
  SteadyStateTournament small(small_config(8, 4), evaluator, 1, 1);
  EXPECT_EQ(small.batch_size(), 2u);
  EXPECT_EQ(small.step().size(), 2u);
  SteadyStateTournament paper(small_config(800, 1), evaluator, 1, 1);
  EXPECT_EQ(paper.batch_size(), 1u);
}

TEST(SteadyStateTournament, SeedsFillTheFirstSlots) {
  const PostureMatchEvaluator evaluator;
  const std::vector<Genome> seeds = {Genome{}, parse_genome("0, 1, 1, 12,"),
                                     parse_genome("5, 5, 5, 23,\n1, 2, 3, 13,")};
  SteadyStateTournament run(small_config(8, 2), evaluator, 2, 1, seeds);
  for (std::size_t slot = 0; slot < seeds.size(); ++slot) {
    EXPECT_EQ(run.population()[slot].genome, seeds[slot]);
  }
  for (int i = 0; i < 30; ++i) run.step();  // an empty genome in the population is fine

  EXPECT_THROW(
      SteadyStateTournament(small_config(8, 2), evaluator, 2, 1, std::vector<Genome>(9, Genome{})),
      std::invalid_argument);
  EvolutionConfig short_genomes = small_config(8, 2);
  short_genomes.max_length = 1;
  short_genomes.initial_length_mean = 1.0;
  short_genomes.initial_length_sd = 0.0;
  EXPECT_THROW(SteadyStateTournament(short_genomes, evaluator, 2, 1, {seeds[2]}),
               std::invalid_argument);
}

TEST(SteadyStateTournament, SeedVariantsWarmStartThePopulation) {
  const PostureMatchEvaluator evaluator;
  const std::vector<Genome> seeds = {parse_genome("0, 1, 1, 12,\n2, 3, 2, 14,\n4, 5, 3, 15,\n6, 7, 1, 16,"),
                                     parse_genome("5, 5, 5, 23,\n1, 2, 3, 13,\n7, 8, 1, 20,")};
  EvolutionConfig config = small_config(22, 2);
  config.seed_variants = 0.5;  // 10 of the 20 slots after the seeds
  SteadyStateTournament run(config, evaluator, 3, 1, seeds);
  const auto differing = [](const Genome& a, const Genome& b) {
    int n = 0;
    for (std::size_t i = 0; i < a.size(); ++i) n += !(a.code()[i] == b.code()[i]);
    return n;
  };
  for (std::size_t slot = 2; slot < 12; ++slot) {
    const Genome& parent = seeds[(slot - 2) % 2];
    const Genome& variant = run.population()[slot].genome;
    ASSERT_EQ(variant.size(), parent.size()) << "slot " << slot;
    EXPECT_LE(differing(variant, parent), static_cast<int>((slot - 2) % 3 + 1)) << "slot " << slot;
  }
  int unlike_any_seed = 0;
  for (std::size_t slot = 12; slot < 22; ++slot) {
    const Genome& g = run.population()[slot].genome;
    unlike_any_seed += (g.size() != seeds[0].size() || differing(g, seeds[0]) > 3) &&
                       (g.size() != seeds[1].size() || differing(g, seeds[1]) > 3);
  }
  EXPECT_GE(unlike_any_seed, 8) << "the rest is random";
  // the same seed, the same initial population; no seeds, no variants
  SteadyStateTournament again(config, evaluator, 3, 1, seeds);
  for (std::size_t slot = 0; slot < 22; ++slot) EXPECT_EQ(again.population()[slot].genome, run.population()[slot].genome);
  EvolutionConfig plain = small_config(22, 2);
  SteadyStateTournament unseeded_variants(config, evaluator, 3, 1), unseeded(plain, evaluator, 3, 1);
  for (std::size_t slot = 0; slot < 22; ++slot)
    EXPECT_EQ(unseeded_variants.population()[slot].genome, unseeded.population()[slot].genome);
}

TEST(SteadyStateTournament, RejectsBadConfigAndThreads) {
  const PostureMatchEvaluator evaluator;
  EvolutionConfig config = small_config(8, 1);
  config.tournament_size = 3;
  EXPECT_THROW(SteadyStateTournament(config, evaluator, 1, 1), ConfigError);
  EXPECT_THROW(SteadyStateTournament(small_config(8, 1), evaluator, 1, 0), std::invalid_argument);
}

TEST(SteadyStateTournament, EvaluatorExceptionsReachTheCaller) {
  for (int threads : {1, 2, 3}) {
    const RecordingEvaluator evaluator(false, /*fail_above=*/0);  // every genome fails
    SteadyStateTournament run(small_config(16, 4), evaluator, 1, threads);
    EXPECT_THROW(run.step(), std::runtime_error);
    EXPECT_EQ(run.tournaments(), 0u);
  }
}

TEST(SteadyStateTournament, TopListsTheBestEvaluatedMembers) {
  const PostureMatchEvaluator evaluator;
  SteadyStateTournament run(small_config(40, 4), evaluator, 8, 1);
  for (int i = 0; i < 10; ++i) run.step();
  const std::vector<Member> top = run.population().top(5);
  ASSERT_EQ(top.size(), 5u);
  for (std::size_t i = 1; i < top.size(); ++i) {
    EXPECT_GE(top[i - 1].outcome->fitness, top[i].outcome->fitness);
  }
  std::size_t evaluated = 0;
  for (const Member& member : run.population().members()) {
    if (member.outcome) {
      ++evaluated;
      EXPECT_LE(member.outcome->fitness, top.front().outcome->fitness);
    }
  }
  EXPECT_EQ(run.population().top(1000).size(), evaluated);
}

TEST(SteadyStateTournament, ChildrenRecordTheirParentsHashes) {
  const RecordingEvaluator evaluator;
  SteadyStateTournament run(small_config(24, 2), evaluator, 5, 1);
  for (const Member& member : run.population().members()) EXPECT_FALSE(member.parents);
  std::vector<Champion> reported;
  run.on_new_best([&](const Champion& champion) { reported.push_back(champion); });
  for (int i = 0; i < 40; ++i) run.step();

  // parents are tournament winners, so they were evaluated: their hashes are known
  std::set<std::string> evaluated;
  for (const Genome& genome : evaluator.calls()) evaluated.insert(content_hash(genome));
  std::size_t children = 0;
  for (const Member& member : run.population().members()) {
    if (member.born_in_tournament == 0) {
      EXPECT_FALSE(member.parents);
      continue;
    }
    if (!member.parents) continue;  // a copy of a first-generation parent
    ++children;
    const std::string self = content_hash(member.genome);
    for (const std::string& parent : {member.parents->first, member.parents->second}) {
      EXPECT_EQ(parent.size(), 64u);
      EXPECT_TRUE(evaluated.count(parent)) << parent;
      EXPECT_NE(parent, self) << "a genome is never its own parent";
    }
  }
  EXPECT_GT(children, 0u);
  // a champion carries its member's parents; the first one is from the initial population
  ASSERT_GE(reported.size(), 2u);
  EXPECT_FALSE(reported.front().parents);
  EXPECT_EQ(reported.back().parents, run.best()->parents);
  bool bred_champion = false;
  for (const Champion& champion : reported) bred_champion |= champion.parents.has_value();
  EXPECT_TRUE(bred_champion);
}

// The island model's migration (cli/evolve_islands.cpp): the best of one run take the
// places of the worst of another, with their outcomes, and are never evaluated again.
TEST(SteadyStateTournament, ImmigrantsReplaceTheWorstAndKeepTheirOutcomes) {
  const RecordingEvaluator evaluator;
  SteadyStateTournament from(small_config(24, 2), evaluator, 11, 1);
  SteadyStateTournament to(small_config(24, 2), evaluator, 12, 1);
  for (int i = 0; i < 8; ++i) {
    from.step();
    to.step();
  }
  const std::vector<Member> emigrants = from.emigrants(3);
  ASSERT_EQ(emigrants.size(), 3u);
  EXPECT_EQ(emigrants.front().genome, from.population().top(1).front().genome);
  const std::vector<std::size_t> worst = to.population().worst(3);
  ASSERT_EQ(worst.size(), 3u);
  // the worst: evaluated ones, fitness ascending, no better than any other evaluated member
  for (std::size_t i = 1; i < worst.size(); ++i)
    EXPECT_LE(to.population()[worst[i - 1]].outcome->fitness, to.population()[worst[i]].outcome->fitness);
  for (std::size_t slot = 0; slot < to.population().size(); ++slot) {
    if (std::find(worst.begin(), worst.end(), slot) != worst.end() || !to.population()[slot].outcome) continue;
    EXPECT_GE(to.population()[slot].outcome->fitness, to.population()[worst.back()].outcome->fitness);
  }
  to.immigrate(emigrants);
  for (std::size_t i = 0; i < worst.size(); ++i) {
    const Member& placed = to.population()[worst[i]];
    EXPECT_EQ(placed.genome, emigrants[i].genome);
    EXPECT_EQ(placed.outcome, emigrants[i].outcome);
    EXPECT_EQ(placed.born_in_tournament, to.tournaments());
  }
  // the mean length is kept incrementally: it matches a recount
  double total = 0;
  for (const Member& member : to.population().members()) total += static_cast<double>(member.genome.size());
  EXPECT_DOUBLE_EQ(to.population().mean_length(), total / 24.0);
  // the immigrants are in the cache: running on evaluates none of them again
  const std::size_t calls = evaluator.calls().size();
  for (int i = 0; i < 20; ++i) to.step();
  std::size_t again = 0;
  for (std::size_t c = calls; c < evaluator.calls().size(); ++c) {
    for (const Member& e : emigrants) again += evaluator.calls()[c] == e.genome ? 1 : 0;
  }
  EXPECT_EQ(again, 0u);
  EXPECT_THROW(to.immigrate({Member{}}), std::invalid_argument);  // no outcome
}

}  // namespace
}  // namespace regait::evolution
