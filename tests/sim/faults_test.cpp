// Each fault kind changes the simulated robot the way it should, applied to the model
// or injected into a running SimState; damaged models score differently.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "models/faults.hpp"
#include "sim/sim_state.hpp"
#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using models::FaultSet;
using testing::elvina;

// elvina without sensor noise, so readings can be compared exactly.
std::shared_ptr<const models::RobotModel> quiet(const models::RobotModel& base = *elvina()) {
  auto m = std::make_shared<models::RobotModel>(base);
  for (auto& j : m->joints) {
    j.servo.position_noise_units = 0;
    j.servo.load_noise = 0;
    j.servo.temperature_noise_c = 0;
  }
  m->sensors.imu->orientation_noise = m->sensors.imu->rate_noise = m->sensors.imu->accel_noise = 0;
  m->sensors.psd->noise = 0;
  m->sensors.camera->noise = 0;
  return m;
}

std::shared_ptr<const models::RobotModel> damaged(const std::string& faults,
                                                  const std::shared_ptr<const models::RobotModel>& base = quiet()) {
  return std::make_shared<const models::RobotModel>(models::apply(*base, FaultSet::parse(faults)));
}

ServoTargets start_targets(const models::RobotModel& m) {
  ServoTargets t{};
  for (int j = 0; j < kJointCount; ++j) t[j] = static_cast<std::uint8_t>(m.joints[j].start_units);
  return t;
}

int joint(const char* name) { return elvina()->joint_index(name); }

double units(const SimState& s, int j) { return s.model().joints[j].units_of(s.joint_angle(j)); }

// Raises the left arm to `command` units and holds it for `ticks`.
void raise_arm(SimState& s, int command, int ticks) {
  ServoTargets t = start_targets(s.model());
  t[joint("shoulder_l")] = static_cast<std::uint8_t>(command);
  for (int i = 0; i < ticks; ++i) s.step(t);
}

TEST(Faults, IntactArmFollowsItsCommand) {
  SimState s(quiet());
  raise_arm(s, 200, 125);
  EXPECT_NEAR(units(s, joint("shoulder_l")), 200, 0.5);
}

TEST(Faults, LockedJointDoesNotFollowItsCommand) {
  SimState s(damaged("shoulder_l:locked@150"));
  raise_arm(s, 200, 125);
  EXPECT_NEAR(units(s, joint("shoulder_l")), 150, 0.5);
  raise_arm(s, 60, 125);
  EXPECT_NEAR(units(s, joint("shoulder_l")), 150, 0.5);
  // A locked knee holds the robot's weight where it is locked, whatever the command.
  SimState knee(damaged("knee_l:locked"));
  ServoTargets t = start_targets(knee.model());
  t[joint("knee_l")] = 140;
  for (int i = 0; i < 125; ++i) knee.step(t);
  EXPECT_NEAR(units(knee, joint("knee_l")), elvina()->joints[joint("knee_l")].start_units, 0.5);
  // The jammed servo pushes against it with all it has, and its bus says so.
  EXPECT_GT(std::abs(knee.servo_readout(joint("knee_l")).load), 0.99);
  EXPECT_TRUE(knee.servo_readout(joint("knee_l")).errors & kServoOverload);
}

TEST(Faults, LimpJointYieldsToGravity) {
  SimState s(quiet());
  raise_arm(s, 200, 125);  // 0.89 rad forward
  s.inject_faults(FaultSet::parse("shoulder_l:limp"));
  // The arm swings down through hanging (angle 0 = 128 units): it yields.
  double lowest = 1e9;
  for (int i = 0; i < 125; ++i) {
    raise_arm(s, 200, 1);
    lowest = std::min(lowest, std::abs(s.joint_angle(joint("shoulder_l"))));
  }
  EXPECT_LT(lowest, 0.05);
  EXPECT_EQ(s.servo_readout(joint("shoulder_l")).load, 0.0);
  // Cleared, the servo lifts it again.
  s.clear_faults(FaultSet::parse("shoulder_l:limp"));
  raise_arm(s, 200, 125);
  EXPECT_NEAR(units(s, joint("shoulder_l")), 200, 0.5);
}

// Ticks until the left arm is half-way from 128 to 200 units, from the start pose (-1: never).
int ticks_to_raise(const std::shared_ptr<const models::RobotModel>& model, int max_ticks) {
  SimState s(model);
  for (int t = 1; t <= max_ticks; ++t) {
    raise_arm(s, 200, 1);
    if (units(s, joint("shoulder_l")) > 164) return t;
  }
  return -1;
}

TEST(Faults, WeakJointLagsAndSaturates) {
  const int intact = ticks_to_raise(quiet(), 250);
  const int weak = ticks_to_raise(damaged("shoulder_l:weak@0.04"), 250);
  ASSERT_GT(intact, 0);
  ASSERT_GT(weak, 0);
  EXPECT_GE(weak, intact * 1.3) << "a weak servo lags";
  // Too weak to hold the arm up there: it saturates below its goal, at full load.
  SimState s(damaged("shoulder_l:weak@0.02"));
  raise_arm(s, 200, 250);
  EXPECT_LT(units(s, joint("shoulder_l")), 195);
  EXPECT_GT(s.servo_readout(joint("shoulder_l")).load, 0.95);
  EXPECT_TRUE(s.servo_readout(joint("shoulder_l")).errors & kServoOverload);
}

TEST(Faults, OffsetShiftsTheSteadyStateByTheOffset) {
  for (const double offset : {-10.0, 7.0}) {
    SimState s(damaged("shoulder_l:offset@" + std::to_string(offset)));
    raise_arm(s, 200, 125);
    EXPECT_NEAR(units(s, joint("shoulder_l")), 200 + offset, 0.5);
    // The servo's own sensor is miscalibrated the same way: it reads its command.
    EXPECT_NEAR(s.servo_readout(joint("shoulder_l")).position_units, 200, 0.5);
  }
}

TEST(Faults, DeadSensorReadsAFrozenValueWhileTheJointMoves) {
  SimState s(elvina());  // with noise: a live reading changes every tick
  raise_arm(s, 150, 60);
  s.inject_faults(FaultSet::parse("shoulder_l.position:sensor_dead;imu.orientation:sensor_dead"));
  const double frozen = s.servo_readout(joint("shoulder_l")).position_units;
  const Eigen::Vector3d frozen_imu = s.imu().orientation;
  EXPECT_NEAR(frozen, 150, 2);
  for (int i = 0; i < 100; ++i) {
    raise_arm(s, 220, 1);
    EXPECT_EQ(s.servo_readout(joint("shoulder_l")).position_units, frozen);
    EXPECT_EQ(s.imu().orientation, frozen_imu);
  }
  EXPECT_NEAR(units(s, joint("shoulder_l")), 220, 1);
  s.clear_faults(FaultSet::parse("shoulder_l.position:sensor_dead"));
  EXPECT_NEAR(s.servo_readout(joint("shoulder_l")).position_units, 220, 2);
  // Dead from the start (applied to the model): frozen at the start pose.
  SimState dead(damaged("knee_l.position:sensor_dead"));
  ServoTargets t = start_targets(dead.model());
  t[joint("knee_l")] = 130;
  for (int i = 0; i < 60; ++i) dead.step(t);
  EXPECT_EQ(dead.servo_readout(joint("knee_l")).position_units, elvina()->joints[joint("knee_l")].start_units);
}

double sample_sd(const std::vector<double>& v, double mean) {
  double sum = 0;
  for (const double x : v) sum += (x - mean) * (x - mean);
  return std::sqrt(sum / static_cast<double>(v.size() - 1));
}

TEST(Faults, NoiseHasTheConfiguredSigma) {
  SimState s(damaged("shoulder_r.position:sensor_noise@2;psd:sensor_noise@0.05"));
  std::vector<double> errors;
  const ServoTargets t = start_targets(s.model());
  for (int i = 0; i < 3000; ++i) {
    s.step(t);
    const int j = joint("shoulder_r");
    errors.push_back(s.servo_readout(j).position_units - units(s, j));
  }
  const double mean = std::accumulate(errors.begin(), errors.end(), 0.0) / static_cast<double>(errors.size());
  EXPECT_NEAR(mean, 0.0, 0.15);
  EXPECT_NEAR(sample_sd(errors, mean), 2.0, 0.1);
  // The same seed gives the same noise, however often it is read.
  SimState again(damaged("shoulder_r.position:sensor_noise@2;psd:sensor_noise@0.05"));
  for (int i = 0; i < 3000; ++i) again.step(t);
  EXPECT_EQ(again.servo_readout(joint("shoulder_r")).position_units, s.servo_readout(joint("shoulder_r")).position_units);
  EXPECT_EQ(again.servo_readout(joint("shoulder_r")).position_units, again.servo_readout(joint("shoulder_r")).position_units);
}

TEST(Faults, InjectingAtTheStartEqualsApplyingToTheModel) {
  const std::string faults = "knee_l:weak@0.3;hip_roll_r:offset@5;ankle_pitch_l:locked@118";
  SimState applied(damaged(faults));
  SimState injected(quiet());
  injected.inject_faults(FaultSet::parse(faults));
  ServoTargets t = start_targets(*elvina());
  t[joint("knee_l")] = 120;
  t[joint("hip_pitch_l")] = 100;
  // The locked ankle starts at the start pose when injected, at its lock when applied;
  // both end up at the lock and then behave alike.
  for (int i = 0; i < 250; ++i) {
    applied.step(t);
    injected.step(t);
  }
  for (int j = 0; j < kJointCount; ++j) EXPECT_NEAR(applied.joint_angle(j), injected.joint_angle(j), 0.02) << j;
  EXPECT_EQ(injected.active_faults().to_string(), FaultSet::parse(faults).to_string());
}

TEST(Faults, InjectionIsValidatedAndLeavesTheStateUnchangedWhenRefused) {
  SimState s(damaged("knee_l:limp"));
  EXPECT_THROW(s.inject_faults(FaultSet::parse("knee_l:weak@0.5")), models::FaultError);   // contradicts the model
  EXPECT_THROW(s.inject_faults(FaultSet::parse("knee_x:limp")), models::FaultError);       // unknown joint
  EXPECT_TRUE(s.injected_faults().empty());
  s.inject_faults(FaultSet::parse("knee_r:weak@0.5"));
  s.clear_faults(FaultSet::parse("knee_l:limp"));  // the model's own damage stays
  EXPECT_EQ(s.active_faults().to_string(), "knee_l:limp;knee_r:weak@0.5");
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(Faults, TheShippedGaitScoresWorseOnADamagedBody) {
  const std::string gait = read_file(testing::shipped_gait());
  const evolution::Outcome intact = testing::run_gait(gait, 2500).outcome;
  for (const char* faults : {"knee_l:limp", "ankle_pitch_r:locked", "hip_roll_l:weak@0.2"}) {
    const evolution::Outcome hurt = testing::run_gait(gait, 2500, damaged(faults, elvina())).outcome;
    EXPECT_NE(hurt.fitness, intact.fitness) << faults;
    EXPECT_LT(hurt.distance_m, intact.distance_m - 0.1) << faults;
  }
}

}  // namespace
}  // namespace regait::sim
