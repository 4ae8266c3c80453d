// Evaluations on the real model: the empty genome stands, the hand-made gait walks,
// and none of the known fitness exploits beats an honest slow walk.
#include "sim/evaluation.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using testing::elvina;
using testing::run_gait;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The shipped gait's sway and lift without its swing: real steps, no progress.
constexpr const char* kSteppingInPlace =
    "40: 112 112 96 112 144 144 112 96 112 112 128 128\n"
    "20: 112 98 124 98 144 144 112 96 112 112 128 128\n"
    "40: 112 98 124 98 144 144 112 96 112 112 128 128\n"
    "20: 112 112 96 112 144 144 112 96 112 112 128 128\n"
    "40: 144 112 96 112 112 112 112 96 112 144 128 128\n"
    "20: 144 112 96 112 112 112 98 124 98 144 128 128\n"
    "40: 144 112 96 112 112 112 98 124 98 144 128 128\n"
    "20: 144 112 96 112 112 112 112 96 112 144 128 128\n";

TEST(Evaluation, JointLayoutPairsTheLeftAndRightJointsByName) {
  const evolution::JointLayout layout = joint_layout(*elvina());
  const auto& joints = elvina()->joints;
  int pairs = 0;
  for (int j = 0; j < evolution::kJointCount; ++j) {
    const std::string& name = joints[j].name;
    const std::string& partner = joints[layout.partner[j]].name;
    ASSERT_EQ(name.substr(0, name.size() - 2), partner.substr(0, partner.size() - 2)) << name;
    EXPECT_NE(name, partner);
    EXPECT_EQ(layout.primary[j], name.back() == 'l') << name;
    pairs += layout.primary[j];
  }
  EXPECT_EQ(pairs, 6);
  // flat feet: each ankle against the joints above it on its side
  for (const std::string side : {"_l", "_r"}) {
    const auto index = [&](const std::string& name) {
      for (int j = 0; j < evolution::kJointCount; ++j)
        if (joints[j].name == name) return j;
      return -1;
    };
    const int pitch = index("ankle_pitch" + side), roll = index("ankle_roll" + side);
    ASSERT_EQ(layout.couplings[pitch], 2);
    EXPECT_EQ(layout.above[pitch][0], index("hip_pitch" + side));
    EXPECT_EQ(layout.above[pitch][1], index("knee" + side));
    ASSERT_EQ(layout.couplings[roll], 1);
    EXPECT_EQ(layout.above[roll][0], index("hip_roll" + side));
  }
}

TEST(Evaluation, EmptyGenomeHoldsTheStartPoseForTheWholeEvaluation) {
  const SimEvaluator evaluator(elvina(), EvaluationConfig{});
  const evolution::Outcome o = evaluator.evaluate(evolution::Genome{});
  EXPECT_FALSE(o.fell);
  EXPECT_EQ(o.survived_ticks, 2500);
  EXPECT_LT(std::abs(o.distance_m), 0.005);
  EXPECT_EQ(o.steps, 0);
}

// The paper's §2 baseline: the shipped static gait walks forward with real steps.
TEST(Evaluation, ShippedStaticGaitWalksHalfAMetreInTwentySecondsAndStandsForSixty) {
  const std::string gait = read_file(testing::shipped_gait());
  const EvaluationResult twenty = run_gait(gait, 2500);
  EXPECT_FALSE(twenty.outcome.fell);
  EXPECT_GE(twenty.outcome.distance_m, 0.5);
  EXPECT_GE(twenty.outcome.steps, 10);
  EXPECT_GE(twenty.measurements.forward_steps, twenty.outcome.steps * 3 / 4);
  EXPECT_LT(twenty.outcome.slip_m, twenty.outcome.distance_m / 2);
  EXPECT_LT(twenty.outcome.lateral_m, twenty.outcome.distance_m / 4);
  const EvaluationResult sixty = run_gait(gait, 7500);
  EXPECT_FALSE(sixty.outcome.fell);
  EXPECT_GT(sixty.outcome.distance_m, 1.5);
}

// models/gaits/elvina-evolved.gait, what `regait evolve-gait --minutes 10` made of the
// hand-made table (docs/gait-evolution.md): the paper's ratio (1.62) or better in 20 s,
// and it keeps walking for 60 s.
TEST(Evaluation, TheShippedEvolvedGaitWalksFarther) {
  const EvaluationResult hand_made = run_gait(read_file(testing::shipped_gait()), 2500);
  const std::string evolved = read_file(std::string(REGAIT_SOURCE_DIR) + "/models/gaits/elvina-evolved.gait");
  const EvaluationResult twenty = run_gait(evolved, 2500);
  EXPECT_FALSE(twenty.outcome.fell);
  EXPECT_GE(twenty.outcome.distance_m, 1.6 * hand_made.outcome.distance_m);
  EXPECT_LT(twenty.outcome.slip_m, twenty.outcome.distance_m / 4);
  const EvaluationResult sixty = run_gait(evolved, 7500);
  EXPECT_FALSE(sixty.outcome.fell);
  EXPECT_GE(sixty.outcome.distance_m, 2.5 * twenty.outcome.distance_m) << "it walks away, not in a circle";
  EXPECT_LT(std::abs(sixty.outcome.heading_deg), 10.0);
}

TEST(Evaluation, SteppingInPlaceCountsStepsButNoForwardSteps) {
  // Stepping in place: real lift-offs and touch-downs, no forward progress.
  const EvaluationResult r = run_gait(kSteppingInPlace, 2500);
  EXPECT_FALSE(r.outcome.fell);
  EXPECT_GE(r.outcome.steps, 16);  // ~10 cycles of two steps in 20 s
  EXPECT_LE(r.measurements.forward_steps, 2);
  EXPECT_LT(std::abs(r.outcome.distance_m), 0.05);
}

TEST(Evaluation, NoStepInFourSecondsEndsTheEvaluationAsIfTheRobotStood) {
  // chatter that never lifts a foot: a non-stepper that neither falls nor rests
  const std::string chatter =
      "1: 128 116 96 108 128 128 108 96 116 128 128 128\n"
      "1: 128 108 96 116 128 128 116 96 108 128 128 128\n";
  const EvaluationResult stopped = run_gait(chatter, 2500);
  const EvaluationResult full = run_gait(chatter, 2500, elvina(), without_early_stops(EvaluationConfig{}));
  EXPECT_EQ(stopped.outcome.survived_ticks, 2500);
  EXPECT_EQ(stopped.outcome.steps, 0);
  EXPECT_FALSE(full.outcome.fell);
  // simulated for 500 of 2500 ticks: about a fifth of the servo work
  EXPECT_LT(stopped.outcome.energy_j, full.outcome.energy_j / 3);
}

// Each exploit of EVOLUTION-FACTS.md, simulated, scores below the honest slow walk.
class Exploit : public ::testing::TestWithParam<std::pair<const char*, const char*>> {};

TEST_P(Exploit, ScoresBelowTheHonestSlowWalk) {
  static const double honest = run_gait(read_file(testing::shipped_gait()), 2500).outcome.fitness;
  const EvaluationResult exploit = run_gait(GetParam().second, 2500);
  EXPECT_LT(exploit.outcome.fitness, honest - 0.3) << GetParam().first;
}

INSTANTIATE_TEST_SUITE_P(
    SimulatedExploits, Exploit,
    ::testing::Values(
        // kick one leg up fast: the torso pitches and the robot topples
        std::make_pair("kick_and_topple", "5: 128 15 96 209 128 128 112 96 112 128 128 128\n"),
        // stand still on the outer foot edges
        std::make_pair("foot_edges", "50: 128 112 96 112 108 128 112 96 112 108 128 128\n"),
        // flip two postures every tick (62.5 Hz chatter)
        std::make_pair("vibrating", "1: 128 116 96 108 128 128 108 96 116 128 128 128\n"
                                    "1: 128 108 96 116 128 128 116 96 108 128 128 128\n"),
        // swing the hips back and forth with flat feet, never lifting
        std::make_pair("skating", "30: 128 128 96 96 128 128 96 96 128 128 128 128\n"
                                  "30: 128 96 96 128 128 128 128 96 96 128 128 128\n"),
        // real steps, no progress
        std::make_pair("stepping_in_place", kSteppingInPlace)),
    [](const auto& info) { return std::string(info.param.first); });

}  // namespace
}  // namespace regait::sim
