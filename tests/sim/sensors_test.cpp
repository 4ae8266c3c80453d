// The robot's sensors in simulation: the PSD reads a wall at a known distance, the
// camera's bearing of a target at a known angle is right, the IMU agrees with the torso,
// the foot switches close on the ground; noise is reproducible and read-order free.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "models/faults.hpp"
#include "sim/sim_state.hpp"
#include "sim_test_util.hpp"

namespace regait::sim {
namespace {

using testing::elvina;

ServoTargets start_targets(const models::RobotModel& m) {
  ServoTargets t{};
  for (int j = 0; j < kJointCount; ++j) t[j] = static_cast<std::uint8_t>(m.joints[j].start_units);
  return t;
}

// elvina with `edit` applied.
template <typename Edit>
std::shared_ptr<const models::RobotModel> variant(Edit edit) {
  auto m = std::make_shared<models::RobotModel>(*elvina());
  edit(*m);
  return m;
}

// A wall whose front face is `distance` ahead (-y) of where the PSD is at the start.
std::shared_ptr<const models::RobotModel> wall_at(double distance, double noise) {
  const double front = SimState(elvina()).body_position(0).y() + elvina()->sensors.psd->offset.y() - distance;
  return variant([&](models::RobotModel& m) {
    m.sensors.psd->noise = noise;
    m.scene.obstacles.push_back({"wall", Eigen::Vector3d(0, front - 0.01, 0.25), Eigen::Vector3d(1, 0.02, 0.5)});
  });
}

TEST(Psd, ReadsAWallAtAKnownDistanceWithinItsNoise) {
  for (const double distance : {0.15, 0.4, 0.7}) {
    SimState exact(wall_at(distance, 0.0));
    const PsdReading r = exact.psd();
    EXPECT_TRUE(r.in_range) << distance;
    EXPECT_NEAR(r.distance_m, distance, 1e-9);

    SimState noisy(wall_at(distance, 0.01));
    const ServoTargets t = start_targets(noisy.model());
    double sum = 0;
    constexpr int kReads = 200;
    for (int i = 0; i < kReads; ++i) {
      noisy.step(t);
      const PsdReading n = noisy.psd();
      ASSERT_TRUE(n.in_range);
      EXPECT_NEAR(n.distance_m, distance, 5 * 0.01);
      sum += n.distance_m;
    }
    EXPECT_NEAR(sum / kReads, distance, 0.003) << "the noise is unbiased";
  }
}

TEST(Psd, OutOfRangeReadsTheRangeLimit) {
  SimState far(wall_at(1.2, 0.0));
  EXPECT_FALSE(far.psd().in_range);
  EXPECT_EQ(far.psd().distance_m, 0.8);
  SimState near(wall_at(0.05, 0.0));
  EXPECT_FALSE(near.psd().in_range);
  EXPECT_EQ(near.psd().distance_m, 0.1);
  SimState open(elvina());  // nothing ahead in the shipped scene
  EXPECT_FALSE(open.psd().in_range);
}

// A target `distance` from the camera at bearings (h, v) from its optical axis (-y).
std::shared_ptr<const models::RobotModel> target_at(double h, double v, double distance = 1.0) {
  const SimState start(elvina());
  const models::Camera& cam = *elvina()->sensors.camera;
  const Eigen::Vector3d eye = start.body_position(cam.body) + start.body_rotation(cam.body) * cam.offset;
  // forward -y, left +x, up +z: bearing h about up, then v about left.
  const Eigen::Vector3d ray(std::cos(v) * std::sin(h), -std::cos(v) * std::cos(h), std::sin(v));
  return variant([&](models::RobotModel& m) {
    m.sensors.camera->noise = 0;
    m.scene.target = models::Target{eye + distance * ray, 0.03, "red"};
  });
}

TEST(Camera, BearingOfATargetAtAKnownAngleIsRight) {
  for (const auto& [h, v] : {std::pair{0.0, 0.0}, {0.3, 0.0}, {-0.45, 0.1}, {0.2, -0.3}}) {
    SimState s(target_at(h, v));
    const CameraReading r = s.camera();
    ASSERT_TRUE(r.visible) << h << " " << v;
    EXPECT_NEAR(r.bearing_h_rad, std::atan(std::tan(h) / std::cos(0.0)), 1e-9) << h;
    EXPECT_NEAR(r.bearing_v_rad, std::atan(std::tan(v) / std::cos(h)), 1e-9) << v;
    EXPECT_NEAR(r.size_rad, 2 * std::asin(0.03 / 1.0), 1e-9);
  }
  SimState twice(target_at(0.0, 0.0, 2.0));
  EXPECT_NEAR(twice.camera().size_rad, 2 * std::asin(0.03 / 2.0), 1e-9);
}

TEST(Camera, TargetOutsideTheFieldOfViewIsNotVisible) {
  EXPECT_FALSE(SimState(target_at(0.6, 0.0)).camera().visible);   // hfov is 1.0 rad: +-0.5
  EXPECT_FALSE(SimState(target_at(0.0, 0.45)).camera().visible);  // vfov 0.75: +-0.375
  EXPECT_FALSE(SimState(target_at(std::numbers::pi, 0.0)).camera().visible);  // behind
  EXPECT_TRUE(SimState(target_at(0.45, 0.3)).camera().visible);
}

TEST(Imu, AgreesWithTheTorsoAndReadsGravityAtRest) {
  auto quiet = variant([](models::RobotModel& m) {
    m.sensors.imu->orientation_noise = m.sensors.imu->rate_noise = m.sensors.imu->accel_noise = 0;
  });
  SimState s(quiet);
  const ServoTargets t = start_targets(*quiet);
  for (int i = 0; i < 60; ++i) s.step(t);
  const ImuReading still = s.imu();
  EXPECT_NEAR(still.accel.z(), 9.81, 0.05);
  EXPECT_NEAR(still.accel.head<2>().norm(), 0.0, 0.05);
  EXPECT_NEAR(still.orientation.head<2>().norm(), 0.0, 0.02);
  EXPECT_NEAR(still.rate.norm(), 0.0, 0.02);
  // Falling limp: the IMU's roll and pitch give the torso's tilt, its yaw the heading.
  SimState limp(std::make_shared<const models::RobotModel>(models::apply(
      *quiet, models::FaultSet::parse("ankle_pitch_l:limp;ankle_pitch_r:limp;knee_l:limp;knee_r:limp"))));
  double fastest = 0;
  for (int i = 0; i < 60; ++i) {
    limp.step(t);
    const ImuReading r = limp.imu();
    EXPECT_NEAR(std::cos(r.orientation.x()) * std::cos(r.orientation.y()), std::cos(limp.torso_tilt()), 1e-9);
    EXPECT_NEAR(r.orientation.z(), limp.torso_yaw(), 0.05);
    fastest = std::max(fastest, r.rate.norm());
  }
  EXPECT_GT(limp.torso_tilt(), 0.2);
  EXPECT_GT(fastest, 0.5);
}

TEST(ContactSwitches, CloseOnTheGroundAndFreezeWhenDead) {
  SimState s(elvina());
  const ServoTargets t = start_targets(*elvina());
  s.step(t);
  EXPECT_TRUE(s.contact_switch(0));
  EXPECT_TRUE(s.contact_switch(1));
  s.inject_faults(models::FaultSet::parse("foot_l.contact:sensor_dead"));
  EXPECT_TRUE(s.contact_switch(0));
}

TEST(SensorNoise, IsReproducibleAndIndependentOfHowOftenItIsRead) {
  SimState a(elvina());
  SimState b(elvina());
  const ServoTargets t = start_targets(*elvina());
  for (int i = 0; i < 50; ++i) {
    a.step(t);
    b.step(t);
    (void)a.imu();  // a is read every tick, b only at the end
    (void)a.servo_readout(3);
  }
  EXPECT_EQ(a.imu().rate, b.imu().rate);
  EXPECT_EQ(a.servo_readout(3).position_units, b.servo_readout(3).position_units);
  EXPECT_NE(a.imu().rate, Eigen::Vector3d::Zero());
  // Another seed, other noise.
  auto reseeded = variant([](models::RobotModel& m) { m.sensors.noise_seed = 2; });
  SimState c(reseeded);
  for (int i = 0; i < 50; ++i) c.step(t);
  EXPECT_NE(c.imu().rate, b.imu().rate);
}

}  // namespace
}  // namespace regait::sim
