#include "evolution/controller.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "allocation_counter.hpp"
#include "paper_example.hpp"

namespace regait::evolution {
namespace {

constexpr JointUnits kUnused{};  // `measured` for controllers that ignore it

JointUnits filled(double units) {
  JointUnits posture;
  posture.fill(units);
  return posture;
}

ServoTargets servo_filled(std::uint8_t units) {
  ServoTargets targets;
  targets.fill(units);
  return targets;
}

// The paper's controller (registers in units from 0, no clock) with T ticks per transition.
VrmSettings paper_vrm(int transition_ticks, ControllerInputs inputs = ControllerInputs::commanded,
                      StateOrigin origin = StateOrigin::zero) {
  return {.transition_ticks = transition_ticks, .inputs = inputs, .origin = origin, .units_per_register = 1.0,
          .clock_period = 0, .mirror = false, .flat_feet = false};
}

std::shared_ptr<const Program> program_of(std::string_view text) {
  return std::make_shared<const Program>(parse_genome(text));
}

// Targets of joint `joint` over `ticks` steps.
std::vector<int> joint_track(Controller& controller, int joint, int ticks,
                             const JointUnits& measured = kUnused) {
  std::vector<int> track;
  ServoTargets targets{};
  for (int i = 0; i < ticks; ++i) {
    controller.step(measured, targets);
    track.push_back(targets[joint]);
  }
  return track;
}

TEST(ServoUnits, RoundsAndClamps) {
  EXPECT_EQ(to_servo_units(-3.0), 0);
  EXPECT_EQ(to_servo_units(0.0), 0);
  EXPECT_EQ(to_servo_units(0.49), 0);
  EXPECT_EQ(to_servo_units(0.5), 1);
  EXPECT_EQ(to_servo_units(127.49), 127);
  EXPECT_EQ(to_servo_units(127.5), 128);  // halves round away from zero
  EXPECT_EQ(to_servo_units(254.5), 255);
  EXPECT_EQ(to_servo_units(255.0), 255);
  EXPECT_EQ(to_servo_units(255.6), 255);
  EXPECT_EQ(to_servo_units(1e300), 255);
  EXPECT_EQ(to_servo_units(std::numeric_limits<double>::infinity()), 255);
  EXPECT_EQ(to_servo_units(-std::numeric_limits<double>::infinity()), 0);
  EXPECT_EQ(to_servo_units(std::nan("")), 0);
}

TEST(VrmController, RunsOncePerTransitionAndInterpolatesInEqualIncrements) {
  // Reg12 = Reg0 + Reg1: joint 0 moves by joint 1's units every transition
  VrmController controller(program_of("0, 1, 1, 12,"), paper_vrm(4));
  JointUnits start = filled(100.0);
  start[1] = 8.0;
  controller.reset(start);
  ServoTargets targets{};
  std::vector<double> states;
  std::vector<int> track;
  for (int tick = 0; tick < 8; ++tick) {
    controller.step(kUnused, targets);
    states.push_back(controller.state()[0]);
    track.push_back(targets[0]);
    EXPECT_EQ(targets[1], 8);
    EXPECT_EQ(targets[5], 100);
  }
  EXPECT_EQ(track, (std::vector<int>{102, 104, 106, 108, 110, 112, 114, 116}));
  EXPECT_EQ(states, (std::vector<double>{108, 108, 108, 108, 116, 116, 116, 116}));
}

TEST(VrmController, OneTickTransitionIsTheLiteralPaperReading) {
  VrmController controller(program_of("0, 1, 1, 12,"), paper_vrm(1));
  JointUnits start = filled(0.0);
  start[1] = 5.0;
  controller.reset(start);
  EXPECT_EQ(joint_track(controller, 0, 4), (std::vector<int>{5, 10, 15, 20}));
}

TEST(VrmController, KeepsTheStateContinuousAndRoundsOnlyTheTargets) {
  // Reg12 = Reg0 + Reg1 with r1 = 0.3: the state creeps by 0.3 units per transition
  VrmController controller(program_of("0, 1, 1, 12,"), paper_vrm(1));
  JointUnits start = filled(10.0);
  start[1] = 0.3;
  controller.reset(start);
  EXPECT_EQ(joint_track(controller, 0, 5), (std::vector<int>{10, 11, 11, 11, 12}));
  EXPECT_NEAR(controller.state()[0], 11.5, 1e-12);
}

TEST(VrmController, FractionalIncrementsAreRoundedPerTick) {
  // Reg12 = Reg1: joint 0 jumps from 0 to 10 in one transition of 4 ticks
  VrmController controller(program_of("1, 0, 1, 12,\n"
                                      "12, 0, 2, 12,"),  // (r1 + r0) - r0 = r1
                           paper_vrm(4));
  JointUnits start = filled(0.0);
  start[1] = 10.0;
  controller.reset(start);
  EXPECT_EQ(joint_track(controller, 0, 4), (std::vector<int>{3, 5, 8, 10}));  // 2.5 7.5 up
}

TEST(VrmController, StateIsClampedTo0And255) {
  // Reg12 = Reg0 * Reg1 (doubling) and Reg13 = Reg1 - Reg0 (falls below 0)
  VrmController controller(program_of("0, 1, 3, 12,\n1, 0, 2, 13,"), paper_vrm(1));
  JointUnits start = filled(0.0);
  start[0] = 100.0;
  start[1] = 2.0;
  controller.reset(start);
  ServoTargets targets{};
  controller.step(kUnused, targets);
  EXPECT_EQ(controller.state()[0], 200.0);
  EXPECT_EQ(controller.state()[1], 0.0);  // 2 - 100 clamped
  controller.step(kUnused, targets);
  EXPECT_EQ(controller.state()[0], 0.0);  // 200 * 0
  controller.reset(start);
  start[1] = 3.0;
  controller.reset(start);
  controller.step(kUnused, targets);
  EXPECT_EQ(controller.state()[0], 255.0);  // 300 clamped
  EXPECT_EQ(targets[0], 255);
}

TEST(VrmController, EmptyProgramHoldsTheStartPoseForever) {
  for (int transition_ticks : {1, 4, 16}) {
    VrmController controller(std::make_shared<const Program>(), paper_vrm(transition_ticks));
    JointUnits start{};
    for (int j = 0; j < kJointCount; ++j) start[j] = 10.0 * j + 0.4;
    controller.reset(start);
    ServoTargets targets{};
    for (int tick = 0; tick < 1000; ++tick) {
      controller.step(kUnused, targets);
      for (int j = 0; j < kJointCount; ++j) ASSERT_EQ(targets[j], 10 * j);
    }
    EXPECT_EQ(controller.state(), start);
  }
}

TEST(VrmController, MeasuredInputsFeedTheProgram) {
  // empty program: the next state is the measured posture
  VrmController controller(std::make_shared<const Program>(), paper_vrm(2, ControllerInputs::measured));
  controller.reset(filled(100.0));
  JointUnits measured = filled(40.0);
  measured[3] = std::nan("");  // a dead sensor: the internal state stands in for it
  EXPECT_EQ(joint_track(controller, 0, 2, measured), (std::vector<int>{70, 40}));
  EXPECT_EQ(controller.state()[0], 40.0);
  EXPECT_EQ(controller.state()[3], 100.0);
}

TEST(VrmController, StartPoseOriginMakesRegistersOffsetsFromTheStartPose) {
  // r12 = r0 + r0: doubles joint 0's register
  VrmController absolute(program_of("0, 0, 1, 12,"), paper_vrm(1, ControllerInputs::commanded, StateOrigin::zero));
  absolute.reset(filled(100.0));
  EXPECT_EQ(joint_track(absolute, 0, 2), (std::vector<int>{200, 255}));
  // offset 0 doubles to 0: the start pose is a fixed point
  VrmController centred(program_of("0, 0, 1, 12,"), paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose));
  centred.reset(filled(100.0));
  EXPECT_EQ(joint_track(centred, 0, 3), (std::vector<int>{100, 100, 100}));
  EXPECT_TRUE(centred.holds_posture());
  // r12 = r0 / r0 (protected: 0/0 gives 1): one unit above the start pose, then stays
  VrmController one(program_of("0, 0, 4, 12,"), paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose));
  one.reset(filled(100.0));
  EXPECT_EQ(joint_track(one, 0, 3), (std::vector<int>{101, 101, 101}));
}

TEST(VrmController, HoldsPostureOnlyAtAFixedPointOfCommandedInputs) {
  VrmController moving(program_of("0, 0, 4, 12,"), paper_vrm(2));  // r12 = 1: moves once, then holds
  moving.reset(filled(100.0));
  ServoTargets targets{};
  EXPECT_FALSE(moving.holds_posture());
  moving.step(kUnused, targets);
  EXPECT_FALSE(moving.holds_posture());  // 100 -> 1 is under way
  moving.step(kUnused, targets);
  moving.step(kUnused, targets);
  EXPECT_TRUE(moving.holds_posture());   // 1 -> 1
  VrmController measured(std::make_shared<const Program>(), paper_vrm(2, ControllerInputs::measured));
  measured.reset(filled(100.0));
  measured.step(filled(100.0), targets);
  EXPECT_FALSE(measured.holds_posture());  // what it measures may change
}

TEST(VrmController, ResetStartsANewTransition) {
  VrmController controller(program_of("0, 1, 1, 12,"), paper_vrm(4));
  JointUnits start = filled(0.0);
  start[1] = 4.0;
  controller.reset(start);
  joint_track(controller, 0, 3);
  controller.reset(start);
  EXPECT_EQ(joint_track(controller, 0, 4), (std::vector<int>{1, 2, 3, 4}));
}

TEST(VrmController, PaperExampleGivesTargetsWithoutAllocating) {
  VrmController controller(program_of(testing::kPaperGenomeText), paper_vrm(3));
  controller.reset(filled(128.0));
  ServoTargets targets{};
  const long before = testing::allocation_count.load();
  for (int tick = 0; tick < 300; ++tick) controller.step(kUnused, targets);
  EXPECT_EQ(testing::allocation_count.load(), before);
  for (double units : controller.state()) {
    EXPECT_GE(units, 0.0);
    EXPECT_LE(units, 255.0);
  }
}

TEST(VrmController, RejectsBadArguments) {
  EXPECT_THROW(VrmController(nullptr, paper_vrm(4)), std::invalid_argument);
  EXPECT_THROW(VrmController(std::make_shared<const Program>(), paper_vrm(0)), std::invalid_argument);
  VrmSettings no_scale = paper_vrm(1);
  no_scale.units_per_register = 0;
  EXPECT_THROW(VrmController(std::make_shared<const Program>(), no_scale), std::invalid_argument);
  VrmSettings negative_clock = paper_vrm(1);
  negative_clock.clock_period = -1;
  EXPECT_THROW(VrmController(std::make_shared<const Program>(), negative_clock), std::invalid_argument);
}

// ---------------------------------------------------------------- the clock

// Joint 0's internal state after each of `runs` program runs (one tick per transition).
std::vector<double> joint0_states(VrmController& controller, int runs) {
  std::vector<double> states;
  ServoTargets targets{};
  for (int i = 0; i < runs; ++i) {
    controller.step(kUnused, targets);
    states.push_back(controller.state()[0]);
  }
  return states;
}

TEST(VrmClock, R24AndR25AreSineAndCosineOfThePhase) {
  VrmSettings clocked = paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose);
  clocked.clock_period = 4;
  // r12 = (r0 - r0) + r24 = sin(phase), r13 = (r1 - r1) + r25 = cos(phase)
  VrmController controller(program_of("0, 0, 2, 12,\n24, 12, 1, 12,\n1, 1, 2, 13,\n25, 13, 1, 13,"), clocked);
  controller.reset(filled(128.0));
  ServoTargets targets{};
  const double expected_sin[] = {0, 1, 0, -1, 0, 1};
  const double expected_cos[] = {1, 0, -1, 0, 1, 0};
  for (int run = 0; run < 6; ++run) {
    controller.step(kUnused, targets);
    EXPECT_NEAR(controller.state()[0], 128.0 + expected_sin[run], 1e-12) << "run " << run;
    EXPECT_NEAR(controller.state()[1], 128.0 + expected_cos[run], 1e-12) << "run " << run;
  }
}

TEST(VrmClock, ScalesWithUnitsPerRegisterAroundTheStartPose) {
  VrmSettings clocked = paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose);
  clocked.clock_period = 4;
  clocked.units_per_register = 24;
  VrmController controller(program_of("24, 0, 1, 12,"), clocked);  // r12 = sin(phase) + r0
  controller.reset(filled(128.0));
  // r0 is the offset of the previous state: the program integrates the sine
  const std::vector<double> states = joint0_states(controller, 5);
  const double expected[] = {128, 152, 152, 128, 128};
  for (int run = 0; run < 5; ++run) EXPECT_NEAR(states[run], expected[run], 1e-9) << "run " << run;
}

TEST(VrmClock, WithoutAClockR24AndR25ReadZero) {
  VrmController controller(program_of("25, 24, 1, 12,"), paper_vrm(1));  // r12 = cos + sin
  controller.reset(filled(50.0));
  EXPECT_EQ(joint0_states(controller, 2), (std::vector<double>{0, 0}));
}

TEST(VrmClock, ResetRestartsThePhase) {
  VrmSettings clocked = paper_vrm(1);
  clocked.clock_period = 4;
  VrmController controller(program_of("24, 0, 1, 12,"), clocked);
  controller.reset(filled(0.0));
  const std::vector<double> first = joint0_states(controller, 3);
  controller.reset(filled(0.0));
  EXPECT_EQ(joint0_states(controller, 3), first);
}

TEST(VrmClock, HoldsPostureOnlyAfterAWholeCycleUnchanged) {
  VrmSettings clocked = paper_vrm(1);
  clocked.clock_period = 4;
  // A program that ignores the clock is at its fixed point after one run, but the
  // controller cannot know: it waits a whole cycle.
  VrmController still(std::make_shared<const Program>(), clocked);
  still.reset(filled(100.0));
  ServoTargets targets{};
  for (int run = 0; run < 3; ++run) {
    still.step(kUnused, targets);
    EXPECT_FALSE(still.holds_posture()) << "run " << run;
  }
  still.step(kUnused, targets);
  EXPECT_TRUE(still.holds_posture());
  // r12 = sin(phase) + r0 leaves the posture unchanged at the runs where the sine is 0,
  // but never for a whole cycle.
  VrmController moving(program_of("24, 0, 1, 12,"), clocked);
  moving.reset(filled(0.0));
  for (int run = 0; run < 8; ++run) {
    moving.step(kUnused, targets);
    EXPECT_FALSE(moving.holds_posture()) << "run " << run;
  }
}

// ---------------------------------------------------------------- mirror

// elvina's layout: 5 left leg joints, 5 right, shoulder_l, shoulder_r.
JointLayout legs_layout() {
  JointLayout m = JointLayout::identity();
  const int pairs[6][2] = {{0, 5}, {1, 6}, {2, 7}, {3, 8}, {4, 9}, {10, 11}};
  for (const auto& [l, r] : pairs) {
    m.partner[l] = static_cast<std::uint8_t>(r);
    m.partner[r] = static_cast<std::uint8_t>(l);
    m.primary[r] = false;
  }
  return m;
}

TEST(VrmMirror, RightJointsRunHalfACycleLaterOnTheMirroredState) {
  VrmSettings settings = paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose);
  settings.clock_period = 4;
  settings.mirror = true;
  // r12 = (r0 - r0) + r24 = sin(phase); r13 = r5 + (r1 - r1): hip_pitch_l follows hip_roll_r's state
  VrmController controller(program_of("0, 0, 2, 12,\n24, 12, 1, 12,\n1, 1, 2, 13,\n5, 13, 1, 13,"), settings,
                           legs_layout());
  controller.reset(filled(128.0));
  ServoTargets targets{};
  const auto expect_state = [&](int joint, double units) {
    EXPECT_NEAR(controller.state()[joint], units, 1e-9) << "joint " << joint;
  };
  controller.step(kUnused, targets);  // left at phase 0, right at phase pi
  expect_state(0, 128.0);
  expect_state(5, 128.0);
  controller.step(kUnused, targets);  // phase pi/2: left +sin, right sin(3 pi / 2) = -1
  expect_state(0, 129.0);
  expect_state(5, 127.0);
  controller.step(kUnused, targets);
  // hip_pitch_l = hip_roll_r's offset (-1); on the mirrored state, hip_pitch_r = hip_roll_l's (+1)
  expect_state(1, 127.0);
  expect_state(6, 129.0);
  // joints the program does not write keep their state on both sides
  expect_state(2, 128.0);
  expect_state(7, 128.0);
}

TEST(VrmMirror, WithoutMirrorEveryOutputIsTheProgramsOwn) {
  VrmSettings settings = paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose);
  settings.clock_period = 4;
  VrmController controller(program_of("0, 0, 2, 17,\n25, 17, 1, 17,"), settings, legs_layout());  // r17 = cos
  controller.reset(filled(128.0));
  ServoTargets targets{};
  controller.step(kUnused, targets);
  EXPECT_NEAR(controller.state()[5], 129.0, 1e-12);  // the program's r17, not the mirror's
  EXPECT_NEAR(controller.state()[0], 128.0, 1e-12);
}

TEST(VrmFlatFeet, AnklesTakeTheNegativeOfTheJointsAboveThem) {
  VrmSettings settings = paper_vrm(1, ControllerInputs::commanded, StateOrigin::start_pose);
  settings.units_per_register = 10;
  settings.flat_feet = true;
  JointLayout layout = JointLayout::identity();
  layout.above[3] = {1, 2};  // ankle_pitch_l against hip_pitch_l and knee_l
  layout.couplings[3] = 2;
  // r13 = r10 / r10 = 0/0 = 1 (hip pitch +10 units); r14 = r13 + r13 (knee +20)
  VrmController controller(program_of("10, 10, 4, 13,\n13, 13, 1, 14,"), settings, layout);
  controller.reset(filled(100.0));
  ServoTargets targets{};
  controller.step(kUnused, targets);
  EXPECT_NEAR(controller.state()[3], 100.0, 1e-12);  // the program left the ankle's state alone
  EXPECT_EQ(targets[1], 110);
  EXPECT_EQ(targets[2], 120);
  EXPECT_EQ(targets[3], 70);  // 100 - 10 - 20: the sole stays flat
  settings.flat_feet = false;
  VrmController plain(program_of("10, 10, 4, 13,\n13, 13, 1, 14,"), settings, layout);
  plain.reset(filled(100.0));
  plain.step(kUnused, targets);
  EXPECT_EQ(targets[3], 100);
  settings.flat_feet = true;
  settings.origin = StateOrigin::zero;
  EXPECT_THROW(VrmController(program_of(""), settings, layout), std::invalid_argument);
}

TEST(VrmMirror, RejectsAMapThatIsNotAPairing) {
  VrmSettings settings = paper_vrm(1);
  settings.mirror = true;
  JointLayout one_way = JointLayout::identity();
  one_way.partner[0] = 5;  // 5 does not point back
  EXPECT_THROW(VrmController(std::make_shared<const Program>(), settings, one_way), std::invalid_argument);
  JointLayout both_primary = legs_layout();
  both_primary.primary[5] = true;
  EXPECT_THROW(VrmController(std::make_shared<const Program>(), settings, both_primary), std::invalid_argument);
  EXPECT_NO_THROW(VrmController(std::make_shared<const Program>(), settings, legs_layout()));
}

// ---------------------------------------------------------------- gait tables

constexpr const char* kTwoPostureGait =
    "# a two-posture test gait\n"
    "\n"
    "2: 10 10 10 10 10 10 10 10 10 10 10 10\n"
    "4: 30 0 0 0 0 0 0 0 0 0 0 255   # trailing comment\n";

std::string gait_error(std::string_view text) {
  try {
    parse_gait(text);
  } catch (const GaitError& error) {
    return error.what();
  }
  return "";
}

TEST(GaitTable, Parses) {
  const GaitTable table = parse_gait(kTwoPostureGait);
  ASSERT_EQ(table.postures.size(), 2u);
  EXPECT_EQ(table.postures[0].ticks, 2);
  EXPECT_EQ(table.postures[0].units, filled(10.0));
  EXPECT_EQ(table.postures[1].ticks, 4);
  EXPECT_EQ(table.postures[1].units[0], 30.0);
  EXPECT_EQ(table.postures[1].units[11], 255.0);
  EXPECT_EQ(parse_gait("1:127.5 0 0 0 0 0 0 0 0 0 0 0").postures[0].units[0], 127.5);
}

TEST(GaitTable, ErrorsNameTheLine) {
  const std::string first = "# header\n2: 1 2 3 4 5 6 7 8 9 10 11 12\n";  // lines 1..2
  EXPECT_EQ(gait_error(first + "1 2 3 4 5 6 7 8 9 10 11 12\n"),
            "line 3: expected 'ticks: u0 ... u11', no ':' found");
  EXPECT_EQ(gait_error(first + "4: 1 2 3 4 5 6 7 8 9 10 11\n"),
            "line 3: expected 12 joint units, got 11");
  EXPECT_EQ(gait_error(first + "4: 1 2 3 4 5 6 7 8 9 10 11 12 13\n"),
            "line 3: expected 12 joint units, got 13");
  EXPECT_EQ(gait_error(first + "0: 1 2 3 4 5 6 7 8 9 10 11 12\n"),
            "line 3: ticks must be an integer >= 1, got '0'");
  EXPECT_EQ(gait_error(first + "2.5: 1 2 3 4 5 6 7 8 9 10 11 12\n"),
            "line 3: ticks must be an integer >= 1, got '2.5'");
  EXPECT_EQ(gait_error(first + "4: 1 2 3 4 5 300 7 8 9 10 11 12\n"),
            "line 3: joint 5: '300' is not a number in 0..255");
  EXPECT_EQ(gait_error(first + "4: 1 2 3 4 5 -1 7 8 9 10 11 12\n"),
            "line 3: joint 5: '-1' is not a number in 0..255");
  EXPECT_EQ(gait_error(first + "4: 1 2 3 4 5 six 7 8 9 10 11 12\n"),
            "line 3: joint 5: 'six' is not a number in 0..255");
  EXPECT_EQ(gait_error("# nothing\n"), "gait table has no postures");
}

TEST(GaitTable, FileErrorsNameTheFile) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("regait-gait-test-" + std::to_string(::getpid()) + ".gait"))
                               .string();
  std::ofstream(path) << "4: 1 2 3\n";
  try {
    load_gait_file(path);
    FAIL() << "no error";
  } catch (const GaitError& error) {
    EXPECT_EQ(std::string(error.what()), path + ": line 1: expected 12 joint units, got 3");
  }
  std::filesystem::remove(path);
  EXPECT_THROW(load_gait_file(path), GaitError);
}

TEST(GaitController, InterpolatesThroughThePosturesAndLoopsForever) {
  GaitController controller(parse_gait(kTwoPostureGait));
  controller.reset(filled(0.0));
  // start -> posture 1 (2 ticks) -> posture 2 (4 ticks) -> posture 1 (2 ticks) -> ...
  EXPECT_EQ(joint_track(controller, 0, 14),
            (std::vector<int>{5, 10, 15, 20, 25, 30, 20, 10, 15, 20, 25, 30, 20, 10}));
  controller.reset(filled(0.0));
  EXPECT_EQ(joint_track(controller, 11, 6), (std::vector<int>{5, 10, 71, 133, 194, 255}));
}

TEST(GaitController, RejectsInvalidTables) {
  EXPECT_THROW(GaitController(GaitTable{}), std::invalid_argument);
  GaitTable table;
  table.postures.push_back({filled(10.0), 0});
  EXPECT_THROW(GaitController{table}, std::invalid_argument);
  table.postures[0] = {filled(256.0), 4};
  EXPECT_THROW(GaitController{table}, std::invalid_argument);
}

TEST(GaitController, StepDoesNotAllocate) {
  GaitController controller(parse_gait(kTwoPostureGait));
  controller.reset(filled(0.0));
  ServoTargets targets{};
  const long before = testing::allocation_count.load();
  for (int tick = 0; tick < 100; ++tick) controller.step(kUnused, targets);
  EXPECT_EQ(testing::allocation_count.load(), before);
  EXPECT_NE(targets, servo_filled(0));
}

}  // namespace
}  // namespace regait::evolution
