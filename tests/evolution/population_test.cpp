#include "evolution/population.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace regait::evolution {
namespace {

Genome of_length(std::size_t length) { return Genome(std::vector<Instruction>(length)); }

Outcome with_fitness(double fitness) {
  Outcome outcome;
  outcome.fitness = fitness;
  return outcome;
}

TEST(Population, MeanLengthFollowsReplacements) {
  Population population({of_length(2), of_length(4), Genome{}, of_length(6)});
  EXPECT_DOUBLE_EQ(population.mean_length(), 3.0);
  population.replace(2, of_length(8), 1);
  EXPECT_DOUBLE_EQ(population.mean_length(), 5.0);
  population.replace(0, Genome{}, 2);
  EXPECT_DOUBLE_EQ(population.mean_length(), 4.5);
  EXPECT_EQ(population[0].born_in_tournament, 2u);
  EXPECT_EQ(Population().mean_length(), 0.0);
}

TEST(Population, ReplaceClearsTheOutcome) {
  Population population({of_length(1), of_length(2)});
  population.set_outcome(1, with_fitness(3.0));
  ASSERT_TRUE(population[1].outcome);
  population.replace(1, of_length(3), 7);
  EXPECT_FALSE(population[1].outcome);
  EXPECT_EQ(population[1].genome.size(), 3u);
}

TEST(Population, ReplaceRecordsTheParents) {
  Population population({of_length(1), of_length(2)});
  EXPECT_FALSE(population[0].parents);  // the initial population has none
  const Parents parents{std::string(64, 'a'), std::string(64, 'b')};
  population.replace(0, of_length(3), 1, parents);
  ASSERT_TRUE(population[0].parents);
  EXPECT_EQ(*population[0].parents, parents);
  EXPECT_EQ(population.top(0).size(), 0u);
  population.replace(0, of_length(4), 2);  // a replacement without parents clears them
  EXPECT_FALSE(population[0].parents);
}

TEST(Population, TopOrdersByFitnessThenSlotAndSkipsUnevaluated) {
  Population population({of_length(1), of_length(2), of_length(3), of_length(4), of_length(5)});
  population.set_outcome(0, with_fitness(1.0));
  population.set_outcome(1, with_fitness(std::nan("")));  // ranks below everything
  population.set_outcome(2, with_fitness(5.0));
  population.set_outcome(4, with_fitness(1.0));
  const std::vector<Member> top = population.top(10);
  ASSERT_EQ(top.size(), 4u);
  EXPECT_EQ(top[0].genome.size(), 3u);
  EXPECT_EQ(top[1].genome.size(), 1u);  // ties: lower slot first
  EXPECT_EQ(top[2].genome.size(), 5u);
  EXPECT_EQ(top[3].genome.size(), 2u);
  EXPECT_EQ(population.top(2).size(), 2u);
  EXPECT_EQ(selection_fitness(with_fitness(std::nan(""))),
            -std::numeric_limits<double>::infinity());
}

}  // namespace
}  // namespace regait::evolution
