#include "evolution/variation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

namespace regait::evolution {
namespace {

using Code = std::vector<Instruction>;

// The id-th of the 24 * 24 * 5 * 12 = 34560 distinct valid instructions.
Instruction instruction_number(int id) {
  return Instruction{static_cast<std::uint8_t>(id % 24), static_cast<std::uint8_t>(id / 24 % 24),
                     static_cast<std::uint8_t>(1 + id / 576 % 5),
                     static_cast<std::uint8_t>(12 + id / 2880 % 12)};
}

// A genome of distinct instructions drawn from ids [first, first + length), so that every
// instruction of a child tells which parent and position it came from.
Genome tagged_genome(int first, std::size_t length) {
  Code code;
  for (std::size_t i = 0; i < length; ++i)
    code.push_back(instruction_number(first + static_cast<int>(i)));
  return Genome(std::move(code));
}

Code slice(const Code& code, std::size_t begin, std::size_t end) {
  return Code(code.begin() + static_cast<std::ptrdiff_t>(begin),
              code.begin() + static_cast<std::ptrdiff_t>(end));
}

Code concat(const Code& x, const Code& y, const Code& z) {
  Code all = x;
  all.insert(all.end(), y.begin(), y.end());
  all.insert(all.end(), z.begin(), z.end());
  return all;
}

struct Cuts {
  std::size_t a1, a2, b1, b2;
};

// Recovers the two segments a two-point crossover of tagged parents a and b swapped, or
// nullopt if the children are not such a swap at instruction boundaries.
std::optional<Cuts> find_swap(const Code& a, const Code& b, const Code& child1,
                              const Code& child2) {
  Cuts cuts{};
  while (cuts.a1 < std::min(a.size(), child1.size()) && child1[cuts.a1] == a[cuts.a1]) ++cuts.a1;
  std::size_t position = cuts.a1;
  cuts.b1 = cuts.b2 = 0;
  if (position < child1.size()) {
    const auto in_b = std::find(b.begin(), b.end(), child1[position]);
    if (in_b != b.end()) {
      cuts.b1 = cuts.b2 = static_cast<std::size_t>(in_b - b.begin());
      while (position < child1.size() && cuts.b2 < b.size() && child1[position] == b[cuts.b2]) {
        ++position;
        ++cuts.b2;
      }
    }
  }
  const std::size_t suffix = child1.size() - position;
  if (suffix > a.size() || a.size() - suffix < cuts.a1) return std::nullopt;
  cuts.a2 = a.size() - suffix;
  if (slice(child1, position, child1.size()) != slice(a, cuts.a2, a.size())) return std::nullopt;
  if (cuts.b1 == cuts.b2 && cuts.a1 == cuts.a2) cuts.b1 = cuts.b2 = 0;  // nothing swapped
  const Code expected2 =
      concat(slice(b, 0, cuts.b1), slice(a, cuts.a1, cuts.a2), slice(b, cuts.b2, b.size()));
  if (child2 != expected2) return std::nullopt;
  return cuts;
}

void expect_genes_in_range(const Genome& genome) {
  for (std::size_t i = 0; i < genome.size(); ++i) {
    EXPECT_NO_THROW(validate_instruction(genome.code()[i], i));
  }
}

TEST(Variation, RandomInstructionsCoverExactlyTheGeneRanges) {
  for (const int sources : {kPaperRegisterCount, kRegisterCount}) {
    Rng rng(1);
    std::set<int> src1, src2, op, dst;
    for (int i = 0; i < 5000; ++i) {
      const Instruction instruction = random_instruction(rng, sources);
      EXPECT_NO_THROW(validate_instruction(instruction, 0));
      src1.insert(instruction.src1);
      src2.insert(instruction.src2);
      op.insert(instruction.op);
      dst.insert(instruction.dst);
    }
    // DESIGN.md: sources 0..23 (the paper says 1..23), and r24, r25 with the clock
    EXPECT_EQ(src1.size(), static_cast<std::size_t>(sources));
    EXPECT_EQ(*src1.begin(), 0);
    EXPECT_EQ(*src1.rbegin(), sources - 1);
    EXPECT_EQ(src2.size(), static_cast<std::size_t>(sources));
    EXPECT_EQ(op.size(), 5u);
    EXPECT_EQ(dst.size(), 12u);
    EXPECT_EQ(*dst.begin(), 12);
    EXPECT_EQ(*dst.rbegin(), 23);
  }
}

TEST(Variation, WithoutTheClockNoSourceNamesIt) {
  Rng rng(11);
  EvolutionConfig config;
  config.source_registers = kPaperRegisterCount;
  for (int trial = 0; trial < 300; ++trial) {
    const Genome genome = mutate(random_genome(rng, config), rng, config.source_registers);
    for (const Instruction& instruction : genome.code()) {
      EXPECT_LT(instruction.src1, kPaperRegisterCount);
      EXPECT_LT(instruction.src2, kPaperRegisterCount);
    }
  }
}

TEST(Variation, RandomGenomeLengthsAreNormalRoundedAndClamped) {
  Rng rng(2);
  const EvolutionConfig config;
  double sum = 0.0;
  std::size_t shortest = 1000, longest = 0;
  constexpr int kGenomes = 4000;
  for (int i = 0; i < kGenomes; ++i) {
    const Genome genome = random_genome(rng, config);
    sum += static_cast<double>(genome.size());
    shortest = std::min(shortest, genome.size());
    longest = std::max(longest, genome.size());
  }
  EXPECT_NEAR(sum / kGenomes, 20.0, 0.3);
  EXPECT_GE(shortest, 1u);
  EXPECT_LE(longest, 45u);

  EvolutionConfig extreme;
  extreme.initial_length_sd = 0.0;
  extreme.initial_length_mean = 1000.0;
  EXPECT_EQ(random_genome(rng, extreme).size(), 256u);
  extreme.max_length = 30;
  EXPECT_EQ(random_genome(rng, extreme).size(), 30u);
  extreme.initial_length_mean = -4.0;
  EXPECT_EQ(random_genome(rng, extreme).size(), 1u);
}

TEST(Variation, HomologousCrossoverSwapsTheSameSegmentAndKeepsLengths) {
  Rng rng(3);
  for (int trial = 0; trial < 500; ++trial) {
    const Genome a = tagged_genome(0, 1 + rng.index(40));
    const Genome b = tagged_genome(20000, 1 + rng.index(40));
    const auto [child1, child2] = homologous_crossover(a, b, rng);
    ASSERT_EQ(child1.size(), a.size());
    ASSERT_EQ(child2.size(), b.size());
    const auto cuts = find_swap(a.code(), b.code(), child1.code(), child2.code());
    ASSERT_TRUE(cuts) << "trial " << trial;
    EXPECT_EQ(cuts->a1, cuts->b1);
    EXPECT_EQ(cuts->a2, cuts->b2);
    EXPECT_LT(cuts->a1, cuts->a2);  // a non-empty segment
    EXPECT_LE(cuts->a2, std::min(a.size(), b.size()));
  }
}

TEST(Variation, NonHomologousCrossoverSwapsSegmentsAndRespectsTheLengthLimits) {
  Rng rng(4);
  int changed_lengths = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const int max_length = trial % 2 == 0 ? 256 : 30;
    const Genome a = tagged_genome(0, 1 + rng.index(static_cast<std::size_t>(max_length)));
    const Genome b = tagged_genome(20000, 1 + rng.index(static_cast<std::size_t>(max_length)));
    const auto [child1, child2] = nonhomologous_crossover(a, b, rng, max_length);
    ASSERT_TRUE(find_swap(a.code(), b.code(), child1.code(), child2.code())) << "trial " << trial;
    EXPECT_EQ(child1.size() + child2.size(), a.size() + b.size());
    EXPECT_GE(child1.size(), 1u);
    EXPECT_GE(child2.size(), 1u);
    EXPECT_LE(child1.size(), static_cast<std::size_t>(max_length));
    EXPECT_LE(child2.size(), static_cast<std::size_t>(max_length));
    changed_lengths += child1.size() != a.size();
  }
  EXPECT_GT(changed_lengths, 400);
}

TEST(Variation, NonHomologousCrossoverNeverExceedsTheMaximumWithFullParents) {
  Rng rng(5);
  const Genome a = tagged_genome(0, 256);
  const Genome b = tagged_genome(20000, 256);
  for (int trial = 0; trial < 200; ++trial) {
    const auto [child1, child2] = nonhomologous_crossover(a, b, rng, 256);
    EXPECT_EQ(child1.size(), 256u);  // the only lengths that fit
    EXPECT_EQ(child2.size(), 256u);
  }
}

TEST(Variation, CrossoverHandlesEmptyParents) {
  Rng rng(6);
  const Genome empty;
  const Genome one = tagged_genome(0, 1);
  const Genome five = tagged_genome(100, 5);
  for (int trial = 0; trial < 50; ++trial) {
    EXPECT_EQ(homologous_crossover(empty, five, rng), Children(empty, five));
    EXPECT_EQ(nonhomologous_crossover(empty, empty, rng, 256), Children(empty, empty));
    EXPECT_EQ(nonhomologous_crossover(empty, one, rng, 256), Children(empty, one));
    EXPECT_EQ(nonhomologous_crossover(one, empty, rng, 256), Children(one, empty));
    const auto [child1, child2] = nonhomologous_crossover(empty, five, rng, 256);
    EXPECT_GE(child1.size(), 1u);
    EXPECT_GE(child2.size(), 1u);
    EXPECT_EQ(child1.size() + child2.size(), 5u);
    EXPECT_TRUE(find_swap(empty.code(), five.code(), child1.code(), child2.code()));
  }
}

TEST(Variation, CrossoverChoosesHomologousByItsRatio) {
  Rng rng(7);
  EvolutionConfig config;
  int kept = 0;
  constexpr int kTrials = 2000;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Genome a = tagged_genome(0, 20 + rng.index(20));
    const Genome b = tagged_genome(20000, 20 + rng.index(20));
    const auto [child1, child2] = crossover(a, b, rng, config);
    kept += child1.size() == a.size() && child2.size() == b.size();
  }
  // homologous 80% of the time, plus the few non-homologous swaps of equal lengths
  EXPECT_NEAR(kept / static_cast<double>(kTrials), 0.8, 0.05);
  config.homologous_ratio = 1.0;
  for (int trial = 0; trial < 100; ++trial) {
    const Genome a = tagged_genome(0, 10), b = tagged_genome(20000, 30);
    EXPECT_EQ(crossover(a, b, rng, config).first.size(), 10u);
  }
}

TEST(Variation, MutationChangesAtMostOneGeneOfOneInstruction) {
  Rng rng(8);
  const EvolutionConfig config;
  std::set<int> mutated_genes;
  int unchanged = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Genome parent = random_genome(rng, config);
    const Genome child = mutate(parent, rng);
    ASSERT_EQ(child.size(), parent.size());
    expect_genes_in_range(child);
    int changed_genes = 0;
    for (std::size_t i = 0; i < parent.size(); ++i) {
      const Instruction& p = parent.code()[i];
      const Instruction& c = child.code()[i];
      const int genes[4][2] = {{p.src1, c.src1}, {p.src2, c.src2}, {p.op, c.op}, {p.dst, c.dst}};
      for (int gene = 0; gene < 4; ++gene) {
        if (genes[gene][0] != genes[gene][1]) {
          ++changed_genes;
          mutated_genes.insert(gene);
        }
      }
    }
    EXPECT_LE(changed_genes, 1);
    unchanged += changed_genes == 0;
  }
  EXPECT_EQ(mutated_genes.size(), 4u);
  // a redraw repeats the old value with probability 1/26, 1/5 or 1/12: ~6% overall
  EXPECT_GT(unchanged, 40);
  EXPECT_LT(unchanged, 250);
  EXPECT_EQ(mutate(Genome{}, rng), Genome{});
}

TEST(Variation, BreedIsReproducibleAndHonoursItsRates) {
  const EvolutionConfig config;
  Rng first(9), second(9);
  const Genome a = random_genome(first, config), b = random_genome(first, config);
  second = first;
  for (int trial = 0; trial < 100; ++trial) {
    EXPECT_EQ(breed(a, b, first, config), breed(a, b, second, config));
  }
  EvolutionConfig none = config;
  none.crossover_rate = 0.0;
  none.mutation_rate = 0.0;
  for (int trial = 0; trial < 100; ++trial) EXPECT_EQ(breed(a, b, first, none), Children(a, b));
  EXPECT_NO_THROW(breed(Genome{}, Genome{}, first, config));
}

}  // namespace
}  // namespace regait::evolution
