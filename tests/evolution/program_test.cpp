#include "evolution/program.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "allocation_counter.hpp"
#include "evolution/config.hpp"
#include "evolution/rng.hpp"
#include "evolution/variation.hpp"
#include "paper_example.hpp"

namespace regait::evolution {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Registers with r_i = i + 1 (so no register holds 0).
Registers counting_registers() {
  Registers regs{};
  for (int i = 0; i < kRegisterCount; ++i) regs[i] = i + 1.0;
  return regs;
}

// r12 after running the one instruction (a, b, op, 12) with r0 = x, r1 = y.
double run_one(std::uint8_t op, double x, double y) {
  Registers regs = counting_registers();
  regs[0] = x;
  regs[1] = y;
  Program(Genome({{0, 1, op, 12}})).run(regs);
  return regs[12];
}

TEST(Program, Arithmetic) {
  EXPECT_EQ(run_one(1, 2.5, 4.0), 6.5);
  EXPECT_EQ(run_one(2, 2.5, 4.0), -1.5);
  EXPECT_EQ(run_one(3, 2.5, 4.0), 10.0);
  EXPECT_EQ(run_one(4, 2.5, 4.0), 0.625);
  EXPECT_EQ(run_one(5, 2.5, 4.0), std::sin(2.5));
}

TEST(Program, DivisionIsProtected) {
  EXPECT_EQ(run_one(4, 7.0, 0.0), 1.0);
  EXPECT_EQ(run_one(4, 7.0, -0.0), 1.0);
  EXPECT_EQ(run_one(4, 7.0, 9.9e-10), 1.0);
  EXPECT_EQ(run_one(4, 7.0, -9.9e-10), 1.0);
  EXPECT_EQ(run_one(4, 1.0, 1e-9), 1.0 / 1e-9);  // |b| = 1e-9 is not below the bound
  EXPECT_EQ(run_one(4, 0.0, 0.0), 1.0);
}

TEST(Program, SineIgnoresSecondSource) {
  for (double y : {-5.0, 0.0, 3.0, 1e300}) EXPECT_EQ(run_one(5, 0.5, y), std::sin(0.5));
  EXPECT_EQ(run_one(5, 0.0, 9.0), 0.0);
}

TEST(Program, NonFiniteResultsBecomeZero) {
  EXPECT_EQ(run_one(3, 1e200, 1e200), 0.0);          // inf
  EXPECT_EQ(run_one(3, -1e200, 1e200), 0.0);         // -inf
  EXPECT_EQ(run_one(1, 1.7e308, 1.7e308), 0.0);      // overflow to inf
  EXPECT_EQ(run_one(4, 1.7e308, 0.5), 0.0);          // overflow to inf
  EXPECT_EQ(run_one(2, kInfinity, kInfinity), 0.0);  // NaN
  EXPECT_EQ(run_one(5, kInfinity, 0.0), 0.0);        // sin(inf) is NaN
  EXPECT_EQ(run_one(1, std::nan(""), 1.0), 0.0);
}

TEST(Program, InstructionsRunInOrderOnTheWorkRegisters) {
  // r12 = r0 * r1; r13 = r12 + r12; r12 = r13 - r0
  Registers regs = counting_registers();
  Program(Genome({{0, 1, 3, 12}, {12, 12, 1, 13}, {13, 0, 2, 12}})).run(regs);
  EXPECT_EQ(regs[13], 4.0);  // (1 * 2) * 2
  EXPECT_EQ(regs[12], 3.0);  // 4 - 1
}

TEST(Program, EmptyProgramChangesNothing) {
  Registers regs = counting_registers();
  Program().run(regs);
  Program(Genome{}).run(regs);
  EXPECT_EQ(regs, counting_registers());
}

TEST(Program, IoRegistersAreWriteProtected) {
  Rng rng(7);
  EvolutionConfig config;
  config.initial_length_mean = 100.0;
  for (int trial = 0; trial < 200; ++trial) {
    Registers regs = counting_registers();
    Program(random_genome(rng, config)).run(regs);
    for (int i = 0; i < kIoRegisterCount; ++i) EXPECT_EQ(regs[i], i + 1.0);
    for (int i = kFirstWorkRegister; i < kRegisterCount; ++i) EXPECT_TRUE(std::isfinite(regs[i]));
  }
}

TEST(Program, PaperExampleMatchesAHandComputation) {
  Registers regs = counting_registers();  // r_i = i + 1 in and out of the work registers
  Program(parse_genome(testing::kPaperGenomeText)).run(regs);
  // the last writes of r13, r14 and r20 (instructions 15, 17, 16), from r_i = i + 1:
  // r19 = sin(r13) with r13 untouched (14); r13 = r8 - r19; r14 = r13 + r6; r20 = r20 * r5
  const double r19 = std::sin(14.0);
  EXPECT_EQ(regs[19], r19);
  EXPECT_EQ(regs[13], 9.0 - r19);
  EXPECT_EQ(regs[14], (9.0 - r19) + 7.0);
  EXPECT_EQ(regs[20], 21.0 * 6.0);
  EXPECT_EQ(regs[12], std::sin(2.0));  // instruction 6, last write of r12
}

TEST(Program, RunDoesNotAllocate) {
  Rng rng(11);
  EvolutionConfig config;
  config.initial_length_mean = 256.0;
  const Program program(random_genome(rng, config));
  Registers regs = counting_registers();
  const long before = testing::allocation_count.load();
  for (int i = 0; i < 1000; ++i) program.run(regs);
  EXPECT_EQ(testing::allocation_count.load(), before);
}

}  // namespace
}  // namespace regait::evolution
