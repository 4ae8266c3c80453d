#include "evolution/outcome_cache.hpp"

#include <gtest/gtest.h>

namespace regait::evolution {
namespace {

Genome genome_number(int n) {
  return Genome(
      {Instruction{static_cast<std::uint8_t>(n % 24), static_cast<std::uint8_t>(n / 24), 1, 12}});
}

Outcome with_fitness(double fitness) {
  Outcome outcome;
  outcome.fitness = fitness;
  return outcome;
}

TEST(OutcomeCache, FindsWhatWasInserted) {
  OutcomeCache cache(10);
  const Genome genome = genome_number(3);
  EXPECT_FALSE(cache.find(genome, fingerprint(genome)));
  cache.insert(genome, fingerprint(genome), with_fitness(2.5));
  ASSERT_TRUE(cache.find(genome, fingerprint(genome)));
  EXPECT_EQ(cache.find(genome, fingerprint(genome))->fitness, 2.5);
  EXPECT_FALSE(cache.find(genome_number(4), fingerprint(genome_number(4))));
}

TEST(OutcomeCache, ComparesGenomesNotOnlyFingerprints) {
  OutcomeCache cache(10);
  cache.insert(genome_number(1), 42, with_fitness(1.0));
  EXPECT_FALSE(cache.find(genome_number(2), 42));  // a forced fingerprint collision
  cache.insert(genome_number(2), 42, with_fitness(2.0));
  EXPECT_EQ(cache.find(genome_number(1), 42)->fitness, 1.0);
  EXPECT_EQ(cache.find(genome_number(2), 42)->fitness, 2.0);
}

TEST(OutcomeCache, EvictsTheOldestBeyondItsCapacity) {
  OutcomeCache cache(3);
  for (int n = 0; n < 5; ++n)
    cache.insert(genome_number(n), fingerprint(genome_number(n)), with_fitness(n));
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_FALSE(cache.find(genome_number(0), fingerprint(genome_number(0))));
  EXPECT_FALSE(cache.find(genome_number(1), fingerprint(genome_number(1))));
  EXPECT_TRUE(cache.find(genome_number(4), fingerprint(genome_number(4))));
  OutcomeCache disabled(0);
  disabled.insert(genome_number(0), 1, with_fitness(0.0));
  EXPECT_EQ(disabled.size(), 0u);
}

TEST(OutcomeCache, FingerprintSeparatesLengthAndOrder) {
  const Genome ab({{1, 2, 3, 12}, {4, 5, 1, 13}});
  const Genome ba({{4, 5, 1, 13}, {1, 2, 3, 12}});
  EXPECT_EQ(fingerprint(ab), fingerprint(Genome(ab.code())));
  EXPECT_NE(fingerprint(ab), fingerprint(ba));
  EXPECT_NE(fingerprint(Genome{}), fingerprint(Genome({{0, 0, 1, 12}})));
}

}  // namespace
}  // namespace regait::evolution
