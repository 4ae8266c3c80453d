#include "evolution/gait_strategy.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>

namespace regait::evolution {
namespace {

// The hand-made gait's shape: four postures and their mirror images (joints 0-4 the left
// leg, 5-9 the right, 10-11 the shoulders; partner: left <-> right).
JointLayout left_right() {
  JointLayout layout = JointLayout::identity();
  for (int j = 0; j < 5; ++j) {
    layout.partner[j] = static_cast<std::uint8_t>(j + 5);
    layout.partner[j + 5] = static_cast<std::uint8_t>(j);
  }
  layout.partner[10] = 11;
  layout.partner[11] = 10;
  return layout;
}

GaitTable symmetric_table() {
  GaitTable table;
  const int ticks[4] = {40, 20, 40, 20};
  for (int i = 0; i < 4; ++i) {
    GaitTable::Posture posture;
    posture.ticks = ticks[i];
    for (int j = 0; j < kJointCount; ++j) posture.units[j] = 100.0 + 3.0 * j + 5.0 * i;
    table.postures.push_back(posture);
  }
  const JointLayout mirror = left_right();
  for (int i = 0; i < 4; ++i) {
    GaitTable::Posture image = table.postures[static_cast<std::size_t>(i)];
    for (int j = 0; j < kJointCount; ++j) image.units[mirror.partner[j]] = table.postures[static_cast<std::size_t>(i)].units[j];
    table.postures.push_back(image);
  }
  return table;
}

// A deterministic stand-in for the simulator: the closer every unit to 130 and the
// shorter the cycle, the fitter (what matters here is selection, not walking).
class TargetEvaluator : public GaitEvaluator {
 public:
  Outcome evaluate(const GaitTable& table) const override {
    ++calls;
    double error = 0.0;
    for (const GaitTable::Posture& p : table.postures) {
      for (double u : p.units) error += std::fabs(u - 130.0);
    }
    Outcome outcome;
    outcome.fitness = -error / 100.0 - cycle_ticks(table) / 1000.0;
    outcome.distance_m = 1.0 / (1.0 + error);
    return outcome;
  }
  mutable std::atomic<int> calls{0};
};

TEST(GaitStrategy, StartsFromTheStartTableAndItsNeighbourhood) {
  const TargetEvaluator evaluator;
  GaitStrategyConfig config;
  const GaitTable start = symmetric_table();
  const GaitStrategy es(config, evaluator, start, 1, 1, left_right());
  ASSERT_EQ(es.population().size(), 30u);
  EXPECT_TRUE(es.symmetric());
  EXPECT_EQ(es.population().front().table, start) << "the hand-made table is a member";
  int differing = 0;
  for (const GaitMember& m : es.population()) {
    EXPECT_FALSE(m.outcome.has_value());
    EXPECT_EQ(m.sigma, config.sigma_units);
    EXPECT_TRUE(is_mirror_symmetric(m.table, left_right()));
    for (std::size_t i = 0; i < start.postures.size(); ++i) {
      for (int j = 0; j < kJointCount; ++j) {
        const double u = m.table.postures[i].units[j];
        EXPECT_EQ(u, std::round(u));
        EXPECT_LE(std::fabs(u - start.postures[i].units[j]), config.init_range_units);
      }
    }
    differing += m.table != start;
  }
  EXPECT_GE(differing, 25);
  EXPECT_EQ(evaluator.calls, 0) << "nothing is evaluated before the first step";
}

TEST(GaitStrategy, EachGenerationReplacesTheTwoWorseOfFourByOffspringOfTheTwoBetter) {
  const TargetEvaluator evaluator;
  GaitStrategyConfig config;
  config.batch_tournaments = 1;
  GaitStrategy es(config, evaluator, symmetric_table(), 5, 1, left_right());
  for (int generation = 1; generation <= 40; ++generation) {
    const std::vector<GaitMember> before = es.population();
    const std::vector<GaitStatsRow> rows = es.step();
    ASSERT_EQ(rows.size(), 1u);
    EXPECT_EQ(rows[0].generation, static_cast<std::uint64_t>(generation));
    // exactly two slots hold newborns of this generation; the two parents are the
    // better two of the four evaluated in it, and both survive as they were
    std::vector<std::size_t> born, evaluated_now;
    for (std::size_t s = 0; s < es.population().size(); ++s) {
      const GaitMember& m = es.population()[s];
      if (m.born_in_generation == static_cast<std::uint64_t>(generation)) {
        born.push_back(s);
        EXPECT_FALSE(m.outcome.has_value());
        EXPECT_TRUE(is_mirror_symmetric(m.table, left_right()));
      } else if (m.outcome && !before[s].outcome) {
        evaluated_now.push_back(s);
      }
      if (m.born_in_generation != static_cast<std::uint64_t>(generation)) {
        EXPECT_EQ(m.table, before[s].table);
      }
    }
    ASSERT_EQ(born.size(), 2u);
    for (std::size_t s : born) {
      const Outcome worse = evaluator.evaluate(before[s].table);
      for (std::size_t kept : evaluated_now) {
        EXPECT_GE(es.population()[kept].outcome->fitness, worse.fitness) << "a survivor is no worse than a replaced one";
      }
    }
  }
}

TEST(GaitStrategy, TheBestOnlyImprovesAndSelectionFindsTheTarget) {
  const TargetEvaluator evaluator;
  GaitStrategy es(GaitStrategyConfig{}, evaluator, symmetric_table(), 3, 2, left_right());
  double previous = -1e9;
  std::uint64_t evaluations = 0;
  double first = 0.0;
  for (int i = 0; i < 150; ++i) {
    for (const GaitStatsRow& row : es.step()) {
      if (row.generation == 1) first = row.best_fitness;
      EXPECT_GE(row.best_fitness, previous);
      EXPECT_GE(row.best_fitness, row.generation_best_fitness);
      EXPECT_GE(row.evaluations, evaluations);
      EXPECT_LE(row.evaluations, es.evaluations());
      evaluations = row.evaluations;
      previous = row.best_fitness;
    }
  }
  ASSERT_TRUE(es.best().has_value());
  EXPECT_GT(es.best()->outcome.fitness, first + 1.0) << "units moved towards 130";
  EXPECT_TRUE(is_mirror_symmetric(es.best()->table, left_right()));
}

TEST(GaitStrategy, TheSameSeedGivesTheSameRunForAnyThreadCount) {
  const TargetEvaluator evaluator;
  const auto run = [&](std::uint64_t seed, int threads) {
    GaitStrategy es(GaitStrategyConfig{}, evaluator, symmetric_table(), seed, threads, left_right());
    std::vector<GaitStatsRow> rows;
    for (int i = 0; i < 30; ++i) {
      for (const GaitStatsRow& row : es.step()) rows.push_back(row);
    }
    return std::make_pair(rows, es.best()->table);
  };
  const auto one = run(9, 1);
  EXPECT_EQ(one, run(9, 2));
  EXPECT_EQ(one, run(9, 3));
  EXPECT_NE(one.first, run(10, 2).first);
}

TEST(GaitStrategy, AnAsymmetricTableEvolvesWhole) {
  const TargetEvaluator evaluator;
  GaitTable start = symmetric_table();
  start.postures[5].units[0] += 1.0;
  EXPECT_FALSE(is_mirror_symmetric(start, left_right()));
  GaitStrategy es(GaitStrategyConfig{}, evaluator, start, 1, 1, left_right());
  EXPECT_FALSE(es.symmetric());
  for (int i = 0; i < 20; ++i) es.step();
  bool second_half_changed = false;
  for (const GaitMember& m : es.population()) {
    for (std::size_t i = 4; i < 8; ++i) second_half_changed |= m.table.postures[i] != start.postures[i];
  }
  EXPECT_TRUE(second_half_changed);
  // no mirror given: nothing is symmetric
  EXPECT_FALSE(GaitStrategy(GaitStrategyConfig{}, evaluator, symmetric_table(), 1).symmetric());
}

TEST(GaitStrategy, BadConfigurationsAndTablesAreRefusedByName) {
  const TargetEvaluator evaluator;
  GaitStrategyConfig config;
  config.population_size = 3;
  try {
    GaitStrategy(config, evaluator, symmetric_table(), 1);
    FAIL() << "population 3 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("population_size"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GaitStrategy(GaitStrategyConfig{}, evaluator, GaitTable{}, 1), std::invalid_argument);
  EXPECT_THROW(GaitStrategy(GaitStrategyConfig{}, evaluator, symmetric_table(), 1, 0), std::invalid_argument);
}

TEST(GaitText, ATableRoundTripsThroughItsText) {
  const GaitTable table = symmetric_table();
  const std::string text = to_text(table, "two lines\nof header");
  EXPECT_EQ(text.rfind("# two lines\n# of header\n40: 100 ", 0), 0u) << text;
  EXPECT_EQ(parse_gait(text), table);
  GaitTable fractional = table;
  fractional.postures[0].units[3] = 101.123456789;
  EXPECT_EQ(parse_gait(to_text(fractional)), fractional);
}

}  // namespace
}  // namespace regait::evolution
