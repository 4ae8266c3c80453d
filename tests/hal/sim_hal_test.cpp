#include "hal/sim_hal.hpp"

#include <gtest/gtest.h>

#include "models/faults.hpp"

namespace {

using namespace regait;
using namespace regait::hal;

std::shared_ptr<const models::RobotModel> elvina() {
  static auto m = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return m;
}

Command stand(const models::RobotModel& m) {
  Command c;
  for (int j = 0; j < kJointCount; ++j) c.targets[j] = static_cast<std::uint8_t>(std::lround(m.joints[j].start_units));
  return c;
}

TEST(SimHal, FramesCarryReadingsSequenceAndTime) {
  HardwareComponent c(std::make_unique<SimHal>(elvina()));
  ASSERT_TRUE(c.configure() && c.activate());
  Frame f;
  const Command cmd = stand(*elvina());
  for (int t = 0; t < 10; ++t) {
    ASSERT_EQ(c.read(f), Status::ok);
    ASSERT_EQ(c.write(cmd), Status::ok);
  }
  EXPECT_EQ(f.sequence, 10u);
  EXPECT_EQ(f.timestamp_ns, 72'000'000);  // 9 ticks of 8 ms simulated before the 10th read
  EXPECT_TRUE(f.imu.present);
  EXPECT_NEAR(f.imu.accel[2], 9.81, 1.0);
  EXPECT_EQ(f.foot_count, 2);
  EXPECT_TRUE(f.foot_contact[0] && f.foot_contact[1]);
  for (int j = 0; j < kJointCount; ++j) EXPECT_NEAR(f.joints[j].position_units, cmd.targets[j], 3.0) << j;
}

TEST(SimHal, FaultsInjectedWhileRunningChangeTheRobotNotTheFrameLayout) {
  auto hal = std::make_unique<SimHal>(elvina());
  SimHal* sim = hal.get();
  HardwareComponent c(std::move(hal));
  ASSERT_TRUE(c.configure() && c.activate());
  Frame f;
  Command cmd = stand(*elvina());
  for (int t = 0; t < 50; ++t) c.read(f), c.write(cmd);
  sim->inject(models::FaultSet::parse("shoulder_l:locked@128"));
  EXPECT_EQ(sim->truth().injected.to_string(), "shoulder_l:locked@128");
  const int shoulder = elvina()->joint_index("shoulder_l");
  cmd.targets[shoulder] = 180;
  for (int t = 0; t < 100; ++t) c.read(f), c.write(cmd);
  EXPECT_NEAR(f.joints[shoulder].position_units, 128, 3) << "locked: does not follow the command";
  sim->clear(models::FaultSet::parse("shoulder_l:locked"));
  for (int t = 0; t < 100; ++t) c.read(f), c.write(cmd);
  EXPECT_NEAR(f.joints[shoulder].position_units, 180, 3) << "cleared: follows again";
  EXPECT_TRUE(sim->truth().injected.empty());
  EXPECT_THROW(sim->inject(models::FaultSet::parse("no_such_joint:limp")), models::FaultError);
}

TEST(SimHal, AFallenRobotIsStoodUpAgain) {
  auto hal = std::make_unique<SimHal>(elvina(), SimHalOptions{.reset_after_fall_s = 1.0});
  SimHal* sim = hal.get();
  HardwareComponent c(std::move(hal));
  ASSERT_TRUE(c.configure() && c.activate());
  sim->inject(models::FaultSet::parse("knee_l:limp;knee_r:limp"));
  Frame f;
  const Command cmd = stand(*elvina());
  for (int t = 0; t < 125 * 4; ++t) {
    ASSERT_EQ(c.read(f), Status::ok);
    ASSERT_EQ(c.write(cmd), Status::ok);
  }
  EXPECT_GE(sim->truth().falls, 1);
  EXPECT_EQ(f.sequence, 500u) << "the frames go on through a stand-up";
}

// A joint jammed where it stood stays jammed there when the robot is stood up again (a
// lock without an angle; a new SimState would lock it at the start pose, 96 for a knee).
TEST(SimHal, AJointJammedWhereItStoodStaysThereThroughAStandUp) {
  auto hal = std::make_unique<SimHal>(elvina(), SimHalOptions{.reset_after_fall_s = 1.0});
  SimHal* sim = hal.get();
  HardwareComponent c(std::move(hal));
  ASSERT_TRUE(c.configure() && c.activate());
  const int knee = elvina()->joint_index("knee_l");
  Frame f;
  Command cmd = stand(*elvina());
  cmd.targets[knee] = static_cast<std::uint8_t>(cmd.targets[knee] + 20);
  for (int t = 0; t < 125; ++t) c.read(f), c.write(cmd);
  const double jammed = f.joints[knee].position_units;
  ASSERT_NEAR(jammed, elvina()->joints[knee].start_units + 20, 3);
  sim->inject(models::FaultSet::parse("knee_l:locked"));
  cmd.targets[knee] = static_cast<std::uint8_t>(elvina()->joints[knee].start_units);  // it does not follow
  sim->inject(models::FaultSet::parse("knee_r:limp;hip_pitch_r:limp"));
  for (int t = 0; t < 125 * 4; ++t) {
    ASSERT_EQ(c.read(f), Status::ok);
    ASSERT_EQ(c.write(cmd), Status::ok);
  }
  ASSERT_GE(sim->truth().stand_ups, 1);
  EXPECT_NEAR(f.joints[knee].position_units, jammed, 3) << "stood up, the knee still jammed where it was";
}

// A robot stood up again keeps its servos' heat (it cools with the servos' time constant,
// not at once): a drift that follows the temperature goes on after a fall. The heat: a
// locked hip pushed against for 10 s.
TEST(SimHal, AStoodUpRobotKeepsItsServosHeat) {
  auto hal = std::make_unique<SimHal>(elvina(), SimHalOptions{.reset_after_fall_s = 1.0});
  SimHal* sim = hal.get();
  HardwareComponent c(std::move(hal));
  ASSERT_TRUE(c.configure() && c.activate());
  const int hip = 1;  // hip_pitch_l
  ASSERT_EQ(elvina()->joints[hip].name, "hip_pitch_l");
  sim->inject(models::FaultSet::parse("hip_pitch_l:locked"));
  Frame f;
  Command cmd = stand(*elvina());
  cmd.targets[hip] = static_cast<std::uint8_t>(cmd.targets[hip] + 60);
  for (int t = 0; t < 125 * 10; ++t) {
    ASSERT_EQ(c.read(f), Status::ok);
    ASSERT_EQ(c.write(cmd), Status::ok);
  }
  const double ambient = elvina()->world.ambient_c;
  const double heated = f.joints[hip].temperature_c;
  ASSERT_GT(heated, ambient + 4) << "pushing against the lock heats the servo";
  sim->inject(models::FaultSet::parse("knee_l:limp;knee_r:limp"));
  for (int t = 0; t < 125 * 4; ++t) {
    ASSERT_EQ(c.read(f), Status::ok);
    ASSERT_EQ(c.write(cmd), Status::ok);
  }
  ASSERT_GE(sim->truth().falls, 1);
  EXPECT_GT(f.joints[hip].temperature_c, heated - 2) << "stood up, still warm";
}

// The HAL's calibration correction (HardwareComponent::set_correction) on a servo that
// reaches command + 20: the robot stands as the intact one does, frame for frame.
TEST(SimHal, ACorrectionCancelsAServosCalibrationError) {
  const int knee = elvina()->joint_index("knee_l");
  const auto stand_for = [&](const char* faults, int correction) {
    auto hal = std::make_unique<SimHal>(elvina());
    if (*faults) hal->inject(models::FaultSet::parse(faults));
    HardwareComponent c(std::move(hal));
    c.set_correction(knee, correction);
    EXPECT_EQ(c.correction(knee), correction);
    EXPECT_TRUE(c.configure() && c.activate());
    Frame f;
    const Command cmd = stand(*elvina());
    for (int t = 0; t < 250; ++t) c.read(f), c.write(cmd);
    return f;
  };
  const Frame intact = stand_for("", 0);
  const Frame off = stand_for("knee_l:offset@20", 0);
  const Frame corrected = stand_for("knee_l:offset@20", 20);
  EXPECT_GT(std::abs(off.imu.orientation[1] - intact.imu.orientation[1]), 0.005) << "the offset tilts the robot";
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(corrected.imu.orientation[a], intact.imu.orientation[a], 1e-9) << a;
  for (int j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(corrected.joints[j].position_units, intact.joints[j].position_units, 1e-6) << j;
    EXPECT_NEAR(corrected.joints[j].load, intact.joints[j].load, 1e-6) << j;
  }
}

}  // namespace
