// The servo thermal model: the update rule, then in simulation: sustained load heats a
// servo, its position drifts, overheating shuts it down and cooling brings it back.
#include "sim/servo.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "models/faults.hpp"
#include "sim/sim_state.hpp"
#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using testing::elvina;

models::Servo hot_servo() {
  models::Servo s = elvina()->joints[0].servo;
  s.thermal_rise_c = 100;
  s.thermal_time_s = 10;
  s.shutdown_c = 70;
  s.resume_c = 60;
  return s;
}

TEST(ThermalStep, RelaxesExponentiallyToTheLoadsEquilibrium) {
  const models::Servo servo = hot_servo();
  const double dt = 0.008;
  const ThermalConstants k = thermal_constants(servo, dt);
  ServoThermal state;
  state.temperature_c = 25;
  // One time constant at half load: 1 - 1/e of the way to 25 + 100 * 0.25.
  const int ticks = static_cast<int>(std::lround(servo.thermal_time_s / dt));
  for (int i = 0; i < ticks; ++i) thermal_step(servo, k, 25, 0.5, state);
  EXPECT_NEAR(state.temperature_c, 25 + 25 * (1 - std::exp(-1.0)), 1e-6);
  for (int i = 0; i < 20 * ticks; ++i) thermal_step(servo, k, 25, 0.5, state);
  EXPECT_NEAR(state.temperature_c, 50, 1e-6);
  EXPECT_FALSE(state.shut_down);
  // No load: it cools back to ambient.
  for (int i = 0; i < 20 * ticks; ++i) thermal_step(servo, k, 25, 0.0, state);
  EXPECT_NEAR(state.temperature_c, 25, 1e-6);
}

TEST(ThermalStep, ShutsDownAtTheMaximumAndResumesOnlyWhenCooled) {
  const models::Servo servo = hot_servo();
  const ThermalConstants k = thermal_constants(servo, 0.008);
  ServoThermal state;
  state.temperature_c = 25;
  // bounded: a thermal model that never shuts down fails instead of looping forever
  constexpr int kMaxTicks = 10'000'000;
  for (int i = 0; i < kMaxTicks && !state.shut_down; ++i) thermal_step(servo, k, 25, 1.0, state);
  ASSERT_TRUE(state.shut_down) << "never overheated";
  EXPECT_GE(state.temperature_c, 70);
  EXPECT_LT(state.temperature_c, 70.1);
  thermal_step(servo, k, 25, 0.0, state);
  EXPECT_TRUE(state.shut_down);  // hysteresis: cooler than 70 is not enough
  for (int i = 0; i < kMaxTicks && state.shut_down; ++i) thermal_step(servo, k, 25, 0.0, state);
  ASSERT_FALSE(state.shut_down) << "never cooled";
  EXPECT_LE(state.temperature_c, 60);
  EXPECT_GT(state.temperature_c, 59.9);
}

TEST(ThermalStep, OverloadNeedsHalfASecondOfSaturation) {
  const models::Servo servo = hot_servo();
  const ThermalConstants k = thermal_constants(servo, 0.008);
  ServoThermal state;
  for (int i = 0; i < 62; ++i) thermal_step(servo, k, 25, 0.97, state);
  EXPECT_FALSE(overloaded(state, k));
  thermal_step(servo, k, 25, 0.97, state);
  EXPECT_TRUE(overloaded(state, k));
  thermal_step(servo, k, 25, 0.5, state);
  EXPECT_FALSE(overloaded(state, k));
}

std::shared_ptr<const models::RobotModel> with_servo(const char* joint, const models::Servo& servo,
                                                     const std::string& faults = "") {
  auto m = std::make_shared<models::RobotModel>(*elvina());
  m->joints[m->joint_index(joint)].servo = servo;
  for (auto& j : m->joints) j.servo.position_noise_units = j.servo.temperature_noise_c = j.servo.load_noise = 0;
  return std::make_shared<const models::RobotModel>(models::apply(*m, models::FaultSet::parse(faults)));
}

ServoTargets arm_up(const models::RobotModel& m, int units) {
  ServoTargets t{};
  for (int j = 0; j < kJointCount; ++j) t[j] = static_cast<std::uint8_t>(m.joints[j].start_units);
  t[m.joint_index("shoulder_r")] = static_cast<std::uint8_t>(units);
  return t;
}

TEST(ServoHeat, SustainedLoadHeatsTheServoAndItsPositionDrifts) {
  // A servo that heats fast and drifts a lot, holding the right arm forward (~3% load).
  models::Servo servo = elvina()->joints[elvina()->joint_index("shoulder_r")].servo;
  servo.thermal_rise_c = 20000;
  servo.thermal_time_s = 1;
  servo.drift_units_per_c = 0.5;
  servo.shutdown_c = 100;
  servo.resume_c = 90;
  const auto model = with_servo("shoulder_r", servo);
  const int j = model->joint_index("shoulder_r");
  SimState s(model);
  const ServoTargets t = arm_up(*model, 200);
  for (int i = 0; i < 125; ++i) s.step(t);
  const double warm = s.servo_temperature(j);
  for (int i = 0; i < 500; ++i) s.step(t);
  const double hot = s.servo_temperature(j);
  EXPECT_GT(warm, 30);
  EXPECT_GT(hot, warm + 3);
  // The reached position is off by the drift; the servo's own sensor does not see it.
  const double drift = 0.5 * (hot - 25);
  EXPECT_NEAR(model->joints[j].units_of(s.joint_angle(j)), 200 + drift, 0.5);
  EXPECT_NEAR(s.servo_readout(j).position_units, 200, 0.5);
  EXPECT_NEAR(s.servo_readout(j).temperature_c, hot, 1e-9);
  // The drift fault replaces the coefficient: with 0, no drift however hot.
  SimState fixed(with_servo("shoulder_r", servo, "shoulder_r:drift@0"));
  for (int i = 0; i < 625; ++i) fixed.step(t);
  EXPECT_GT(fixed.servo_temperature(j), 30);
  EXPECT_NEAR(model->joints[j].units_of(fixed.joint_angle(j)), 200, 0.5);
}

TEST(ServoHeat, OverheatingShutsTheServoDownAndCoolingRecoversIt) {
  // The right arm held forward by a servo too weak for it: saturated, it heats at stall.
  models::Servo servo = elvina()->joints[elvina()->joint_index("shoulder_r")].servo;
  servo.thermal_rise_c = 150;
  servo.thermal_time_s = 2;
  const auto model = with_servo("shoulder_r", servo, "shoulder_r:weak@0.03");
  const int j = model->joint_index("shoulder_r");
  SimState s(model);
  const ServoTargets up = arm_up(*model, 200);
  int shutdown_tick = -1;
  for (int i = 0; i < 500 && shutdown_tick < 0; ++i) {
    s.step(up);
    if (s.servo_shut_down(j)) shutdown_tick = s.tick();
  }
  ASSERT_GT(shutdown_tick, 0) << "never overheated";
  EXPECT_GE(s.servo_temperature(j), servo.shutdown_c);
  EXPECT_TRUE(s.servo_readout(j).errors & kServoOverheated);
  // Shut down it is limp: the arm drops, and the servo cools.
  for (int i = 0; i < 20; ++i) s.step(up);
  EXPECT_TRUE(s.servo_shut_down(j));
  EXPECT_EQ(s.servo_readout(j).load, 0.0);
  EXPECT_LT(s.joint_angle(j), 0.4);
  int resume_tick = -1;
  for (int i = 0; i < 500 && resume_tick < 0; ++i) {
    s.step(up);
    if (!s.servo_shut_down(j)) resume_tick = s.tick();
  }
  ASSERT_GT(resume_tick, 0) << "never recovered";
  EXPECT_LE(s.servo_temperature(j), servo.resume_c);
  EXPECT_FALSE(s.servo_readout(j).errors & kServoOverheated);
  // Back on, it lifts the arm again; given a light job it cools towards ambient.
  double most = 0;
  for (int i = 0; i < 30; ++i) {
    s.step(up);
    most = std::max(most, std::abs(s.servo_readout(j).load));
  }
  EXPECT_GT(most, 0.9);
  const ServoTargets down = arm_up(*model, 128);
  for (int i = 0; i < 1250; ++i) s.step(down);
  EXPECT_LT(s.servo_temperature(j), 27);
  EXPECT_FALSE(s.servo_shut_down(j));
}

}  // namespace
}  // namespace regait::sim
