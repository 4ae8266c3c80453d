// The offset probe (daemon/offset_probe.hpp) on a real SimHal: a servo that reaches its
// command + 20 is found by standing (or, on a body the robot cannot stand on, by the way it
// tips after a stand-up), named to the unit and corrected in the HAL, so the walker walks
// again; an intact robot is left alone, and a body that is
// not an offset (a weak servo) keeps no correction.
#include "daemon/offset_probe.hpp"

#include <gtest/gtest.h>

#include "hal/sim_hal.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon_test::elvina;

daemon::OffsetProbeConfig probe_config() { return {}; }

// One predictor for the file: its predictions are the same for every test (cached).
daemon::StancePredictor& predictor() {
  static daemon::StancePredictor p(elvina(), probe_config());
  return p;
}

struct Robot {
  explicit Robot(const char* faults) : sim(new hal::SimHal(elvina())), hardware(std::unique_ptr<hal::Backend>(sim)) {
    if (*faults) sim->inject(models::FaultSet::parse(faults));
    daemon::TrialConfig c;
    c.time_scale = 0;
    c.settle_ticks = probe_config().settle_ticks;
    trials.emplace(hardware, elvina(), c, sim);
  }
  daemon::ProbeResult probe() { return daemon::probe_offsets(*trials, hardware, predictor(), probe_config()); }
  // The walker's 20-s trial on this robot, measured by its own odometry.
  daemon::TrialReport walk() {
    evolution::VrmController controller(daemon_test::walker().program, daemon_test::walker().settings,
                                        daemon_test::walker().mirror);
    return trials->run(controller);
  }
  hal::SimHal* sim;  // owned by hardware
  hal::HardwareComponent hardware;
  std::optional<daemon::RobotTrials> trials;
};

TEST(OffsetProbe, FindsTheJointAndItsUnitsAndCorrectsTheHal) {
  for (const auto& [spec, joint, units] : {std::tuple{"knee_l:offset@20", "knee_l", 20},
                                           std::tuple{"hip_roll_r:offset@-20", "hip_roll_r", -20},
                                           std::tuple{"ankle_pitch_l:offset@-13", "ankle_pitch_l", -13},
                                           // it cannot stand: every stand-up tips it over
                                           std::tuple{"ankle_pitch_r:offset@20", "ankle_pitch_r", 20}}) {
    Robot robot(spec);
    const daemon::ProbeResult r = robot.probe();
    SCOPED_TRACE(std::string(spec) + ": " + r.summary(*elvina()));
    EXPECT_GT(r.distance_before, probe_config().intact_distance);
    EXPECT_EQ(r.cannot_stand, std::string(spec) == "ankle_pitch_r:offset@20");
    ASSERT_TRUE(r.found);
    EXPECT_FALSE(r.explains_no_offset);
    EXPECT_EQ(elvina()->joints[r.found->joint].name, joint);
    EXPECT_EQ(r.found->units, units);
    EXPECT_LE(r.tried.size(), static_cast<std::size_t>(probe_config().trials + 2 * probe_config().refine_units));
    const int j = elvina()->joint_index(joint);
    for (int k = 0; k < hal::kJointCount; ++k) EXPECT_EQ(robot.hardware.correction(k), k == j ? units : 0) << k;
    // corrected, the walker walks on this body (on all four it falls uncorrected)
    const daemon::TrialReport walked = robot.walk();
    EXPECT_FALSE(walked.outcome.fell);
    EXPECT_GT(*walked.truth_forward_m, 0.6);
  }
  Robot uncorrected("knee_l:offset@20");
  EXPECT_TRUE(uncorrected.walk().outcome.fell) << "the contrast: the walker falls uncorrected";
}

TEST(OffsetProbe, AnIntactRobotIsLeftAloneAndAWeakServoKeepsNoCorrection) {
  {
    Robot robot("");
    const daemon::ProbeResult r = robot.probe();
    EXPECT_LT(r.distance_before, probe_config().intact_distance);
    EXPECT_TRUE(r.tried.empty());
    EXPECT_FALSE(r.found);
    EXPECT_TRUE(r.explains_no_offset);
  }
  {
    Robot robot("knee_l:weak@0.3;hip_pitch_r:locked");
    const daemon::ProbeResult r = robot.probe();
    SCOPED_TRACE(r.summary(*elvina()));
    EXPECT_FALSE(r.found);
    EXPECT_TRUE(r.explains_no_offset) << "its stance is no offset's: the supervisor drops offset diagnoses";
    for (int k = 0; k < hal::kJointCount; ++k) EXPECT_EQ(robot.hardware.correction(k), 0) << "taken back: " << k;
  }
}

TEST(OffsetProbe, ABadConfigurationIsRefusedByName) {
  daemon::OffsetProbeConfig c;
  c.coarse_step = 0;
  EXPECT_THROW(daemon::validate(c), std::invalid_argument);
  c = {};
  c.refine_units = -1;
  EXPECT_THROW(daemon::validate(c), std::invalid_argument);
  c = {};
  c.accept_ratio = 1.5;
  try {
    daemon::validate(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("accept_ratio"), std::string::npos);
  }
}

}  // namespace
