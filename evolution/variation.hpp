// Variation: random genomes, two-point crossover at instruction boundaries, mutation.
//
// Every function draws from the Rng in a fixed order (documented per function), which
// is part of the reproducibility contract (rng.hpp).
// A segment is a half-open range [begin, end) of instruction indices; its cut points
// are instruction boundaries 0..size.
#pragma once

#include <cstddef>
#include <utility>

#include "evolution/config.hpp"
#include "evolution/genome.hpp"
#include "evolution/rng.hpp"

namespace regait::evolution {

using Children = std::pair<Genome, Genome>;

// Genes uniform over their ranges (src1, src2 0..source_registers-1; op 1..5; dst
// 12..23), drawn in that order. source_registers: 24 (the paper) or 26 (with the clock).
Instruction random_instruction(Rng& rng, int source_registers = kRegisterCount);

// Length = round(Normal(initial_length_mean, initial_length_sd)) clamped to
// 1..max_length (one normal() draw), then that many random instructions.
Genome random_genome(Rng& rng, const EvolutionConfig& config);

// Homologous: the same two distinct cut points in both parents, drawn within the
// shorter parent; the middle segments are swapped, so both lengths are kept.
// With an empty parent nothing is drawn and the children are copies.
Children homologous_crossover(const Genome& a, const Genome& b, Rng& rng);

// Non-homologous: a's segment is two distinct cut points of a (empty if a is empty);
// b's segment length is drawn uniformly from the lengths that keep both children within
// 1..max_length (never redrawn, never truncated), then its start uniformly; the segments
// are swapped. If no length fits (e.g. the parents hold fewer than 2 instructions in
// total) the children are copies.
Children nonhomologous_crossover(const Genome& a, const Genome& b, Rng& rng, int max_length);

// Homologous with probability homologous_ratio (one bernoulli draw), else non-homologous.
Children crossover(const Genome& a, const Genome& b, Rng& rng, const EvolutionConfig& config);

// One random instruction, one of its 4 genes re-drawn uniformly over its whole range
// (the same value may come back). Draws instruction, gene, value; an empty genome is
// returned unchanged with no draws. Sources are drawn from 0..source_registers-1.
Genome mutate(const Genome& genome, Rng& rng, int source_registers = kRegisterCount);

// The breeding of two tournament winners: crossover with probability crossover_rate
// (else copies), then each child mutated with probability mutation_rate. Draw order:
// crossover bernoulli, crossover, child 1 bernoulli, its mutation, child 2 bernoulli,
// its mutation.
Children breed(const Genome& a, const Genome& b, Rng& rng, const EvolutionConfig& config);

}  // namespace regait::evolution
