// The recovery's deployment rules with stub outcomes: no simulation, no child process.
#include "daemon/recovery_policy.hpp"

#include <gtest/gtest.h>

namespace {

using regait::daemon::compare_on_damaged_body;
using regait::daemon::judge_trial;
using regait::daemon::RecoveryPolicyConfig;
using regait::daemon::should_deploy;
using regait::daemon::TrialMeasurement;
using regait::daemon::TrialVerdict;
using regait::evolution::Outcome;

Outcome outcome(double distance_m, bool fell = false, double fitness = 0.0, double slip_m = 0.0) {
  Outcome o;
  o.distance_m = distance_m;
  o.fell = fell;
  o.fitness = fitness;
  o.slip_m = slip_m;
  o.survived_ticks = fell ? 1000 : 2500;
  return o;
}

const RecoveryPolicyConfig kConfig;

// The case that failed in make run: the lame walker (0.53 m, slipping: fitness -2.9) was
// replaced by an archived genome that fell (fitness -0.94), then by standers (-0.004 m).
TEST(RecoveryPolicy, NeverSwapsAWalkerForAFallerOrAStanderWhateverTheirFitness) {
  const Outcome lame_walker = outcome(0.532, false, -2.894, 1.4);
  EXPECT_FALSE(should_deploy(outcome(-0.189, true, -0.937), lame_walker, true, kConfig)) << "a faller";
  EXPECT_FALSE(should_deploy(outcome(-0.004, false, 0.1), lame_walker, true, kConfig)) << "a stander";
  EXPECT_FALSE(should_deploy(outcome(0.15, false, 0.3), lame_walker, false, kConfig)) << "steps in place";
  EXPECT_TRUE(should_deploy(outcome(0.60, false, -3.5, 2.0), lame_walker, false, kConfig))
      << "a farther walker, even with more slip";
}

TEST(RecoveryPolicy, StayingUpComesBeforeDistance) {
  // the running genome falls on the damaged body; one that stays up is better even if
  // it walks less (the robot that falls is stood up and starts again: no walk at all)
  EXPECT_TRUE(should_deploy(outcome(0.05), outcome(0.4, true), true, kConfig));
  EXPECT_FALSE(should_deploy(outcome(0.9, true), outcome(0.05), true, kConfig));
  EXPECT_LT(compare_on_damaged_body(outcome(0.9, true), outcome(0.0), kConfig, 0), 0);
  Outcome diverged = outcome(1.0);
  diverged.diverged = true;
  EXPECT_FALSE(should_deploy(diverged, outcome(0.3), true, kConfig)) << "a diverged evaluation is a failed one";
}

TEST(RecoveryPolicy, TheEvolutionsImprovementsNeedTheMarginInstantOnesDoNot) {
  const Outcome running = outcome(0.50);
  EXPECT_FALSE(should_deploy(outcome(0.51), running, false, kConfig));
  EXPECT_TRUE(should_deploy(outcome(0.53), running, false, kConfig));
  EXPECT_TRUE(should_deploy(outcome(0.51), running, true, kConfig));
  EXPECT_FALSE(should_deploy(outcome(0.50), running, true, kConfig)) << "equal: keep what runs";
}

TEST(RecoveryPolicy, AmongStandersAndAmongFallersTheFartherWins) {
  EXPECT_TRUE(should_deploy(outcome(0.15), outcome(0.02), true, kConfig));
  EXPECT_TRUE(should_deploy(outcome(0.30, true), outcome(0.10, true), true, kConfig));
}

// hip_pitch_r:weak@0.3 diagnosed as a weaker servo: on the diagnosed body the walker
// falls after 0.3 m, on the robot it walks on. The robot's record outranks the prediction.
TEST(RecoveryPolicy, TheRobotsRecordOutranksThePredictionForTheRunningGenome) {
  const Outcome predicted = outcome(0.3, true);
  const Outcome stander = outcome(0.02);
  regait::daemon::RobotRecord record{.robot_s = 5, .falls = 0, .measured_m = std::nullopt};
  EXPECT_TRUE(should_deploy(stander, regait::daemon::as_observed(predicted, record, kConfig), true, kConfig))
      << "too early to know: the prediction decides";
  record.robot_s = 20;
  EXPECT_FALSE(should_deploy(stander, regait::daemon::as_observed(predicted, record, kConfig), true, kConfig))
      << "20 s up and walking";
  record.measured_m = 0.8;  // 0.8 m in 20 s on the robot
  EXPECT_NEAR(regait::daemon::as_observed(predicted, record, kConfig).distance_m, 0.8, 1e-12);
  EXPECT_FALSE(should_deploy(outcome(0.6), regait::daemon::as_observed(predicted, record, kConfig), false, kConfig));
  EXPECT_TRUE(should_deploy(outcome(0.9), regait::daemon::as_observed(predicted, record, kConfig), false, kConfig));
  record.falls = 2;  // it falls on the robot: a stander that stays up is better
  EXPECT_TRUE(should_deploy(stander, regait::daemon::as_observed(predicted, record, kConfig), true, kConfig));
}

// knee_r:locked in the bench: the repertoire's walker had run 5 s when a false weak hip
// made a new diagnosis, on which it was predicted to fall; the child's stander replaced
// it. A walker the robot has seen walking upright for walking_seen_s is not replaced by a
// stander or a faller, whatever the prediction; a farther walker still may.
TEST(RecoveryPolicy, AFewSecondsWalkingUprightOnTheRobotAlreadyCount) {
  const Outcome predicted = outcome(0.4, true);
  const Outcome stander = outcome(0.02);
  regait::daemon::RobotRecord record{.robot_s = 3, .falls = 0, .measured_m = 0.15};
  EXPECT_TRUE(should_deploy(stander, regait::daemon::as_observed(predicted, record, kConfig), true, kConfig))
      << "3 s: too early";
  record.robot_s = 5;  // 0.15 m in 5 s: 0.6 m in 20 s
  const Outcome seen = regait::daemon::as_observed(predicted, record, kConfig);
  EXPECT_FALSE(seen.fell);
  EXPECT_NEAR(seen.distance_m, 0.6, 1e-12) << "the farther of predicted and measured";
  EXPECT_FALSE(should_deploy(stander, seen, true, kConfig));
  EXPECT_FALSE(should_deploy(outcome(0.9, true), seen, true, kConfig)) << "a faller";
  EXPECT_TRUE(should_deploy(outcome(0.9), seen, false, kConfig)) << "a farther walker";
  record.measured_m = 0.02;  // stepping in place: the prediction stands
  EXPECT_TRUE(regait::daemon::as_observed(predicted, record, kConfig).fell);
  record.measured_m = 0.15;
  record.falls = 1;  // a fall in a short record: the prediction stands, too
  EXPECT_TRUE(regait::daemon::as_observed(predicted, record, kConfig).fell);
  record = {.robot_s = 5, .falls = 0, .measured_m = 0.05};  // walking, less than predicted
  EXPECT_NEAR(regait::daemon::as_observed(outcome(0.8), record, kConfig).distance_m, 0.8, 1e-12);
}

TrialMeasurement trial(double robot_s, double measured_m, double predicted_m, double previous_rate) {
  TrialMeasurement m;
  m.robot_s = robot_s;
  m.measured_m = measured_m;
  m.predicted_m = predicted_m;
  m.previous_rate_m_s = previous_rate;
  m.previous_known = true;
  return m;
}

TEST(RecoveryPolicy, ASwapTheRobotWalksWorseThanPredictedAndThanBeforeIsReverted) {
  // predicted 0.9 m in 20 s: 0.54 m in 12 s; the robot did 0.06 m; before, 0.02 m/s
  EXPECT_EQ(judge_trial(trial(12, 0.06, 0.9, 0.02), kConfig), TrialVerdict::revert);
  // short of the prediction, but better than what ran before: kept
  EXPECT_EQ(judge_trial(trial(12, 0.2, 0.9, 0.01), kConfig), TrialVerdict::keep);
  // as predicted: kept
  EXPECT_EQ(judge_trial(trial(12, 0.5, 0.9, 0.04), kConfig), TrialVerdict::keep);
  // too early to tell
  EXPECT_EQ(judge_trial(trial(5, 0.0, 0.9, 0.04), kConfig), TrialVerdict::undecided);
}

TEST(RecoveryPolicy, AFallWhereTheReplacedGenomeStoodUpIsRevertedAtOnce) {
  TrialMeasurement m = trial(3, 0.1, 0.9, 0.02);
  m.fell = true;
  EXPECT_EQ(judge_trial(m, kConfig), TrialVerdict::revert);
  m.previous_fell = true;  // it fell before too: judged on progress once the trial is long enough
  EXPECT_EQ(judge_trial(m, kConfig), TrialVerdict::undecided);
  m.robot_s = 12;
  m.measured_m = 0.5;
  EXPECT_EQ(judge_trial(m, kConfig), TrialVerdict::keep);
}

TEST(RecoveryPolicy, WithNothingMeasuredBeforeAShortfallIsKept) {
  TrialMeasurement m = trial(12, 0.0, 0.9, 0.0);
  m.previous_known = false;
  EXPECT_EQ(judge_trial(m, kConfig), TrialVerdict::keep);
}

}  // namespace
