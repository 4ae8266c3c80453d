// The daemon's odometry (daemon/odometry.hpp) against the SimHal's ground truth
// (SimTruth::forward_m): the legs' kinematics against the simulator's bodies, the shipped
// walker intact and damaged, the static gait, a robot standing, a fall and its stand-up;
// the history, reset, and the observer chain the daemon hangs it on.
#include "daemon/odometry.hpp"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <string>
#include <iostream>

#include "daemon/twin_walk.hpp"
#include "evolution/mirror_image.hpp"
#include "sim/evaluation.hpp"
#include "sim/sim_state.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon_test::elvina;

constexpr int kHz = 125;

std::unique_ptr<evolution::Controller> static_gait() {
  return std::make_unique<evolution::GaitController>(
      evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait"));
}

// The twin (ControlTick on a SimHal) with the odometry watching every frame.
struct OdometryWalk {
  explicit OdometryWalk(std::unique_ptr<evolution::Controller> controller, daemon::OdometryConfig config = {})
      : twin(elvina(), std::move(controller)), odometry(elvina(), config) {}
  explicit OdometryWalk(const daemon::DeployedController& controller) : twin(elvina(), controller), odometry(elvina()) {}

  // Runs `seconds` of robot time; the largest change of the estimate in one tick.
  void run(double seconds) {
    const int ticks = static_cast<int>(std::lround(seconds * kHz));
    for (int t = 0; t < ticks; ++t) {
      const double before = odometry.forward_m();
      ASSERT_TRUE(twin.tick(&odometry).read) << "the SimHal failed at tick " << t;
      max_tick_change_m = std::max(max_tick_change_m, std::abs(odometry.forward_m() - before));
    }
  }
  double truth() { return twin.sim().truth().forward_m; }
  double estimate() const { return odometry.forward_m(); }
  // |estimate - truth| / |truth|
  double error() { return std::abs(estimate() - truth()) / std::max(std::abs(truth()), 1e-9); }
  std::string report() {
    const daemon::OdometryStatus s = odometry.status();
    const hal::SimTruth t = twin.sim().truth();
    return "truth " + std::to_string(t.forward_m) + " m, estimate " + std::to_string(s.forward_m) + " m (" +
           std::to_string(100 * error()) + " %), path " + std::to_string(s.path_m) + " m, heading " +
           std::to_string(s.heading_rad * 180 / M_PI) + " deg, stance changes " + std::to_string(s.stance_changes) +
           ", suspensions " + std::to_string(s.suspensions) + ", discontinuities " + std::to_string(s.discontinuities) +
           ", falls " + std::to_string(t.falls);
  }

  daemon::TwinWalk twin;
  daemon::Odometry odometry;
  double max_tick_change_m = 0;
};

TEST(Odometry, TheLegsKinematicsPlaceTheSolesWhereTheSimulatorHasThem) {
  auto model = elvina();
  daemon::Odometry odometry(model);
  sim::SimState state(model);
  const int torso = model->sensors.imu->body;
  ASSERT_EQ(odometry.foot_count(), state.foot_count());
  // a few poses: the start, both legs bent and swung about, the robot tipping
  const evolution::JointUnits pose = sim::start_pose(*model);
  sim::ServoTargets targets{};
  double worst = 0, worst_com = 0;
  for (int t = 0; t < 3 * kHz; ++t) {
    for (int j = 0; j < hal::kJointCount; ++j)
      targets[j] = evolution::to_servo_units(pose[j] + (j < 10 && t > 20 ? 20 * std::sin(0.05 * t + j) : 0.0));
    state.step(targets);
    if (t % 10 != 0) continue;
    std::array<double, hal::kJointCount> angles{};
    for (int j = 0; j < hal::kJointCount; ++j) angles[j] = state.joint_angle(j);
    for (int f = 0; f < state.foot_count(); ++f) {
      const int foot = state.foot_body(f);
      // the sole's centre in the foot's own frame (the zero pose is the world's)
      const models::Body& b = model->bodies[foot];
      const Eigen::Vector3d sole_local = b.shape.offset - Eigen::Vector3d(0, 0, b.shape.size.z() / 2);
      const Eigen::Vector3d sole = state.body_position(foot) + state.body_rotation(foot) * sole_local;
      const Eigen::Vector3d predicted =
          state.body_position(torso) + state.body_rotation(torso) * odometry.sole_in_torso(f, angles);
      worst = std::max(worst, (sole - predicted).norm());
    }
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    for (std::size_t b = 0; b < model->bodies.size(); ++b) com += model->bodies[b].mass * state.body_position(b);
    com /= model->total_mass();
    const Eigen::Vector3d predicted_com =
        state.body_position(torso) + state.body_rotation(torso) * odometry.centre_of_mass_in_torso(angles);
    worst_com = std::max(worst_com, (com - predicted_com).norm());
  }
  EXPECT_LT(worst, 0.002) << "m, worst distance between the simulated and the predicted sole";
  EXPECT_LT(worst_com, 0.001) << "m, the centre of mass";
}

TEST(Odometry, TheShippedWalkerFor60SecondsWithin20Percent) {
  OdometryWalk w(daemon_test::walker());
  w.run(40);
  const double truth_at_40 = w.truth();
  const daemon::OdometryMark at_40 = w.odometry.mark();
  w.run(20);
  std::cerr << "walker, intact, 60 s: " << w.report() << "\n";
  ASSERT_GT(w.truth(), 1.0) << "the walker walked";
  EXPECT_LT(w.error(), 0.20) << w.report();
  EXPECT_LT(w.max_tick_change_m, 0.01) << "m in one tick";
  EXPECT_GT(w.odometry.status().stance_changes, 40u) << "it stepped";
  EXPECT_GT(w.odometry.path_m(), 0.9 * w.estimate());
  // the last 20 s as the supervisor will ask for them
  const auto last = w.odometry.progress_over(20);
  ASSERT_TRUE(last.has_value());
  EXPECT_NEAR(last->seconds, 20, 0.11);
  const double truth_last = w.truth() - truth_at_40;
  std::cerr << "walker, last 20 s: truth " << truth_last << " m, estimate " << last->forward_m << " m\n";
  EXPECT_NEAR(last->forward_m, truth_last, 0.2 * std::abs(truth_last));
  // ... and since a mark, along the heading then (the walker keeps to its first heading)
  const auto since = w.odometry.progress_since(at_40);
  ASSERT_TRUE(since.has_value());
  EXPECT_NEAR(since->seconds, 20, 0.01);
  EXPECT_NEAR(since->forward_m, truth_last, 0.2 * std::abs(truth_last));
}

// A robot that turns: the progress since a mark is along the heading at the mark, not
// the first one (with knee_l weak the walker turns ~90° within 50 s).
TEST(Odometry, TheProgressSinceAMarkFollowsTheHeadingAtTheMark) {
  OdometryWalk w(daemon_test::walker());
  w.run(10);
  w.twin.sim().inject(models::FaultSet::parse("knee_l:weak@0.3"));
  w.run(30);
  const daemon::OdometryMark mark = w.odometry.mark();
  const double forward_at_mark = w.estimate(), path_at_mark = w.odometry.path_m();
  const double heading_at_mark = w.odometry.heading_rad();
  w.run(20);
  const auto since = w.odometry.progress_since(mark);
  ASSERT_TRUE(since.has_value());
  const double forward = w.estimate() - forward_at_mark, path = w.odometry.path_m() - path_at_mark;
  std::cerr << "knee_l:weak@0.3, 40..60 s: heading " << heading_at_mark * 180 / M_PI << " -> "
            << w.odometry.heading_rad() * 180 / M_PI << " deg; since the mark " << since->forward_m
            << " m, along the first heading " << forward << " m, path " << path << " m\n";
  EXPECT_GT(std::abs(heading_at_mark), 0.5) << "it had turned";
  EXPECT_GT(since->forward_m, forward + 0.1);
  EXPECT_LT(since->forward_m, path + 0.01);
  EXPECT_GT(since->forward_m, 0.5 * path);
  w.odometry.reset();
  w.run(0.1);
  EXPECT_FALSE(w.odometry.progress_since(mark).has_value()) << "a mark from before a reset";
}

// Damage the shipped walker keeps walking on (without falling: a fall's own travel, which
// SimTruth counts, is not walking and not counted; docs/daemon.md, "Odometry").
class DamagedWalker : public ::testing::TestWithParam<const char*> {};

TEST_P(DamagedWalker, For60SecondsWithin20Percent) {
  OdometryWalk w(daemon_test::walker());
  w.run(10);
  const double truth_at_fault = w.truth(), estimate_at_fault = w.estimate();
  w.twin.sim().inject(models::FaultSet::parse(GetParam()));
  w.run(50);
  std::cerr << "walker, " << GetParam() << " after 10 s, 60 s: " << w.report() << "\n";
  const double truth_after = w.truth() - truth_at_fault, estimate_after = w.estimate() - estimate_at_fault;
  std::cerr << "  after the fault: truth " << truth_after << " m, estimate " << estimate_after << " m\n";
  ASSERT_EQ(w.twin.sim().truth().falls, 0) << "the damaged walker walked on";
  ASSERT_GT(w.truth(), 0.2) << "the walker walked";
  EXPECT_LT(w.error(), 0.20) << w.report();
  EXPECT_EQ(w.odometry.status().suspensions, 0u);
}

INSTANTIATE_TEST_SUITE_P(Faults, DamagedWalker,
                         ::testing::Values("knee_l:weak@0.3", "hip_pitch_r:weak@0.3"),
                         [](const ::testing::TestParamInfo<const char*>& info) {
                           std::string name = info.param;
                           for (char& c : name)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return name;
                         });

// With knee_l locked the walker curves back on itself (0.6 m forward at 20 s, 0.26 m at
// 60 s on a path of 3.8 m): the forward total is small, so its error is bounded in metres.
TEST(Odometry, TheWalkerCurvingBackWithALockedKneeWithin10Centimetres) {
  OdometryWalk w(daemon_test::walker());
  w.run(10);
  w.twin.sim().inject(models::FaultSet::parse("knee_l:locked"));
  w.run(10);
  const double truth_at_20 = w.truth();
  EXPECT_NEAR(w.estimate(), truth_at_20, 0.2 * truth_at_20) << w.report();
  w.run(40);
  std::cerr << "walker, knee_l:locked after 10 s, 60 s: " << w.report() << "\n";
  ASSERT_EQ(w.twin.sim().truth().falls, 0);
  EXPECT_GT(w.odometry.path_m(), 3.0) << "it walked";
  EXPECT_NEAR(w.estimate(), w.truth(), 0.10) << w.report();
}

// The walker evolved for a locked knee (issue 12's repertoire), on its body for 60 s.
TEST(Odometry, TheLockedKneesWalkerFor60SecondsWithin20Percent) {
  OdometryWalk w(daemon_test::default_controller(REGAIT_SOURCE_DIR "/tests/daemon/data/knee_l_locked_walker.genome"));
  w.twin.sim().inject(models::FaultSet::parse("knee_l:locked@101"));
  w.run(60);
  std::cerr << "knee walker, knee_l:locked@101, 60 s: " << w.report() << "\n";
  ASSERT_GT(w.truth(), 0.5) << "it walked";
  EXPECT_LT(w.error(), 0.20) << w.report();
}

// One controller, then another from tick `switch_tick` on (started from the start pose,
// as a deployment is): a swap in the test's own thread.
class SwitchingController final : public evolution::Controller {
 public:
  SwitchingController(std::unique_ptr<evolution::Controller> first, std::unique_ptr<evolution::Controller> second,
                      int switch_tick)
      : first_(std::move(first)), second_(std::move(second)), switch_tick_(switch_tick) {}
  void reset(const evolution::JointUnits& start) noexcept override {
    start_ = start;
    active()->reset(start);
  }
  void step(const evolution::JointUnits& measured, evolution::ServoTargets& targets) noexcept override {
    if (++ticks_ == switch_tick_) second_->reset(start_);
    active()->step(measured, targets);
  }

 private:
  evolution::Controller* active() noexcept { return ticks_ >= switch_tick_ ? second_.get() : first_.get(); }
  std::unique_ptr<evolution::Controller> first_, second_;
  int switch_tick_, ticks_ = 0;
  evolution::JointUnits start_{};
};

std::unique_ptr<evolution::Controller> vrm(const daemon::DeployedController& c) {
  return std::make_unique<evolution::VrmController>(c.program, c.settings, c.mirror);
}

// make run's fault: the walker walks 20 s, knee_l locks where it stands and fells it; from
// the tick after the diagnosis (21.4 s) the repertoire's answer, the knee walker's mirror
// image, runs: once stood up it shuffles on, both feet down most of the time.
TEST(Odometry, MakeRunsLockedKneeAfterTheFallWithin20Percent) {
  const auto knee = evolution::load_genome_file(REGAIT_SOURCE_DIR "/tests/daemon/data/knee_l_locked_walker.genome");
  const auto image = evolution::mirror_image(knee, sim::joint_layout(*elvina()));
  ASSERT_TRUE(image.has_value());
  const daemon::DeployedController answer(*image, sim::run_preset("default").evaluation, sim::joint_layout(*elvina()));
  OdometryWalk w(std::make_unique<SwitchingController>(vrm(daemon_test::walker()), vrm(answer), 2676));
  w.run(20);
  w.twin.sim().inject(models::FaultSet::parse("knee_l:locked"));
  w.run(10);
  const double truth_at_30 = w.truth(), estimate_at_30 = w.estimate();
  w.run(60);
  const double truth_after = w.truth() - truth_at_30, estimate_after = w.estimate() - estimate_at_30;
  std::cerr << "make run's knee, 90 s: " << w.report() << "\n  30..90 s: truth " << truth_after << " m, estimate "
            << estimate_after << " m\n";
  ASSERT_EQ(w.twin.sim().truth().falls, 1) << "the lock's fall, then the shuffle";
  // 1.16 m: the stand-up keeps the knee jammed where it locked (SimState::stand_up; it
  // used to come back locked at the start pose's 96 units, where the answer shuffled 2 m)
  ASSERT_GT(truth_after, 1.0) << "it walked on";
  EXPECT_LT(w.error(), 0.20) << w.report();
  EXPECT_NEAR(estimate_after, truth_after, 0.2 * truth_after);
}

TEST(Odometry, TheStaticGaitFor60SecondsWithin20Percent) {
  OdometryWalk w(static_gait());
  w.run(60);
  std::cerr << "static gait, 60 s: " << w.report() << "\n";
  ASSERT_GT(w.truth(), 0.2) << "the gait walked";
  EXPECT_LT(w.error(), 0.20) << w.report();
}

TEST(Odometry, ARobotStandingStillMovesLessThan2CentimetresIn30Seconds) {
  OdometryWalk w(nullptr);  // no controller: the stand pose held
  w.run(30);
  std::cerr << "standing, 30 s: " << w.report() << "\n";
  EXPECT_LT(std::abs(w.truth()), 0.01) << "the robot stood";
  EXPECT_LT(std::abs(w.estimate()), 0.02) << w.report();
  EXPECT_LT(w.odometry.path_m(), 0.02);
  EXPECT_LT(std::abs(w.odometry.heading_rad()), 0.02);
  EXPECT_TRUE(w.odometry.status().tracking);
}

TEST(Odometry, AFallAndTheStandUpAreNotCountedAndTheWalkingAfterIs) {
  OdometryWalk w(daemon_test::walker());
  w.run(10);
  const double truth_before = w.truth(), estimate_before = w.estimate();
  w.twin.sim().inject(models::FaultSet::parse("knee_l:limp;knee_r:limp"));  // it topples
  w.run(5);
  ASSERT_GE(w.twin.sim().truth().falls, 1) << "the robot fell";
  w.twin.sim().clear_all();
  w.run(5);  // stood up by the SimHal, the controller started afresh
  const daemon::OdometryStatus fallen = w.odometry.status();
  std::cerr << "walker, both knees limp for 5 s: " << w.report() << ", largest change in a tick " << w.max_tick_change_m
            << " m\n";
  EXPECT_GE(fallen.suspensions, static_cast<std::uint64_t>(w.twin.sim().truth().falls)) << "every fall was seen";
  EXPECT_LT(w.max_tick_change_m, 0.02) << "m in one tick: a stand-up's jump back to the start pose was counted";
  // the torso's travel while it toppled counts until the tilt passes 60 degrees; the
  // rest of the fall, which the truth counts, does not
  const double truth_fall = w.truth() - truth_before, estimate_fall = w.estimate() - estimate_before;
  std::cerr << "  falls: truth " << truth_fall << " m, estimate " << estimate_fall << " m\n";
  EXPECT_LE(std::abs(estimate_fall), std::abs(truth_fall) + 0.05);
  // walking again, tracked again
  const double truth_resumed = w.truth(), estimate_resumed = w.estimate();
  w.run(20);
  const double truth_walk = w.truth() - truth_resumed, estimate_walk = w.estimate() - estimate_resumed;
  std::cerr << "  20 s after: truth " << truth_walk << " m, estimate " << estimate_walk << " m, " << w.report() << "\n";
  ASSERT_GT(truth_walk, 0.5) << "it walked again";
  EXPECT_NEAR(estimate_walk, truth_walk, 0.2 * truth_walk);
  EXPECT_TRUE(w.odometry.status().tracking);
}

// ---- the estimate's bookkeeping, on frames made by hand -------------------------------

// A robot in the start pose, both feet down, upright; `t` its tick.
hal::Frame standing_frame(std::uint64_t t) {
  hal::Frame f;
  f.sequence = t + 1;
  f.timestamp_ns = static_cast<std::int64_t>(t) * 8'000'000;
  const auto pose = sim::start_pose(*elvina());
  for (int j = 0; j < hal::kJointCount; ++j) f.joints[j].position_units = pose[j];
  f.imu.present = true;
  f.foot_count = 2;
  f.foot_contact = {true, true, false, false};
  return f;
}

TEST(Odometry, TheHistoryGivesTheProgressOfTheLastSecondsAndResetStartsAfresh) {
  daemon::Odometry odometry(elvina());
  EXPECT_FALSE(odometry.progress_over(1).has_value()) << "no frame yet";
  const hal::Command command;
  for (std::uint64_t t = 0; t < 5 * kHz; ++t) odometry.observe(standing_frame(t), command);
  EXPECT_NEAR(odometry.forward_m(), 0, 1e-9);
  const auto p = odometry.progress_over(2);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->seconds, 2, 0.11);
  EXPECT_NEAR(p->forward_m, 0, 1e-9);
  EXPECT_FALSE(odometry.progress_over(6).has_value()) << "older than the history";
  EXPECT_FALSE(odometry.progress_over(-1).has_value());
  odometry.reset();
  EXPECT_EQ(odometry.status().frames, 5u * kHz) << "reset takes effect at the next frame";
  odometry.observe(standing_frame(5 * kHz), command);
  EXPECT_EQ(odometry.status().frames, 1u);
  EXPECT_FALSE(odometry.progress_over(1).has_value()) << "the history went with the reset";
  EXPECT_TRUE(odometry.progress_over(0).has_value());
}

TEST(Odometry, ALiftedOrTiltedRobotIsNotTrackedUntilItStandsAgain) {
  daemon::Odometry odometry(elvina());
  const hal::Command command;
  std::uint64_t t = 0;
  for (; t < kHz; ++t) odometry.observe(standing_frame(t), command);
  EXPECT_TRUE(odometry.status().tracking);
  EXPECT_EQ(odometry.status().stance_foot, 0) << "both down from the start: the first foot";
  hal::Frame lifted = standing_frame(t);
  lifted.foot_contact = {false, false, false, false};
  for (int k = 0; k < 10; ++k, ++t) {
    lifted.timestamp_ns = static_cast<std::int64_t>(t) * 8'000'000;
    odometry.observe(lifted, command);
  }
  EXPECT_FALSE(odometry.status().tracking) << "no foot down";
  EXPECT_EQ(odometry.status().suspensions, 1u);
  hal::Frame fallen = standing_frame(t++);
  fallen.imu.orientation[1] = 1.3;  // pitched 75 degrees
  odometry.observe(fallen, command);
  EXPECT_FALSE(odometry.status().tracking);
  const int resume = odometry.config().resume_ticks;
  for (int k = 0; k < resume - 1; ++k) odometry.observe(standing_frame(t++), command);
  EXPECT_FALSE(odometry.status().tracking) << "not yet standing long enough";
  odometry.observe(standing_frame(t++), command);
  EXPECT_TRUE(odometry.status().tracking);
  EXPECT_NEAR(odometry.forward_m(), 0, 1e-9);
}

TEST(Odometry, ARobotWithoutAnImuHasNoEstimate) {
  models::RobotModel model = *elvina();
  model.sensors.imu.reset();
  EXPECT_THROW(daemon::Odometry(std::make_shared<const models::RobotModel>(model)), std::invalid_argument);
  daemon::Odometry odometry(elvina());
  hal::Frame f = standing_frame(0);
  f.imu.present = false;
  odometry.observe(f, {});
  EXPECT_FALSE(odometry.status().tracking);
}

// ---- the chain the daemon hangs the detector and the odometry on -------------------------

struct Counter final : daemon::FrameObserver {
  int seen = 0;
  std::uint64_t last = 0;
  void observe(const hal::Frame& frame, const hal::Command&) noexcept override {
    ++seen;
    last = frame.sequence;
  }
};

TEST(ObserverChain, EveryObserverSeesEveryFrameAndTheCapacityIsFixed) {
  Counter a, b;
  daemon::ObserverChain chain{&a, nullptr, &b};
  EXPECT_EQ(chain.size(), 2);
  hal::Frame f;
  f.sequence = 7;
  chain.observe(f, {});
  chain.observe(f, {});
  EXPECT_EQ(a.seen, 2);
  EXPECT_EQ(b.seen, 2);
  EXPECT_EQ(b.last, 7u);
  Counter c, d, e;
  chain.add(&c);
  chain.add(&d);
  EXPECT_THROW(chain.add(&e), std::length_error);
}

}  // namespace
