#include "daemon/detector.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <set>

#include "daemon/control_loop.hpp"
#include "evolution/variation.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon_test::Walk;

std::string describe(const Walk& w, const std::vector<daemon::DetectorEvent>& events) {
  std::string out;
  for (const auto& e : events)
    out += std::string(e.type == daemon::DetectorEvent::Type::diagnosed ? "+" : "-") +
           models::to_string(w.detector.fault_of(e)) + " " + w.detector.evidence_json(e) + "\n";
  return out;
}

TEST(Detector, HealthyWalkingForTenSimulatedMinutesGivesNoDiagnosis) {
  Walk w;
  const auto events = w.run(125 * 600);
  EXPECT_TRUE(events.empty()) << describe(w, events);
  EXPECT_GT(w.detector.judgements(), 2900u);
  EXPECT_GT(w.sim->truth().forward_m, 5.0) << "the gait walked";
}

struct Case {
  const char* fault;
  const char* expect_target;
  models::FaultKind kind;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.fault; }  // names the ctest cases

class DetectsInjectedFault : public ::testing::TestWithParam<Case> {};

TEST_P(DetectsInjectedFault, NamesTheJointAndKind) {
  const Case& c = GetParam();
  Walk w;
  ASSERT_TRUE(w.run(125 * 10).empty());
  w.sim->inject(models::FaultSet::parse(c.fault));
  const auto events = w.run(125 * 10);
  ASSERT_FALSE(events.empty()) << c.fault << ": nothing diagnosed";
  const auto& first = events.front();
  EXPECT_EQ(first.type, daemon::DetectorEvent::Type::diagnosed);
  const models::Fault f = w.detector.fault_of(first);
  EXPECT_EQ(f.target, c.expect_target) << describe(w, events);
  EXPECT_EQ(f.kind, c.kind) << describe(w, events);
  EXPECT_GE(first.confidence, 0.5);
  std::cerr << c.fault << " -> " << describe(w, events);
}

INSTANTIATE_TEST_SUITE_P(
    EachKindThreeJoints, DetectsInjectedFault,
    ::testing::Values(Case{"knee_l:locked", "knee_l", models::FaultKind::locked},
                      Case{"hip_pitch_r:locked", "hip_pitch_r", models::FaultKind::locked},
                      Case{"ankle_pitch_l:locked", "ankle_pitch_l", models::FaultKind::locked},
                      Case{"knee_r:limp", "knee_r", models::FaultKind::limp},
                      Case{"hip_pitch_l:limp", "hip_pitch_l", models::FaultKind::limp},
                      Case{"ankle_roll_r:limp", "ankle_roll_r", models::FaultKind::limp},
                      Case{"knee_l:weak@0.2", "knee_l", models::FaultKind::weak},
                      Case{"hip_roll_r:weak@0.2", "hip_roll_r", models::FaultKind::weak},
                      Case{"ankle_pitch_r:weak@0.3", "ankle_pitch_r", models::FaultKind::weak},
                      Case{"hip_pitch_l:weak@0.2", "hip_pitch_l", models::FaultKind::weak},
                      Case{"ankle_roll_l:weak@0.2", "ankle_roll_l", models::FaultKind::weak},
                      Case{"knee_l.position:sensor_dead", "knee_l.position", models::FaultKind::sensor_dead},
                      Case{"hip_roll_l.load:sensor_dead", "hip_roll_l.load", models::FaultKind::sensor_dead},
                      Case{"ankle_pitch_r.temperature:sensor_dead", "ankle_pitch_r.temperature",
                           models::FaultKind::sensor_dead},
                      Case{"knee_r.position:sensor_noise@4", "knee_r.position", models::FaultKind::sensor_noise},
                      Case{"hip_pitch_l.position:sensor_noise@4", "hip_pitch_l.position",
                           models::FaultKind::sensor_noise},
                      Case{"ankle_roll_l.position:sensor_noise@4", "ankle_roll_l.position",
                           models::FaultKind::sensor_noise}));

// A controller swapped in strains the servos for its first steps from wherever the robot
// was (make run: a false hip_pitch_l:weak 2.8 s after the repertoire's swap): weak is not
// judged for gait_settle_ticks after gait_changed(). The same weak knee as above is
// diagnosed within the 4 s without a swap, and after them with one.
TEST(Detector, WeakIsNotJudgedInTheFirstSecondsOfASwappedInController) {
  const auto weak_within = [](bool swapped, int ticks) {
    Walk w;
    EXPECT_TRUE(w.run(125 * 10).empty());
    w.sim->inject(models::FaultSet::parse("knee_l:weak@0.2"));
    if (swapped) w.detector.gait_changed();
    for (const auto& e : w.run(ticks))
      if (e.type == daemon::DetectorEvent::Type::diagnosed && e.kind == models::FaultKind::weak) return true;
    return false;
  };
  const int settle = daemon::DetectorConfig{}.gait_settle_ticks;
  EXPECT_TRUE(weak_within(false, settle - 25)) << "without a swap: within the settling time";
  EXPECT_FALSE(weak_within(true, settle - 25)) << "a swap: not while it settles";
  EXPECT_TRUE(weak_within(true, settle + 125 * 4)) << "and after";
}

// A servo whose torque goes off in the window (an overload shutdown, rebooted by the
// bus HAL: seen through the bus emulator as a locked knee read as a weak knee and a weak
// hip) explains strain in the others: weak waits for a window without one. The same weak
// knee as above, hip_pitch_r reporting its torque off for a tick every half second.
TEST(Detector, WeakIsNotJudgedWhileAServosTorqueIsOff) {
  const auto weak_diagnosed = [](bool shutdowns) {
    Walk w;
    EXPECT_TRUE(w.run(125 * 10).empty());
    w.sim->inject(models::FaultSet::parse("knee_l:weak@0.2"));
    for (const auto& e : w.run(125 * 8, [&](int t, hal::Frame& frame) {
           if (shutdowns && t % 60 == 0) frame.joints[6].errors |= hal::kJointTorqueOff;  // hip_pitch_r
         }))
      if (e.type == daemon::DetectorEvent::Type::diagnosed && e.kind == models::FaultKind::weak) return true;
    return false;
  };
  EXPECT_TRUE(weak_diagnosed(false));
  EXPECT_FALSE(weak_diagnosed(true));
}

// Doctored frames for the joint-kind tests below: 16 s of the static gait, knee_l stuck
// at 100 units (a live sensor's noise) from 6 s, its load `first` until 10 s, then `then`.
// Returns knee_l's limp/locked/weak events ("+limp", "-limp", ...), oldest first.
std::vector<std::string> stuck_knee_events(Walk& w, double first, double then) {
  const int knee = 2;  // knee_l
  const auto events = w.run(125 * 16, [&](int t, hal::Frame& frame) {
    if (t < 125 * 6) return;
    frame.joints[knee].position_units = 100 + 0.05 * std::sin(t);
    frame.joints[knee].load = (t < 125 * 10 ? first : then) + 0.001 * std::cos(t);
  });
  std::vector<std::string> out;
  for (const auto& e : events)
    if (e.target == knee && e.kind != models::FaultKind::offset && e.kind != models::FaultKind::drift)
      out.push_back((e.type == daemon::DetectorEvent::Type::diagnosed ? "+" : "-") +
                    std::string(models::fault_kind_name(e.kind)));
  return out;
}

// A joint is one of limp, locked and weak: a newer diagnosis of one joint supersedes an
// older one of another kind at once, the older cleared before the newer is diagnosed, so
// the supervisor never meets a contradictory body condition. (The recovery test's knee
// swinger with a locked knee, on a loaded machine, was once diagnosed limp and half a
// second later locked, and both stood until the limp verdict cleared.) Doctored frames:
// knee_l stops following, first with no load (limp), then pushing (locked).
TEST(Detector, ANewerJointDiagnosisSupersedesAnotherKindAtOnce) {
  Walk w;
  const auto knee_events = stuck_knee_events(w, 0.0, 0.5);
  std::set<std::string> open;
  for (const auto& e : knee_events) {
    if (e[0] == '+') open.insert(e.substr(1));
    else open.erase(e.substr(1));
    EXPECT_LE(open.size(), 1u) << ::testing::PrintToString(knee_events);
  }
  EXPECT_EQ(knee_events, (std::vector<std::string>{"+limp", "-limp", "+locked"}));
}

// A locked joint that the controller then commands near where it is stuck pushes little:
// that is no limp joint (a limp one moves). Seen in the recovery bench: a genome deployed
// for a locked knee left it alone, the knee was diagnosed limp, and the recovery started
// again for the wrong body. Doctored frames: knee_l stuck at 100 units pushing, then not.
TEST(Detector, ALockedJointThatStopsPushingStaysLocked) {
  Walk w;
  EXPECT_EQ(stuck_knee_events(w, 0.5, 0.0), (std::vector<std::string>{"+locked"}));
}

// Offset and drift, from the body's attitude (docs/daemon.md, "Offset and drift"). The
// tilt residual names the leg and the axis (roll or pitch); the joints of one leg that
// turn about the same axis tilt the torso alike, so the diagnosis names that chain's
// joint nearest the foot (ankle_roll_*, ankle_pitch_*): right joint for an ankle, right
// leg and axis for a hip or knee. The static gait falls within seconds of most offsets
// (it is that sensitive), so the cases are those it survives long enough to be judged;
// the edge walker keeps walking on most, and its ankle offsets are named exactly.
// docs/daemon.md has both matrices, misses and misattributions included.
struct OffsetCase {
  const char* fault;
  const char* expect_target;  // the joint the diagnosis names
  int sign;                   // of the estimated offset
  Walk::Gait gait = Walk::Gait::static_gait;
};

void PrintTo(const OffsetCase& c, std::ostream* os) {
  *os << c.fault << (c.gait == Walk::Gait::static_gait ? "" : " (edge walker)");
}

class DetectsOffset : public ::testing::TestWithParam<OffsetCase> {};

TEST_P(DetectsOffset, NamesTheLegAxisAndKind) {
  const OffsetCase& c = GetParam();
  Walk w({}, c.gait);
  ASSERT_TRUE(w.run(125 * 10).empty());
  // healthy: the static gait's residual is a few mrad; the edge walker's roll wanders by
  // 0.008 rad (one sd) about its profile
  const double healthy = c.gait == Walk::Gait::static_gait ? 0.01 : 0.03;
  for (int f = 0; f < 2; ++f) {
    const auto t = w.detector.tilt_residual(f);
    EXPECT_LT(std::abs(t.roll), healthy) << "healthy, foot " << f;
    EXPECT_LT(std::abs(t.pitch), healthy) << "healthy, foot " << f;
    EXPECT_GT(t.ticks, 70) << "single support of foot " << f;
  }
  w.sim->inject(models::FaultSet::parse(c.fault));
  const auto events = w.run(125 * 10);
  ASSERT_FALSE(events.empty()) << c.fault << ": nothing diagnosed";
  const auto& first = events.front();
  EXPECT_EQ(first.type, daemon::DetectorEvent::Type::diagnosed);
  const models::Fault f = w.detector.fault_of(first);
  EXPECT_EQ(f.target, c.expect_target) << describe(w, events);
  EXPECT_EQ(f.kind, models::FaultKind::offset) << describe(w, events);
  ASSERT_EQ(f.params.size(), 1u);
  EXPECT_EQ(f.params[0] > 0 ? 1 : -1, c.sign) << describe(w, events);
  EXPECT_GE(first.confidence, 0.5);
  std::cerr << c.fault << " -> " << describe(w, events);
}

INSTANTIATE_TEST_SUITE_P(
    Joints, DetectsOffset,
    ::testing::Values(OffsetCase{"ankle_pitch_l:offset@8", "ankle_pitch_l", 1},
                      OffsetCase{"hip_pitch_r:offset@-20", "ankle_pitch_r", -1},
                      OffsetCase{"hip_pitch_r:offset@8", "ankle_pitch_r", 1},
                      OffsetCase{"knee_r:offset@8", "ankle_pitch_r", 1},
                      OffsetCase{"knee_l:offset@-8", "ankle_pitch_l", -1},
                      OffsetCase{"hip_pitch_l:offset@-8", "ankle_pitch_l", -1},
                      OffsetCase{"hip_roll_r:offset@-20", "ankle_roll_r", -1},
                      OffsetCase{"hip_roll_r:offset@-8", "ankle_roll_r", -1}));

constexpr auto kWalker = Walk::Gait::edge_walker;
INSTANTIATE_TEST_SUITE_P(
    TheEdgeWalker, DetectsOffset,
    ::testing::Values(OffsetCase{"ankle_roll_l:offset@-6", "ankle_roll_l", -1, kWalker},
                      OffsetCase{"ankle_roll_l:offset@12", "ankle_roll_l", 1, kWalker},
                      OffsetCase{"ankle_roll_r:offset@6", "ankle_roll_r", 1, kWalker},
                      OffsetCase{"ankle_pitch_l:offset@-12", "ankle_pitch_l", -1, kWalker},
                      OffsetCase{"ankle_pitch_r:offset@6", "ankle_pitch_r", 1, kWalker},
                      OffsetCase{"hip_roll_r:offset@-12", "ankle_roll_r", -1, kWalker},
                      OffsetCase{"knee_l:offset@-6", "ankle_pitch_l", -1, kWalker}));

// The walker shipped before the current one (tests/daemon/data/edge_walker.genome)
// stands on an edge of its stance foot: a roll residual of about 0.025 rad, opposite on
// the two feet, every step. Its tilt profile (daemon/tilt_profile.hpp) measures that, and
// judged against it ten minutes of it give no diagnosis (without it, a false
// ankle_roll_l:offset@-4 came after 7.5 minutes). The walker the daemon runs now (the
// shipped starting genome) must not cry wolf either.
TEST(Detector, TheEdgeWalkersTiltProfileIsItsEdgeStance) {
  const daemon::TiltProfile p = daemon::simulate_tilt_profile(daemon_test::elvina(), daemon_test::edge_walker(), {});
  EXPECT_LT(p.roll[0], -0.015);
  EXPECT_GT(p.roll[1], 0.015);
  for (int f = 0; f < 2; ++f) EXPECT_LT(std::abs(p.pitch[f]), 0.005) << "foot " << f;
}

// One test per walker: ten simulated minutes each, the suite's longest tests, so that
// each has its own time limit and ctest -j runs them side by side.
class TheWalkersForTenSimulatedMinutes : public ::testing::TestWithParam<Walk::Gait> {};

TEST_P(TheWalkersForTenSimulatedMinutes, GiveNoDiagnosis) {
  Walk w({}, GetParam());
  const auto events = w.run(125 * 600);
  EXPECT_TRUE(events.empty()) << describe(w, events);
  EXPECT_GT(w.detector.judgements(), 2900u);
  EXPECT_EQ(w.sim->truth().falls, 0);
}

INSTANTIATE_TEST_SUITE_P(Detector, TheWalkersForTenSimulatedMinutes,
                         ::testing::Values(Walk::Gait::walker, Walk::Gait::edge_walker),
                         [](const ::testing::TestParamInfo<Walk::Gait>& info) {
                           return std::string(info.param == Walk::Gait::walker ? "start_genome" : "edge_walker");
                         });

// A gait deployed mid-walk stands as it does on the robot, which its simulated profile
// need not show (a recovery stander for a locked knee leaned on a foot edge and was
// diagnosed an ankle offset). After expect_tilt its residual is measured on the robot
// and expected: doctored frames lean the right stance 0.06 rad in pitch from the moment a
// new gait is deployed; the same lean without a deployment is an offset.
TEST(DetectsOffset, ANewGaitsOwnLeanIsNoOffset) {
  for (const bool deployed : {true, false}) {
    Walk w({}, Walk::Gait::walker);
    ASSERT_TRUE(w.run(125 * 10).empty());
    if (deployed) w.detector.expect_tilt(daemon::simulate_tilt_profile(daemon_test::elvina(), daemon_test::walker(), {}));
    auto events = w.run(125 * 30, [](int, hal::Frame& frame) {
      if (frame.foot_contact[1] && !frame.foot_contact[0]) frame.imu.orientation[1] += 0.06;
    });
    std::erase_if(events, [](const daemon::DetectorEvent& e) {
      return e.kind != models::FaultKind::offset && e.kind != models::FaultKind::drift;
    });
    if (deployed) {
      EXPECT_TRUE(events.empty()) << describe(w, events);
    } else {
      ASSERT_FALSE(events.empty()) << "the lean is an offset's signature";
      EXPECT_EQ(w.detector.fault_of(events.front()).target, "ankle_pitch_r") << describe(w, events);
    }
  }
}

// A tilt every leg shares (here: the IMU reads 0.1 rad more pitch than the body has, as
// if mounted askew) is no leg's offset.
TEST(DetectsOffset, ATiltBothLegsShareIsNoOffset) {
  Walk w;
  const auto events = w.run(125 * 30, [](int, hal::Frame& frame) { frame.imu.orientation[1] += 0.1; });
  EXPECT_TRUE(events.empty()) << describe(w, events);
  EXPECT_NEAR(w.detector.tilt_residual(0).pitch, 0.1, 0.02);
  EXPECT_NEAR(w.detector.tilt_residual(1).pitch, 0.1, 0.02);
}

}  // namespace

namespace {

// Drift is an offset that grows with the servo's temperature. Elvina's servos hardly
// heat in the static gait (< 1 °C in minutes), and a real drift fault large enough to see
// topples that gait before the temperature moves, so the decision between offset and
// drift is tested on frames doctored the way a drifting right ankle-pitch servo would
// show: its reported temperature climbs 6 °C over 2 minutes, and the torso's pitch in
// the right leg's single support is off by 0.02 rad per °C of it. Without the climb the
// same residual is an offset.
std::vector<daemon::DetectorEvent> walk_doctored(Walk& w, int ticks, bool heating) {
  const int ankle = 8;  // ankle_pitch_r
  const double ambient = daemon_test::elvina()->world.ambient_c;
  return w.run(ticks, [&](int t, hal::Frame& frame) {
    const double rise = heating ? 6.0 * t / ticks : 4.0;
    frame.joints[ankle].temperature_c = ambient + rise + (frame.joints[ankle].temperature_c - ambient) * 0.1;
    if (frame.foot_contact[1] && !frame.foot_contact[0] && t > 125 * 10) frame.imu.orientation[1] += 0.02 * rise;
  });
}

TEST(DetectsDrift, AResidualThatFollowsTheTemperatureIsDrift) {
  Walk w;
  const auto events = walk_doctored(w, 125 * 120, true);
  ASSERT_FALSE(events.empty()) << "nothing diagnosed";
  const models::Fault f = w.detector.fault_of(events.front());
  EXPECT_EQ(models::to_string(f).substr(0, 19), "ankle_pitch_r:drift") << describe(w, events);
  ASSERT_EQ(f.params.size(), 1u);
  // the pitch residual is -direction * rad_per_unit * units: 0.02 rad/°C is -1.6 units/°C
  EXPECT_NEAR(f.params[0], -0.02 / 0.01232, 0.3) << describe(w, events);
  std::cerr << describe(w, events);
}

TEST(DetectsDrift, TheSameResidualAtASteadyTemperatureIsAnOffset) {
  Walk w;
  const auto events = walk_doctored(w, 125 * 120, false);
  ASSERT_FALSE(events.empty()) << "nothing diagnosed";
  const models::Fault f = w.detector.fault_of(events.front());
  EXPECT_EQ(f.target, "ankle_pitch_r") << describe(w, events);
  EXPECT_EQ(f.kind, models::FaultKind::offset) << describe(w, events);
  ASSERT_EQ(f.params.size(), 1u);
  EXPECT_NEAR(f.params[0], -0.08 / 0.01232, 1.5) << describe(w, events);
}


// Injected into the SimHal mid-walk, with the walker the daemon runs: its servos heat (an
// ankle pitch servo +5 °C in the first minute), a drift's residual climbs with the
// temperature, and the detector tells that ramp from an offset's step (docs/daemon.md,
// "Offset and drift"). The cases: five different joints, each named exactly, with the
// sign and about the size of the drift coefficient. (Pitch drifts of a hip or knee are
// mostly named on another joint of their chain: the servos of a leg heat much alike.)
struct DriftCase {
  const char* fault;
  double units_per_c;
};

void PrintTo(const DriftCase& c, std::ostream* os) { *os << c.fault; }

class DetectsInjectedDrift : public ::testing::TestWithParam<DriftCase> {};

TEST_P(DetectsInjectedDrift, NamesTheJointKindAndCoefficient) {
  const DriftCase& c = GetParam();
  Walk w({}, Walk::Gait::walker);
  ASSERT_TRUE(w.run(125 * 10).empty());
  const models::FaultSet injected = models::FaultSet::parse(c.fault);
  w.sim->inject(injected);
  const auto events = w.run(125 * 100);
  ASSERT_FALSE(events.empty()) << c.fault << ": nothing diagnosed";
  const models::Fault f = w.detector.fault_of(events.front());
  EXPECT_EQ(events.front().type, daemon::DetectorEvent::Type::diagnosed);
  EXPECT_EQ(f.target, injected.faults().front().target) << describe(w, events);
  EXPECT_EQ(f.kind, models::FaultKind::drift) << describe(w, events);
  ASSERT_EQ(f.params.size(), 1u);
  EXPECT_NEAR(f.params[0], c.units_per_c, 0.3) << describe(w, events);
  EXPECT_GE(events.front().confidence, 0.5);
  std::cerr << c.fault << " -> " << describe(w, events);
}

INSTANTIATE_TEST_SUITE_P(FiveJoints, DetectsInjectedDrift,
                         ::testing::Values(DriftCase{"ankle_pitch_l:drift@0.5", 0.5},
                                           DriftCase{"ankle_pitch_r:drift@-1", -1},
                                           DriftCase{"hip_roll_l:drift@1", 1},
                                           DriftCase{"hip_roll_r:drift@-0.5", -0.5},
                                           DriftCase{"knee_r:drift@1", 1}));

}  // namespace

namespace {

// The placeholder genome shipped before the walker (tests/daemon/data/splayed.genome, run
// with the controller settings it was evolved with: no clock, no mirror, no flat feet, 24
// units per register) stands with its legs splayed, both feet on their edges (tilt
// residuals of -0.17 and -0.72 rad): not flat, so no prediction holds, and that is no
// offset. (An early version of the detector said ankle_roll_r:offset@58 here.)
TEST(DetectsOffset, FeetOnTheirEdgesAreNoOffset) {
  const evolution::VrmSettings settings{.transition_ticks = 24,
                                        .inputs = evolution::ControllerInputs::commanded,
                                        .origin = evolution::StateOrigin::start_pose,
                                        .units_per_register = 24,
                                        .clock_period = 0,
                                        .mirror = false,
                                        .flat_feet = false};
  // its single support is in the first seconds, while it spreads its legs: watched from 1 s
  daemon::DetectorConfig config;
  config.tilt_upright_settle_ticks = 125;
  Walk w(config, std::make_unique<evolution::VrmController>(
                     std::make_shared<const evolution::Program>(
                         evolution::load_genome_file(REGAIT_SOURCE_DIR "/tests/daemon/data/splayed.genome")),
                     settings));
  double max_residual = 0;
  const std::vector<daemon::DetectorEvent> events =
      w.run(125 * 60, {}, [&](const hal::Frame&, const hal::Command&) {
        max_residual = std::max(max_residual, std::abs(w.detector.tilt_residual(1).roll));
      });
  for (const auto& e : events) {
    EXPECT_NE(e.kind, models::FaultKind::offset) << describe(w, {e});
    EXPECT_NE(e.kind, models::FaultKind::drift) << describe(w, {e});
  }
  EXPECT_GT(max_residual, 0.3) << "the feet are not flat";
}

}  // namespace

namespace {

// A healthy light joint swung faster than its servo can follow trails its command at low
// load; compared with the command tick by tick that looked limp (seen in the daemon:
// shoulder_r:limp after a hot swap). The detector compares the reading with where the
// model's servo (P gain, speed limit) would be.
// The static gait with shoulder_r swung by 60 units every 20 ticks.
class ArmSwinger final : public evolution::Controller {
 public:
  ArmSwinger() : gait_(evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait")) {}
  void reset(const evolution::JointUnits& start) noexcept override {
    gait_.reset(start);
    t_ = 0;
  }
  void step(const evolution::JointUnits& measured, evolution::ServoTargets& targets) noexcept override {
    gait_.step(measured, targets);
    targets[11] = (t_++ / 20) % 2 ? 158 : 98;
  }

 private:
  evolution::GaitController gait_;
  int t_ = 0;
};

TEST(Detector, ALaggingLightJointIsNotLimp) {
  Walk w({}, std::make_unique<ArmSwinger>());
  double raw_error = 0;
  int n = 0, t = 0;
  const auto events = w.run(125 * 60, {}, [&](const hal::Frame& frame, const hal::Command& last) {
    if (t++ > 250) {
      raw_error += std::abs(frame.joints[11].position_units - last.targets[11]);
      ++n;
    }
  });
  EXPECT_GT(raw_error / n, 8.0) << "the arm trails the raw command by more than the limp threshold";
  EXPECT_TRUE(events.empty()) << describe(w, events);
}

}  // namespace

// A servo in its thermal shutdown is limp until it cools and works again: no fault of the
// body (seen in the daemon: a recovery genome loaded hip_pitch_r for minutes, the hip was
// diagnosed limp, and the daemon kept the damaged body's genome long after the servo was
// back). The detector says which servos report it, and diagnoses nothing for them.
// Doctored frames: the static gait, knee_l shut down (its reading stuck, no load, the
// overheated bit) from 6 s to 12 s, then the gait as it was.
TEST(Detector, AServoInThermalShutdownIsNoLimpJoint) {
  Walk w;
  const int knee = 2;  // knee_l
  std::uint32_t seen = 0;
  const auto events = w.run(
      125 * 20,
      [&](int t, hal::Frame& frame) {
        if (t < 125 * 6 || t >= 125 * 12) return;
        frame.joints[knee].position_units = 100 + 0.05 * std::sin(t);
        frame.joints[knee].load = 0.001 * std::cos(t);
        frame.joints[knee].errors |= hal::kJointOverheated;
      },
      [&](const hal::Frame&, const hal::Command&) { seen |= w.detector.overheated_joints(); });
  EXPECT_TRUE(events.empty()) << describe(w, events);
  EXPECT_EQ(seen, 1u << knee) << "the shut-down knee, and no other joint, reported overheated";
  EXPECT_EQ(w.detector.overheated_joints(), 0u) << "cooled: the knee follows again";

  // Without the overheated bit the same frames are a limp knee: the detector judges them.
  Walk plain;
  const auto limp = plain.run(125 * 20, [&](int t, hal::Frame& frame) {
    if (t < 125 * 6 || t >= 125 * 12) return;
    frame.joints[knee].position_units = 100 + 0.05 * std::sin(t);
    frame.joints[knee].load = 0.001 * std::cos(t);
  });
  ASSERT_FALSE(limp.empty());
  EXPECT_EQ(models::to_string(plain.detector.fault_of(limp.front())), "knee_l:limp") << describe(plain, limp);
}

// The same through the simulated servos' own heating: a random program (seed 14 of the
// default evolution settings) strains hip_pitch_l until its thermal protection shuts it
// down, about 70 s in; the robot does not fall. Nothing is diagnosed limp.
TEST(Detector, AHipOverheatedByItsGenomeIsNoLimpJoint) {
  evolution::Rng rng(14);
  const daemon::DeployedController strainer(evolution::random_genome(rng, evolution::EvolutionConfig{}),
                                            sim::run_preset("default").evaluation,
                                            sim::joint_layout(*daemon_test::elvina()));
  Walk w({}, strainer);
  std::uint32_t seen = 0;
  const auto events = w.run(125 * 90, {}, [&](const hal::Frame&, const hal::Command&) {
    seen |= w.detector.overheated_joints();
  });
  ASSERT_NE(seen & (1u << 1), 0u) << "hip_pitch_l did not overheat: the test's premise is gone";
  EXPECT_EQ(w.sim->truth().falls, 0u);
  for (const auto& e : events)
    EXPECT_NE(e.kind, models::FaultKind::limp) << describe(w, events);
}
