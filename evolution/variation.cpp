#include "evolution/variation.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace regait::evolution {
namespace {

struct Segment {
  std::size_t begin = 0;
  std::size_t end = 0;
  std::size_t size() const noexcept { return end - begin; }
};

using Code = std::vector<Instruction>;

std::uint8_t draw_gene(Rng& rng, int lo, int hi) {
  return static_cast<std::uint8_t>(rng.uniform_int(lo, hi));
}

// Two distinct cut points of 0..length, uniform over the unordered pairs.
Segment random_segment(Rng& rng, std::size_t length) {
  if (length == 0) return {};
  const std::size_t first = rng.index(length + 1);
  std::size_t second = rng.index(length);
  if (second >= first) ++second;
  return {std::min(first, second), std::max(first, second)};
}

// `into` with `cut` replaced by `insert`.
Code splice(const Code& into, Segment cut, const Code& from, Segment insert) {
  Code child;
  child.reserve(into.size() - cut.size() + insert.size());
  child.insert(child.end(), into.begin(), into.begin() + static_cast<std::ptrdiff_t>(cut.begin));
  child.insert(child.end(), from.begin() + static_cast<std::ptrdiff_t>(insert.begin),
               from.begin() + static_cast<std::ptrdiff_t>(insert.end));
  child.insert(child.end(), into.begin() + static_cast<std::ptrdiff_t>(cut.end), into.end());
  return child;
}

Children swap_segments(const Genome& a, Segment in_a, const Genome& b, Segment in_b) {
  return {Genome(splice(a.code(), in_a, b.code(), in_b)),
          Genome(splice(b.code(), in_b, a.code(), in_a))};
}

}  // namespace

Instruction random_instruction(Rng& rng, int source_registers) {
  Instruction instruction;
  instruction.src1 = draw_gene(rng, 0, source_registers - 1);
  instruction.src2 = draw_gene(rng, 0, source_registers - 1);
  instruction.op = draw_gene(rng, 1, kOpCount);
  instruction.dst = draw_gene(rng, kFirstWorkRegister, kLastWorkRegister);
  return instruction;
}

Genome random_genome(Rng& rng, const EvolutionConfig& config) {
  const double drawn = std::round(rng.normal(config.initial_length_mean, config.initial_length_sd));
  const double length = std::clamp(drawn, 1.0, static_cast<double>(config.max_length));
  Code code(static_cast<std::size_t>(length));
  for (Instruction& instruction : code) instruction = random_instruction(rng, config.source_registers);
  return Genome(std::move(code));
}

Children homologous_crossover(const Genome& a, const Genome& b, Rng& rng) {
  const Segment segment = random_segment(rng, std::min(a.size(), b.size()));
  return swap_segments(a, segment, b, segment);
}

Children nonhomologous_crossover(const Genome& a, const Genome& b, Rng& rng, int max_length) {
  // signed arithmetic: the bounds below may go negative
  const auto la = static_cast<long long>(a.size());
  const auto lb = static_cast<long long>(b.size());
  const auto max = static_cast<long long>(max_length);
  const Segment in_a = random_segment(rng, a.size());
  const auto sa = static_cast<long long>(in_a.size());
  // child 1 = la - sa + sb and child 2 = lb - sb + sa must both lie in 1..max
  const long long lowest = std::max({lb > 0 ? 1LL : 0LL, sa + lb - max, sa - la + 1});
  const long long highest = std::min({lb, max - la + sa, lb + sa - 1});
  if (lowest > highest) return {a, b};
  const auto sb = static_cast<std::size_t>(rng.uniform_int(lowest, highest));
  const std::size_t begin = rng.index(b.size() - sb + 1);
  return swap_segments(a, in_a, b, Segment{begin, begin + sb});
}

Children crossover(const Genome& a, const Genome& b, Rng& rng, const EvolutionConfig& config) {
  if (rng.bernoulli(config.homologous_ratio)) return homologous_crossover(a, b, rng);
  return nonhomologous_crossover(a, b, rng, config.max_length);
}

Genome mutate(const Genome& genome, Rng& rng, int source_registers) {
  if (genome.empty()) return genome;
  Code code = genome.code();
  Instruction& instruction = code[rng.index(code.size())];
  switch (rng.uniform_int(0, 3)) {
    case 0: instruction.src1 = draw_gene(rng, 0, source_registers - 1); break;
    case 1: instruction.src2 = draw_gene(rng, 0, source_registers - 1); break;
    case 2: instruction.op = draw_gene(rng, 1, kOpCount); break;
    default: instruction.dst = draw_gene(rng, kFirstWorkRegister, kLastWorkRegister); break;
  }
  return Genome(std::move(code));
}

Children breed(const Genome& a, const Genome& b, Rng& rng, const EvolutionConfig& config) {
  Children children =
      rng.bernoulli(config.crossover_rate) ? crossover(a, b, rng, config) : Children{a, b};
  if (rng.bernoulli(config.mutation_rate)) children.first = mutate(children.first, rng, config.source_registers);
  if (rng.bernoulli(config.mutation_rate)) children.second = mutate(children.second, rng, config.source_registers);
  return children;
}

}  // namespace regait::evolution
