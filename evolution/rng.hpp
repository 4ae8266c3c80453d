// Rng: the one random number generator of evolution/.
//
// Reproducibility contract: the sequence of every function below, for a given seed, is
// part of regait's results (a run is replayed from its seed). It must never change
// silently: no std:: distributions (their output differs between standard libraries),
// and any change to these algorithms is a breaking change with a test to update.
// Generator: xoshiro256** 1.0 (Blackman & Vigna), state seeded by splitmix64.
// normal() uses std::log/std::sqrt/std::cos, whose last bit may differ between C
// libraries; evolution only uses it for initial lengths, which are rounded.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace regait::evolution {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) noexcept;

  std::uint64_t next() noexcept;  // 64 uniform bits

  // Uniform integer in [lo, hi] (inclusive; requires lo <= hi), unbiased: bitmask
  // rejection, which consumes one or more next() values.
  std::int64_t uniform_int(std::int64_t lo, std::int64_t hi) noexcept;
  // Index in [0, count) (requires count >= 1).
  std::size_t index(std::size_t count) noexcept;
  // Uniform double in [0, 1) from the top 53 bits of one next().
  double uniform01() noexcept;
  // True with probability p; always consumes exactly one next(), even for p = 0 or 1.
  bool bernoulli(double p) noexcept;
  // Normal(mean, sd) by Box-Muller from exactly two uniform01() values (no caching of
  // the second variate, so each call consumes the same amount of the sequence).
  double normal(double mean, double sd) noexcept;

 private:
  std::array<std::uint64_t, 4> state_{};
};

// `count` distinct indices in [0, size), in draw order, by rejection of repeated
// rng.index(size) draws (requires count <= size; cheap while count is small): the
// members of a batch of tournaments.
std::vector<std::size_t> distinct_indices(Rng& rng, std::size_t count, std::size_t size);

}  // namespace regait::evolution
