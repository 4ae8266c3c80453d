#include "evolution/rng.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

namespace regait::evolution {
namespace {

std::uint64_t splitmix64(std::uint64_t& x) noexcept {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace

Rng::Rng(std::uint64_t seed) noexcept {
  // splitmix64 never yields four zero words, the one state xoshiro must avoid
  for (std::uint64_t& word : state_) word = splitmix64(seed);
}

std::uint64_t Rng::next() noexcept {
  const std::uint64_t result = std::rotl(state_[1] * 5, 7) * 9;
  const std::uint64_t t = state_[1] << 17;
  state_[2] ^= state_[0];
  state_[3] ^= state_[1];
  state_[1] ^= state_[2];
  state_[0] ^= state_[3];
  state_[2] ^= t;
  state_[3] = std::rotl(state_[3], 45);
  return result;
}

std::int64_t Rng::uniform_int(std::int64_t lo, std::int64_t hi) noexcept {
  // unsigned arithmetic: hi - lo may overflow int64 but never uint64
  const std::uint64_t span = static_cast<std::uint64_t>(hi) - static_cast<std::uint64_t>(lo);
  if (span == ~std::uint64_t{0}) return static_cast<std::int64_t>(next());
  // the smallest all-ones mask covering span: more than half of the draws are accepted
  const std::uint64_t mask = span == 0 ? 0 : ~std::uint64_t{0} >> std::countl_zero(span);
  std::uint64_t draw = next() & mask;
  while (draw > span) draw = next() & mask;
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(lo) + draw);
}

std::size_t Rng::index(std::size_t count) noexcept {
  return static_cast<std::size_t>(uniform_int(0, static_cast<std::int64_t>(count) - 1));
}

double Rng::uniform01() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

bool Rng::bernoulli(double p) noexcept { return uniform01() < p; }

double Rng::normal(double mean, double sd) noexcept {
  const double u1 = 1.0 - uniform01();  // (0, 1]: log(u1) is finite
  const double u2 = uniform01();
  const double radius = std::sqrt(-2.0 * std::log(u1));
  return mean + sd * radius * std::cos(2.0 * std::numbers::pi * u2);
}

std::vector<std::size_t> distinct_indices(Rng& rng, std::size_t count, std::size_t size) {
  std::vector<std::size_t> indices;
  indices.reserve(count);
  while (indices.size() < count) {
    const std::size_t index = rng.index(size);
    if (std::find(indices.begin(), indices.end(), index) == indices.end()) indices.push_back(index);
  }
  return indices;
}

}  // namespace regait::evolution
