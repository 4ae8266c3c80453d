// Fitness functions on known measurements: eq. 2 as printed, and the walk fitness
// against the exploits that cannot be staged on a simulator that does not slide.
#include "sim/fitness.hpp"

#include <gtest/gtest.h>

namespace regait::sim {
namespace {

TEST(PaperFitness, EquationTwoOnKnownHeightsAndDisplacements) {
  Measurements m;
  m.head_start_m = 0.28;
  m.head_stop_m = 0.28;
  m.foot_dy_left_m = -0.10;  // both feet 10 cm forward (-y)
  m.foot_dy_right_m = -0.10;
  EXPECT_DOUBLE_EQ(paper_fitness(m, 10), 0.20);
  m.head_stop_m = 0.14;  // fallen to half height: 10 * (1 - 2) = -10
  EXPECT_DOUBLE_EQ(paper_fitness(m, 10), -10 + 0.20);
  m.head_stop_m = 0.35;  // taller than at the start is rewarded: the printed exploit
  EXPECT_NEAR(paper_fitness(m, 10), 10 * (1 - 0.28 / 0.35) + 0.2, 1e-12);
  FitnessConfig c;
  c.kind = FitnessKind::paper;
  c.paper_w = 5;
  EXPECT_NEAR(fitness(m, c), 5 * (1 - 0.28 / 0.35) + 0.2, 1e-12);
}

Measurements honest_slow_walk() {
  Measurements m;
  m.head_start_m = m.head_stop_m = 0.28;
  m.torso_forward_m = 0.5;
  m.foot_dy_left_m = m.foot_dy_right_m = -0.5;
  m.steps = 20;
  m.forward_steps = 20;
  m.slip_m = 0.05;
  m.lateral_m = 0.05;
  m.feet_lateral_m = 0.05;
  m.heading_rad = 0.05;
  return m;
}

TEST(WalkFitness, HonestSlowWalkScoresItsDistanceLessItsFaults) {
  const FitnessConfig c;
  EXPECT_NEAR(walk_fitness(honest_slow_walk(), c),
              0.5 + 20 * (c.step_bonus_m + c.forward_step_bonus_m) - c.slip_weight * 0.05 - c.lateral_weight * 0.05 - c.heading_weight * 0.05,
              1e-12);
}

TEST(WalkFitness, SlidingStatueEarnsNothingForDistanceWithoutSteps) {
  Measurements m = honest_slow_walk();
  m.steps = m.forward_steps = 0;
  m.slip_m = 0.5;  // the whole distance was slid
  EXPECT_LT(walk_fitness(m, {}), 0.0);
}

TEST(WalkFitness, SkatingFarWithFewStepsIsCappedByTheStepLength) {
  Measurements m = honest_slow_walk();
  m.torso_forward_m = 1.5;
  m.foot_dy_left_m = m.foot_dy_right_m = -1.5;
  m.steps = m.forward_steps = 4;
  m.slip_m = 1.2;
  EXPECT_LT(walk_fitness(m, {}), walk_fitness(honest_slow_walk(), {}));
}

TEST(WalkFitness, CirclingShuffleLosesToHeadingAndLateralDrift) {
  // EVOLUTION-FACTS.md's second try: 1.58 m on a ~1 m circle, 1.2 m slip, 140 steps.
  Measurements m = honest_slow_walk();
  m.torso_forward_m = 1.58;
  m.foot_dy_left_m = m.foot_dy_right_m = -1.58;
  m.steps = m.forward_steps = 140;
  m.slip_m = 1.2;
  m.lateral_m = m.feet_lateral_m = 1.44;
  m.heading_rad = 3.0;
  EXPECT_LT(walk_fitness(m, {}), walk_fitness(honest_slow_walk(), {}));
}

TEST(WalkFitness, LeaningTheTorsoForwardOrKickingAFootAheadAloneEarnNothing) {
  Measurements in_place = honest_slow_walk();  // same steps and faults, no progress
  in_place.torso_forward_m = 0;
  in_place.foot_dy_left_m = in_place.foot_dy_right_m = 0;
  Measurements lean = in_place;
  lean.torso_forward_m = 0.5;  // the torso got 0.5 m ahead, the feet stayed
  EXPECT_DOUBLE_EQ(walk_fitness(lean, {}), walk_fitness(in_place, {}));
  Measurements kick = in_place;
  kick.foot_dy_left_m = kick.foot_dy_right_m = -0.5;  // the feet got ahead, the torso stayed
  EXPECT_DOUBLE_EQ(walk_fitness(kick, {}), walk_fitness(in_place, {}));
}

TEST(WalkFitness, FallingCostsAtLeastHalfThePenaltyAndMoreWhenEarly) {
  Measurements m = honest_slow_walk();
  const FitnessConfig c;
  const double upright = walk_fitness(m, c);
  m.fell = true;
  m.survived_fraction = 1.0;
  EXPECT_NEAR(walk_fitness(m, c), upright - c.fall_penalty / 2, 1e-12);
  m.survived_fraction = 0.0;
  EXPECT_NEAR(walk_fitness(m, c), upright - c.fall_penalty, 1e-12);
}

TEST(FitnessKind, NamesRoundTripAndUnknownNamesAreRefused) {
  EXPECT_EQ(fitness_kind_from_string(to_string(FitnessKind::paper)), FitnessKind::paper);
  EXPECT_EQ(fitness_kind_from_string(to_string(FitnessKind::walk)), FitnessKind::walk);
  EXPECT_THROW(fitness_kind_from_string("distance"), std::invalid_argument);
}

}  // namespace
}  // namespace regait::sim
