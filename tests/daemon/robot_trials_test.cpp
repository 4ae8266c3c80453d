// Trials on the robot (daemon/robot_trials.hpp) on a real SimHal: a walk measured by the
// robot's own odometry against the simulator's ground truth; a fall ends the walk and the
// robot is stood up before the next; hot servos make the next trial wait as long as the
// thermal model says, and servos that heat while the robot stands rest with the torque off
// and then give the rest up.
#include "daemon/robot_trials.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "evolution/gait_strategy.hpp"
#include "sim/evaluation.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon_test::elvina;

evolution::GaitTable static_gait() {
  return evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait");
}

// A table that throws the robot over: from the stand pose, both ankles pitched far
// (the robot tips forward within half a second).
evolution::GaitTable toppling_gait() {
  evolution::GaitTable table;
  evolution::JointUnits pose = sim::start_pose(*elvina());
  for (int j = 0; j < evolution::kJointCount; ++j) {
    if (elvina()->joints[j].name.rfind("ankle_pitch", 0) == 0) pose[j] = 60;
  }
  table.postures.push_back({pose, 12});
  table.postures.push_back({sim::start_pose(*elvina()), 200});
  return table;
}

// The SimHal of the shipped model behind a HardwareComponent, and the trials on it.
struct Bench {
  explicit Bench(daemon::TrialConfig config = fast())
      : sim(new hal::SimHal(elvina())), hardware(std::unique_ptr<hal::Backend>(sim)),
        trials(hardware, elvina(), config, sim) {}
  static daemon::TrialConfig fast() {
    daemon::TrialConfig c;
    c.time_scale = 0;
    return c;
  }
  hal::SimHal* sim;  // owned by hardware
  hal::HardwareComponent hardware;
  daemon::RobotTrials trials;
};

TEST(RobotTrials, AWalkIsMeasuredByTheRobotItselfWithinAFifthOfTheTruth) {
  Bench bench;
  evolution::GaitController gait(static_gait());
  const daemon::TrialReport r = bench.trials.run(gait);
  ASSERT_TRUE(r.truth_forward_m.has_value());
  std::cout << "odometry " << r.outcome.distance_m << " m, truth " << *r.truth_forward_m << " m, hottest "
            << r.hottest_start_c << " -> " << r.hottest_end_c << " C, steps " << r.outcome.steps << "\n";
  EXPECT_FALSE(r.outcome.fell);
  EXPECT_EQ(r.outcome.survived_ticks, 2500);
  EXPECT_GT(*r.truth_forward_m, 0.5);
  EXPECT_NEAR(r.outcome.distance_m, *r.truth_forward_m, 0.2 * *r.truth_forward_m);
  EXPECT_DOUBLE_EQ(r.outcome.fitness, r.outcome.distance_m);
  EXPECT_GT(r.outcome.steps, 10);
  EXPECT_EQ(r.trial, 1u);
}

TEST(RobotTrials, AFallEndsTheWalkAndTheRobotIsStoodUpBeforeTheNext) {
  Bench bench;
  evolution::GaitController topple(toppling_gait());
  const daemon::TrialReport fall = bench.trials.run(topple);
  std::cout << "fell " << fall.outcome.fell << " after " << fall.outcome.survived_ticks << " ticks, stood up "
            << fall.stood_up << ", SimHal falls " << bench.sim->truth().falls << ", stand-ups "
            << bench.sim->truth().stand_ups << "\n";
  EXPECT_TRUE(fall.outcome.fell);
  EXPECT_LT(fall.outcome.survived_ticks, 2500) << "the fall ends the walk";
  EXPECT_TRUE(fall.stood_up);
  EXPECT_GE(bench.sim->truth().stand_ups, 1);
  EXPECT_DOUBLE_EQ(fall.outcome.fitness, fall.outcome.distance_m - bench.trials.config().fall_penalty_m);
  // the next trial starts with the robot on its feet: the static gait walks as it does fresh
  evolution::GaitController gait(static_gait());
  const daemon::TrialReport next = bench.trials.run(gait);
  EXPECT_FALSE(next.outcome.fell);
  EXPECT_FALSE(next.stood_up);
  EXPECT_EQ(next.trial, 2u);
  ASSERT_TRUE(next.truth_forward_m.has_value());
  EXPECT_GT(*next.truth_forward_m, 0.5);
}

TEST(RobotTrials, HotServosRestBeforeTheNextTrialAsLongAsTheThermalModelSays) {
  // a walk to warm the servos, then thresholds just under what it left them at
  double warm_c = 0;
  {
    Bench warm;
    evolution::GaitController gait(static_gait());
    warm_c = warm.trials.run(gait).hottest_end_c;
  }
  const double ambient = elvina()->world.ambient_c;
  std::cout << "after a 20-s walk the hottest servo reads " << warm_c << " C\n";
  ASSERT_GT(warm_c, ambient + 2) << "the walk did not heat the servos";
  daemon::TrialConfig config = Bench::fast();
  config.rest_above_c = ambient + 0.8 * (warm_c - ambient);
  config.rest_until_c = ambient + 0.7 * (warm_c - ambient);
  Bench bench(config);
  evolution::GaitController gait(static_gait());
  const daemon::TrialReport first = bench.trials.run(gait);
  EXPECT_EQ(first.rest_s, 0) << "cold servos do not rest";
  const daemon::TrialReport second = bench.trials.run(gait);
  std::cout << "rest " << second.rest_s << " s (the thermal model expected " << second.expected_rest_s
            << " s), hottest at the start " << second.hottest_start_c << " C\n";
  EXPECT_GT(second.rest_s, 1) << "the hot servos rested first";
  EXPECT_LE(second.hottest_start_c, *config.rest_until_c + 0.2) << "and the walk began cool";
  EXPECT_GT(second.rest_s, 0.5 * second.expected_rest_s);
  EXPECT_LT(second.rest_s, 2 * second.expected_rest_s);
  EXPECT_DOUBLE_EQ(bench.trials.rest_seconds(), second.rest_s);
}

TEST(RobotTrials, ServosThatHeatWhileTheRobotStandsRestWithTheTorqueOffAndTheTrialsGoOn) {
  // the perturbed robot with servos whose position drifts with heat (0.05 units/°C; the
  // paper's drifted): after the evolved gait's fall the two hip rolls push the standing
  // robot's legs against each other, heat, drift further; standing does not cool them
  auto drifting = std::make_shared<models::RobotModel>(*models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina-real.json"));
  for (models::Joint& j : drifting->joints) j.servo.drift_units_per_c = 0.05;
  auto* sim = new hal::SimHal(drifting);
  hal::HardwareComponent hardware{std::unique_ptr<hal::Backend>(sim)};
  daemon::TrialConfig config = Bench::fast();
  config.rest_above_c = 26;
  config.rest_until_c = 25.5;
  daemon::RobotTrials trials(hardware, drifting, config, sim);
  evolution::GaitController evolved(evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-evolved.gait"));
  bool torque_off = false;
  for (int t = 0; t < 6 && !torque_off; ++t) {
    const daemon::TrialReport r = trials.run(evolved);
    std::cout << "trial " << r.trial << ": rest " << r.rest_s << " s, torque off " << r.rest_torque_off
              << ", hottest " << r.hottest_start_c << " C\n";
    torque_off = r.rest_torque_off;
    if (torque_off) {
      EXPECT_LT(r.rest_s, 60) << "a rest that does not cool is given up, not waited out";
    }
  }
  EXPECT_TRUE(torque_off) << "no rest found the servos heating while the robot stood";
  evolution::GaitController gait(static_gait());
  EXPECT_NO_THROW(trials.run(gait)) << "the trials go on";
}

}  // namespace
