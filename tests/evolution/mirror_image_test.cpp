// evolution/mirror_image.hpp on the controller alone: from a symmetric pose, the image's
// internal state is at every transition the genome's with left and right exchanged.
// (On the simulated robot, tests/sim/mirror_walk_test.cpp.)
#include "evolution/mirror_image.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <utility>

#include "evolution/config.hpp"
#include "evolution/rng.hpp"
#include "evolution/variation.hpp"

namespace regait::evolution {
namespace {

// elvina's joints: 0..4 the left leg (hip roll, hip pitch, knee, ankle pitch, ankle roll),
// 5..9 the right, 10 and 11 the shoulders; the ankles coupled for flat feet.
JointLayout legs() {
  JointLayout layout = JointLayout::identity();
  for (const auto& [l, r] : {std::pair{0, 5}, {1, 6}, {2, 7}, {3, 8}, {4, 9}, {10, 11}}) {
    layout.partner[l] = static_cast<std::uint8_t>(r);
    layout.partner[r] = static_cast<std::uint8_t>(l);
    layout.primary[r] = false;
  }
  for (const int side : {0, 5}) {
    layout.above[side + 3] = {static_cast<std::uint8_t>(side + 1), static_cast<std::uint8_t>(side + 2)};
    layout.couplings[side + 3] = 2;
    layout.above[side + 4] = {static_cast<std::uint8_t>(side), 0};
    layout.couplings[side + 4] = 1;
  }
  return layout;
}

constexpr JointUnits kStart{128, 112, 96, 112, 128, 128, 112, 96, 112, 128, 128, 128};  // symmetric

// Runs both for `ticks` and compares their internal states, mirrored, at every tick (the
// image's -sin p is not bit for bit the genome's sin(p + pi): within 1e-6 units).
void expect_mirrored(const Genome& genome, const Genome& image, const JointLayout& layout, int ticks) {
  const VrmSettings settings;  // regait's: mirror, flat feet, a clock of 8 transitions
  VrmController a(std::make_shared<const Program>(genome), settings, layout);
  VrmController b(std::make_shared<const Program>(image), settings, layout);
  a.reset(kStart);
  b.reset(kStart);
  ServoTargets ta{}, tb{};
  for (int t = 0; t < ticks; ++t) {
    a.step(kStart, ta);
    b.step(kStart, tb);
    for (int j = 0; j < kJointCount; ++j)
      ASSERT_NEAR(b.state()[j], a.state()[layout.partner[j]], 1e-6) << "tick " << t << ", joint " << j;
  }
}

Instruction op(int src1, int src2, Op o, int dst) {
  return {static_cast<std::uint8_t>(src1), static_cast<std::uint8_t>(src2), static_cast<std::uint8_t>(o),
          static_cast<std::uint8_t>(dst)};
}

TEST(MirrorImage, RandomProgramsComputeTheirMirrorImage) {
  Rng rng(7);
  const EvolutionConfig config;
  const JointLayout layout = legs();
  int checked = 0, clocked = 0;
  for (int n = 0; n < 200; ++n) {
    const Genome g = random_genome(rng, config);
    const auto image = mirror_image(g, layout);
    if (!image) continue;
    ++checked;
    clocked += image->size() > g.size();
    expect_mirrored(g, *image, layout, 24 * 8 * 2);  // two clock cycles (chaotic programs grow the rounding)
    if (HasFatalFailure()) return;
    EXPECT_EQ(mirror_image(*image, layout), g);  // the image's image: the genome itself
  }
  EXPECT_GE(checked, 150);  // a free register is nearly always there
  EXPECT_GE(clocked, 100);
}

TEST(MirrorImage, BothClocksInOneInstructionGetTwoRegisters) {
  // r12 (left hip roll) = r24 * r25; r17 (right hip roll, ignored) = sin(r25)
  const Genome g({op(kClockSinRegister, kClockCosRegister, Op::mul, 12), op(kClockCosRegister, 0, Op::sine, 17),
                  op(12, 2, Op::add, 14)});
  const auto image = mirror_image(g, legs());
  ASSERT_TRUE(image);
  EXPECT_EQ(image->size(), 3u + 6u);  // two per clock read
  expect_mirrored(g, *image, legs(), 24 * 16);
}

TEST(MirrorImage, AProgramWithoutTheClockIsItsOwnImage) {
  const Genome g({op(0, 1, Op::add, 12), op(12, 2, Op::mul, 17)});
  const auto image = mirror_image(g, legs());
  ASSERT_TRUE(image);
  EXPECT_EQ(*image, g);
}

TEST(MirrorImage, NoImageWhereEveryRegisterIsStillNeeded) {
  // At the clock read every work register holds a value read later: none can be a temporary.
  std::vector<Instruction> code = {op(kClockSinRegister, 12, Op::add, 12)};
  for (int w = 13; w <= kLastWorkRegister; ++w) code.push_back(op(w, 12, Op::add, 12));
  EXPECT_FALSE(mirror_image(Genome(code), legs()));
  // ... and one that is written before it is read again frees its register
  code.insert(code.begin() + 1, op(0, 1, Op::add, 23));
  const auto image = mirror_image(Genome(code), legs());
  ASSERT_TRUE(image);
  expect_mirrored(Genome(code), *image, legs(), 24 * 8);
}

}  // namespace
}  // namespace regait::evolution
