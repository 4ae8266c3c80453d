// SimState::restart (a robot stood up again, hal::SimHal) and SimState::apply_condition
// (a fault change prepared off the tick): each gives, bit for bit, the state and the
// readings of the way it replaces: a new SimState given the faults and the servos' heat,
// and inject_faults / clear_faults.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#include "models/faults.hpp"
#include "sim/sim_state.hpp"
#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using testing::elvina;

// Everything a SimState shows, as numbers: the true state and every sensor's reading.
std::vector<double> snapshot(const SimState& s) {
  std::vector<double> v;
  const models::RobotModel& m = s.model();
  v.push_back(s.tick());
  v.push_back(s.diverged());
  for (int j = 0; j < kJointCount; ++j) {
    const ServoReadout r = s.servo_readout(j);
    for (double x : {r.position_units, r.load, r.temperature_c, double(r.errors), s.joint_angle(j),
                     s.joint_velocity(j), s.joint_torque(j), s.servo_temperature(j), double(s.servo_shut_down(j)),
                     s.servo_load(j), s.servo_error_units(j)})
      v.push_back(x);
  }
  for (std::size_t b = 0; b < m.bodies.size(); ++b) {
    const int body = static_cast<int>(b);
    for (const Eigen::Vector3d& x : {s.body_position(body), s.body_linear_velocity(body), s.body_angular_velocity(body)})
      v.insert(v.end(), x.data(), x.data() + 3);
    const Eigen::Matrix3d r = s.body_rotation(body);
    v.insert(v.end(), r.data(), r.data() + 9);
  }
  const ImuReading imu = s.imu();
  for (const Eigen::Vector3d& x : {imu.orientation, imu.rate, imu.accel}) v.insert(v.end(), x.data(), x.data() + 3);
  for (int f = 0; f < s.foot_count(); ++f) {
    v.push_back(s.contact_switch(f));
    v.push_back(s.foot_in_contact(f));
  }
  const PsdReading psd = s.psd();
  v.push_back(psd.distance_m);
  v.push_back(psd.in_range);
  const CameraReading cam = s.camera();
  for (double x : {double(cam.visible), cam.bearing_h_rad, cam.bearing_v_rad, cam.size_rad}) v.push_back(x);
  v.push_back(s.torso_tilt());
  v.push_back(s.torso_yaw());
  return v;
}

// How many numbers differ in their bits, and the largest difference.
struct Difference {
  int count = 0;
  double largest = 0;
};
Difference compare(const SimState& a, const SimState& b) {
  const std::vector<double> x = snapshot(a), y = snapshot(b);
  Difference d;
  for (std::size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (std::bit_cast<std::uint64_t>(x[i]) == std::bit_cast<std::uint64_t>(y[i])) continue;
    ++d.count;
    d.largest = std::max(d.largest, std::abs(x[i] - y[i]));
  }
  if (x.size() != y.size()) ++d.count;
  return d;
}

ServoTargets moving(const models::RobotModel& m, int t) {
  ServoTargets targets{};
  for (int j = 0; j < kJointCount; ++j)
    targets[j] = static_cast<std::uint8_t>(std::lround(m.joints[j].start_units + 10 * std::sin(t * 0.07 + j)));
  return targets;
}

// `s` runs `ticks` under the moving command (time from `t0`) beside `fresh`; returns the
// first tick at which they differ, or -1, with the difference then.
int first_difference(SimState& s, SimState& fresh, int ticks, int t0, Difference& at) {
  at = compare(s, fresh);
  if (at.count > 0) return 0;
  for (int t = 1; t <= ticks; ++t) {
    const ServoTargets targets = moving(s.model(), t0 + t);
    s.step(targets);
    fresh.step(targets);
    at = compare(s, fresh);
    if (at.count > 0) return t;
  }
  return -1;
}

// Runs a robot with `faults` injected (and the limp knees of a fall) for 6 s, restarts it,
// and compares it with a new SimState given the same faults and heat over 6 s more.
void expect_restart_equals_new(std::shared_ptr<const models::RobotModel> model, const std::string& faults) {
  SimState s(model);
  for (int t = 0; t < 100; ++t) s.step(moving(*model, t));
  s.inject_faults(models::FaultSet::parse(faults));
  for (int t = 100; t < 400; ++t) s.step(moving(*model, t));
  s.inject_faults(models::FaultSet::parse("knee_l:limp;knee_r:limp"));  // down it goes
  for (int t = 400; t < 750; ++t) s.step(moving(*model, t));
  ASSERT_GT(s.torso_tilt(), 1.0) << "fallen";
  bool heated = false;
  for (int j = 0; j < kJointCount; ++j) heated |= s.servo_temperature(j) != model->world.ambient_c;
  ASSERT_TRUE(heated);

  s.restart();
  SimState fresh(model);
  fresh.set_servo_thermal(s.servo_thermal());
  fresh.inject_faults(s.injected_faults());
  EXPECT_EQ(s.injected_faults(), fresh.injected_faults());
  Difference at;
  const int differs = first_difference(s, fresh, 750, 750, at);
  EXPECT_EQ(differs, -1) << at.count << " numbers differ, by up to " << at.largest;
  EXPECT_GT(s.torso_tilt(), 1.0) << "and it fell again, the same way";
}

TEST(Restart, ARestartedRobotIsANewOneWithTheSameFaultsAndHeatBitForBit) {
  expect_restart_equals_new(elvina(),
                            "shoulder_l:locked;shoulder_r:locked@140;hip_roll_l:offset@6;ankle_roll_r:drift@0.5;"
                            "imu.rate:sensor_dead;knee_l.position:sensor_dead;camera:sensor_dead;"
                            "imu.accel:sensor_noise@0.2;hip_pitch_r:weak@0.5");
}

// The model's own faults: its dead sensors read their start value, its locks and offsets
// set the start pose; the injected faults come on top of them.
TEST(Restart, OnADamagedModelToo) {
  const auto damaged = std::make_shared<const models::RobotModel>(
      models::apply(*elvina(), models::FaultSet::parse("psd:sensor_dead;ankle_pitch_l:offset@-5;hip_roll_r:locked;"
                                                       "shoulder_l:locked@100;knee_r.load:sensor_dead")));
  expect_restart_equals_new(damaged, "shoulder_r:locked;imu.orientation:sensor_dead;hip_pitch_l:offset@4");
}

// A restart in the middle of a stride, not fallen, without injected faults.
TEST(Restart, WhileStandingWithoutFaults) {
  const auto model = elvina();
  SimState s(model);
  for (int t = 0; t < 300; ++t) s.step(moving(*model, t));
  s.restart();
  SimState fresh(model);
  fresh.set_servo_thermal(s.servo_thermal());
  Difference at;
  EXPECT_EQ(first_difference(s, fresh, 500, 300, at), -1) << at.count << " numbers differ, by up to " << at.largest;
}

// apply_condition is inject_faults / clear_faults with the condition computed beforehand,
// and it hands back the old set and condition.
TEST(ApplyCondition, IsInjectAndClearWithTheConditionPrepared) {
  const auto model = elvina();
  SimState a(model), b(model);
  int t = 0;
  auto run = [&](int ticks) {
    for (int k = 0; k < ticks; ++k, ++t) {
      a.step(moving(*model, t));
      b.step(moving(*model, t));
    }
  };
  run(100);
  const auto first = models::FaultSet::parse("shoulder_l:locked;knee_l.position:sensor_dead;hip_roll_l:offset@6");
  a.inject_faults(first);
  models::FaultSet injected = first;
  models::BodyCondition condition = models::body_condition(*model, injected);
  b.apply_condition(injected, condition);
  EXPECT_TRUE(injected.empty()) << "the old set handed back";
  EXPECT_EQ(condition.channels.size(), models::sensor_channels(*model).size()) << "the old condition handed back";
  EXPECT_EQ(b.injected_faults(), first);
  EXPECT_EQ(compare(a, b).count, 0);
  run(200);
  a.clear_faults(models::FaultSet::parse("shoulder_l:locked"));
  injected = first.without(models::FaultSet::parse("shoulder_l:locked"));
  condition = models::body_condition(*model, injected);
  b.apply_condition(injected, condition);
  EXPECT_EQ(a.injected_faults(), b.injected_faults());
  EXPECT_EQ(compare(a, b).count, 0);
  run(200);
  const Difference d = compare(a, b);
  EXPECT_EQ(d.count, 0) << "by up to " << d.largest;
}

}  // namespace
}  // namespace regait::sim
