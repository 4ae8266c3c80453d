#include "evolution/rng.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace regait::evolution {
namespace {

// The reproducibility contract: these values were computed by an independent
// implementation of splitmix64 seeding + xoshiro256** (Python). If this test fails,
// every recorded run changes.
TEST(Rng, SequenceIsTheReferenceXoshiro256StarStar) {
  Rng zero(0);
  EXPECT_EQ(zero.next(), 0x99ec5f36cb75f2b4ULL);
  EXPECT_EQ(zero.next(), 0xbf6e1f784956452aULL);
  EXPECT_EQ(zero.next(), 0x1a5f849d4933e6e0ULL);
  EXPECT_EQ(zero.next(), 0x6aa594f1262d2d2cULL);
  Rng answer(42);
  EXPECT_EQ(answer.next(), 0x15780b2e0c2ec716ULL);
  EXPECT_EQ(answer.next(), 0x6104d9866d113a7eULL);
  EXPECT_EQ(answer.next(), 0xae17533239e499a1ULL);
  EXPECT_EQ(answer.next(), 0xecb8ad4703b360a1ULL);
}

TEST(Rng, SameSeedSameSequenceDifferentSeedDifferent) {
  Rng a(123), b(123), c(124);
  int same_as_c = 0;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    same_as_c += x == c.next();
  }
  EXPECT_EQ(same_as_c, 0);
}

TEST(Rng, UniformIntStaysInRangeAndHitsEveryValueEvenly) {
  Rng rng(1);
  std::vector<int> counts(23, 0);
  constexpr int kDraws = 230000;
  for (int i = 0; i < kDraws; ++i) {
    const std::int64_t value = rng.uniform_int(-11, 11);
    ASSERT_GE(value, -11);
    ASSERT_LE(value, 11);
    ++counts[static_cast<std::size_t>(value + 11)];
  }
  // each count ~ Binomial(230000, 1/23): mean 10000, sd ~98; 6 sd is a loose bound
  for (int count : counts) EXPECT_NEAR(count, 10000, 600);
}

TEST(Rng, UniformIntEdgeRanges) {
  Rng rng(2);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(rng.uniform_int(7, 7), 7);
  constexpr auto kMin = std::numeric_limits<std::int64_t>::min();
  constexpr auto kMax = std::numeric_limits<std::int64_t>::max();
  bool negative = false, positive = false;
  for (int i = 0; i < 100; ++i) {
    const std::int64_t value = rng.uniform_int(kMin, kMax);
    negative |= value < 0;
    positive |= value > 0;
  }
  EXPECT_TRUE(negative && positive);
  for (int i = 0; i < 100; ++i) EXPECT_GE(rng.uniform_int(kMax - 2, kMax), kMax - 2);
  for (int i = 0; i < 100; ++i) EXPECT_LT(rng.index(3), 3u);
}

TEST(Rng, Uniform01IsInTheHalfOpenUnitInterval) {
  Rng rng(3);
  double sum = 0.0;
  constexpr int kDraws = 100000;
  for (int i = 0; i < kDraws; ++i) {
    const double u = rng.uniform01();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  EXPECT_NEAR(sum / kDraws, 0.5, 0.01);
}

TEST(Rng, BernoulliExtremesAndOneDrawPerCall) {
  Rng rng(4), reference(4);
  for (int i = 0; i < 100; ++i) {
    EXPECT_TRUE(rng.bernoulli(1.0));
    EXPECT_FALSE(rng.bernoulli(0.0));
  }
  for (int i = 0; i < 200; ++i) reference.next();
  EXPECT_EQ(rng.next(), reference.next());
}

TEST(Rng, NormalHasTheRequestedMeanAndSdAndUsesTwoDraws) {
  Rng rng(5);
  constexpr int kDraws = 50000;
  double sum = 0.0, sum_squares = 0.0;
  for (int i = 0; i < kDraws; ++i) {
    const double x = rng.normal(20.0, 5.0);
    ASSERT_TRUE(std::isfinite(x));
    sum += x;
    sum_squares += x * x;
  }
  const double mean = sum / kDraws;
  EXPECT_NEAR(mean, 20.0, 0.1);
  EXPECT_NEAR(std::sqrt(sum_squares / kDraws - mean * mean), 5.0, 0.1);

  Rng a(6), b(6);
  a.normal(0.0, 1.0);
  b.next();
  b.next();
  EXPECT_EQ(a.next(), b.next());
}

}  // namespace
}  // namespace regait::evolution
