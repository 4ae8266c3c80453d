// SimState: the start pose, standing, the drift test (no sliding statues), limp servos,
// blow-ups, determinism across threads.
#include "sim/sim_state.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using testing::elvina;

TEST(SimState, StartPoseReadsBackTheModelsStartUnits) {
  SimState state(elvina());
  const JointUnits measured = state.measured_units();
  for (int j = 0; j < kJointCount; ++j)
    EXPECT_NEAR(measured[j], elvina()->joints[j].start_units, 1e-6) << elvina()->joints[j].name;
  // Feet rest on the ground; the head is the top of a ~28 cm robot.
  EXPECT_NEAR(state.body_lowest_z(state.foot_body(0)), 0.0, 1e-9);
  EXPECT_GT(state.head_position().z(), 0.26);
  EXPECT_LT(state.head_position().z(), 0.30);
}

TEST(SimState, ServoTracksATargetWithinItsSpeedLimit) {
  SimState state(elvina());
  ServoTargets targets{};
  for (int j = 0; j < kJointCount; ++j) targets[j] = static_cast<std::uint8_t>(elvina()->joints[j].start_units);
  const int shoulder = elvina()->joint_index("shoulder_l");
  targets[shoulder] = 200;  // +72 units = 0.89 rad
  const double goal = elvina()->joints[shoulder].angle_of(200);
  state.step(targets);
  const double max_speed = elvina()->joints[shoulder].servo.max_speed;
  EXPECT_LE(std::abs(state.joint_velocity(shoulder)), max_speed * 1.01);
  for (int t = 0; t < 125; ++t) state.step(targets);
  EXPECT_NEAR(state.joint_angle(shoulder), goal, 0.02);
}

// Holds a constant posture for `ticks` and returns how far the torso moved (m).
double torso_travel(const ServoTargets& targets, int ticks) {
  SimState state(elvina());
  for (int t = 0; t < 125; ++t) state.step(targets);  // settle into the posture first
  const Eigen::Vector3d settled = state.body_position(elvina()->torso_body);
  for (int t = 0; t < ticks; ++t) state.step(targets);
  EXPECT_FALSE(state.diverged());
  EXPECT_GT(state.head_position().z(), 0.2) << "the posture should stand, not fall";
  return (state.body_position(elvina()->torso_body) - settled).head<2>().norm();
}

ServoTargets posture(std::initializer_list<std::pair<const char*, int>> changes) {
  ServoTargets t{};
  for (int j = 0; j < kJointCount; ++j) t[j] = static_cast<std::uint8_t>(elvina()->joints[j].start_units);
  for (const auto& [name, units] : changes) t[elvina()->joint_index(name)] = static_cast<std::uint8_t>(units);
  return t;
}

// No sliding statues: constant commands must not translate the robot (EVOLUTION-FACTS.md).
TEST(SimState, ConstantPosturesDoNotDriftOverSixtySeconds) {
  constexpr int kSixtySeconds = 7500;
  const ServoTargets postures[] = {
      posture({}),  // the start pose
      // splayed stance: both hip rolls out against their limits, ankles back to flat
      posture({{"hip_roll_l", 80}, {"ankle_roll_l", 176}, {"hip_roll_r", 80}, {"ankle_roll_r", 176}}),
      // deep crouch, soles flat: ankle = -(hip + knee)
      posture({{"hip_pitch_l", 87}, {"knee_l", 145}, {"ankle_pitch_l", 87},
               {"hip_pitch_r", 87}, {"knee_r", 145}, {"ankle_pitch_r", 87}}),
      // asymmetric: one leg forward, arms out of balance, sway to one side
      posture({{"hip_pitch_l", 100}, {"ankle_pitch_l", 124}, {"hip_roll_l", 140}, {"ankle_roll_l", 116},
               {"hip_roll_r", 116}, {"ankle_roll_r", 140}, {"shoulder_l", 255}, {"shoulder_r", 0}}),
  };
  for (const ServoTargets& p : postures) EXPECT_LT(torso_travel(p, kSixtySeconds), 0.01);
}

TEST(SimState, AllServosLimpFallsAndEndsTheEvaluationEarly) {
  auto limp = std::make_shared<models::RobotModel>(*elvina());
  for (auto& j : limp->joints) j.servo.stall_torque = 0;
  EvaluationConfig config;
  evolution::VrmController hold(std::make_shared<const evolution::Program>(), config.controller);
  const EvaluationResult r = run_evaluation(limp, hold, config);
  EXPECT_TRUE(r.outcome.fell);
  EXPECT_LT(r.outcome.survived_ticks, 500);
}

TEST(SimState, BlowUpIsCaughtAndScoredAsAFailedEvaluation) {
  auto wild = std::make_shared<models::RobotModel>(*elvina());
  wild->world.gravity = -1e9;  // no real robot survives this; the solver must not either
  EvaluationConfig config;
  evolution::VrmController hold(std::make_shared<const evolution::Program>(), config.controller);
  const EvaluationResult r = run_evaluation(wild, hold, config);
  EXPECT_TRUE(r.outcome.diverged);
  EXPECT_EQ(r.outcome.fitness, kFailedFitness);
}

TEST(SimEvaluator, SameGenomeGivesBitIdenticalOutcomesInAnyThread) {
  const SimEvaluator evaluator(elvina(), EvaluationConfig{});
  const evolution::Genome genome = evolution::parse_genome("1, 6, 5, 12,\n13, 2, 1, 13,\n12, 0, 2, 14,\n");
  const evolution::Outcome first = evaluator.evaluate(genome);
  evolution::Outcome a, b;
  std::thread ta([&] { a = evaluator.evaluate(genome); });
  std::thread tb([&] { b = evaluator.evaluate(genome); });
  ta.join();
  tb.join();
  EXPECT_EQ(first, a);
  EXPECT_EQ(first, b);
}

}  // namespace
}  // namespace regait::sim
