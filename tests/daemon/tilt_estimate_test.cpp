// The detector's tilt estimation on made-up frames, no simulation: the leg chains of
// elvina, the residual of one foot's single support (and what the gait's expectation
// takes off it), the frames it leaves out, and a baseline that becomes the correction.
#include "daemon/tilt_estimate.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon::TiltEstimate;

// elvina standing in its start pose on `feet` (bit f: foot f on the floor), the IMU
// reading `pitch` rad and `rate` rad/s about the forward axis.
hal::Frame standing(unsigned feet, double pitch, double rate = 0) {
  const auto& model = *daemon_test::elvina();
  hal::Frame frame;
  for (int j = 0; j < hal::kJointCount; ++j) frame.joints[j].position_units = model.joints[j].start_units;
  frame.imu.present = true;
  frame.imu.orientation = {0, pitch, 0};
  frame.imu.rate = {rate, 0, 0};
  frame.foot_count = 2;
  for (int f = 0; f < 2; ++f) frame.foot_contact[f] = (feet >> f) & 1u;
  return frame;
}

TiltEstimate make() { return TiltEstimate(*daemon_test::elvina(), 10, 1.0, 40); }

// One judgement period of `ticks` frames, closed.
void period(TiltEstimate& t, const hal::Frame& frame, int ticks = 25, bool baseline = false) {
  for (int k = 0; k < ticks; ++k) t.observe(frame, true, baseline);
  t.close_block();
}

TEST(TiltEstimate, EachFootsChainReachesTheTorsoWithARollAndAPitchJoint) {
  const TiltEstimate t = make();
  ASSERT_EQ(t.legs(), 2);
  const auto& model = *daemon_test::elvina();
  for (int f = 0; f < 2; ++f) {
    const auto& leg = t.leg(f);
    EXPECT_EQ(leg.n, 5) << "hip roll, hip pitch, knee, ankle pitch, ankle roll";
    ASSERT_GE(leg.roll_joint, 0);
    ASSERT_GE(leg.pitch_joint, 0);
    EXPECT_EQ(model.joints[leg.roll_joint].name, f == 0 ? "ankle_roll_l" : "ankle_roll_r") << "nearest the foot";
    EXPECT_EQ(model.joints[leg.pitch_joint].name, f == 0 ? "ankle_pitch_l" : "ankle_pitch_r");
    EXPECT_TRUE(t.on_axis(leg.roll_joint, 0));
    EXPECT_TRUE(t.on_axis(leg.pitch_joint, 1));
  }
  EXPECT_THROW(TiltEstimate(model, 1, 1.0, 40), std::invalid_argument);
}

TEST(TiltEstimate, TheResidualIsTheImuAgainstTheStanceLegsPrediction) {
  TiltEstimate level = make(), tilted = make();
  period(level, standing(0b01, 0.0));
  period(tilted, standing(0b01, 0.1));
  const auto r0 = level.residual(0), r1 = tilted.residual(0);
  EXPECT_EQ(r0.ticks, 25);
  EXPECT_NEAR(r1.pitch - r0.pitch, 0.1, 1e-12) << "the IMU's tilt, less the same prediction";
  EXPECT_NEAR(r1.roll, r0.roll, 1e-12);
  EXPECT_NEAR(r1.pitch_sd, 0, 1e-9) << "the same frame every tick";
  EXPECT_EQ(tilted.residual(1).ticks, 0) << "the right foot was in the air";

  // the gait's own residual is no fault's: the expectation is taken off
  daemon::TiltProfile profile;
  profile.pitch[0] = 0.1;
  tilted.expect(profile);
  period(tilted, standing(0b01, 0.1));
  // the last two blocks: half at r1, half at r0
  EXPECT_NEAR(tilted.residual(0).pitch, (r1.pitch + r0.pitch) / 2, 1e-12);
}

TEST(TiltEstimate, NoFootFlatNoResidual) {
  TiltEstimate t = make();
  period(t, standing(0b11, 0.1));  // double support: which foot is flat?
  period(t, standing(0b00, 0.1));  // in the air
  period(t, standing(0b01, 0.1, 2.0));  // turning fast: falling, stumbling
  for (int k = 0; k < 25; ++k) t.observe(standing(0b01, 0.1), false, false);  // not upright and settled
  t.close_block();
  EXPECT_EQ(t.residual(0).ticks, 0);
  EXPECT_EQ(t.residual(1).ticks, 0);
}

TEST(TiltEstimate, ABaselineBecomesTheCorrectionWhereAllowed) {
  TiltEstimate t = make(), reference = make();
  period(reference, standing(0b01, 0.0));
  period(reference, standing(0b10, 0.0));
  t.begin_baseline();
  period(t, standing(0b01, 0.05), 50, true);
  period(t, standing(0b10, 0.05), 50, true);
  std::array<bool, hal::kMaxFeet * 2> correct{};
  correct[0 * 2 + 1] = true;  // left foot, pitch
  t.finish_baseline(correct);
  EXPECT_EQ(t.residual(0).ticks, 0) << "the history starts again";
  period(t, standing(0b01, 0.05));
  period(t, standing(0b10, 0.05));
  const double left = t.residual(0).pitch - reference.residual(0).pitch;
  const double right = t.residual(1).pitch - reference.residual(1).pitch;
  EXPECT_NEAR(left, 0, 1e-9) << "corrected: the gait's own lean on the robot";
  EXPECT_NEAR(right, 0.05, 1e-9) << "not allowed (a diagnosis stands there): kept";
}

}  // namespace
