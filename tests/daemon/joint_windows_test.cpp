// The detector's joint windows on made-up frames, no simulation: what each statistic
// measures (tracking against the healthy-servo model, ranges, load saturation, noise,
// error bits), one joint at a time.
#include "daemon/joint_windows.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon::JointWindows;

constexpr int kWindow = 125;
constexpr int kKnee = 2;  // knee_l

// 2 s of knee_l commanded in a slow sine of +-10 units around 120; the reading is
// `reading(t, command)`, the load `load(t)`; every other joint follows a constant.
template <class Reading, class Load>
JointWindows run(Reading reading, Load load, std::uint8_t errors_at_1s = 0) {
  JointWindows w(*daemon_test::elvina(), kWindow, 16);
  double command = 120;
  for (int t = 0; t < 2 * kWindow; ++t) {
    hal::Frame frame;
    hal::Command sent;
    for (int j = 0; j < hal::kJointCount; ++j) {
      sent.targets[j] = 128;
      frame.joints[j].position_units = 128;
    }
    const double next = 120 + 10 * std::sin(2 * M_PI * t / kWindow);
    frame.joints[kKnee].position_units = reading(t, command);
    frame.joints[kKnee].load = load(t);
    if (t == kWindow + 10) frame.joints[kKnee].errors = errors_at_1s;
    sent.targets[kKnee] = static_cast<std::uint8_t>(std::lround(command));
    w.record(frame, sent);
    command = next;
  }
  return w;
}

TEST(JointWindows, AServoThatFollowsTracksWithinAUnit) {
  const auto w = run([](int, double command) { return command; }, [](int) { return 0.3; });
  const daemon::Evidence e = w.evidence(kKnee);
  EXPECT_EQ(w.filled(), kWindow);
  EXPECT_LT(e.tracking_error_units, 1.0);
  EXPECT_NEAR(e.command_range_units, 20, 1.5);
  EXPECT_NEAR(e.reading_range_units, 20, 1.5);
  EXPECT_NEAR(e.mean_abs_load, 0.3, 1e-9);
  EXPECT_EQ(e.saturated_fraction, 0);
  EXPECT_NEAR(w.mean_reading(kKnee), 120, 0.5);
}

TEST(JointWindows, AStuckReadingDoesNotTrackAndDoesNotMove) {
  const auto w = run([](int, double) { return 100.0; }, [](int t) { return t % 2 ? 1.0 : 0.5; });
  const daemon::Evidence e = w.evidence(kKnee);
  EXPECT_GT(e.tracking_error_units, 15.0) << "20 units from the command's middle";
  EXPECT_NEAR(e.command_range_units, 20, 1.5);
  EXPECT_EQ(e.reading_range_units, 0);
  EXPECT_NEAR(e.saturated_fraction, 0.5, 0.01) << "every other tick at the torque limit";
  EXPECT_DOUBLE_EQ(w.mean_reading(kKnee), 100);
}

TEST(JointWindows, TheNoiseEstimateIsTheReadingsSigma) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 2.0);
  const auto w = run([&](int, double) { return 120 + noise(rng); }, [](int) { return 0.1; });
  EXPECT_NEAR(w.evidence(kKnee).noise_sigma, 2.0, 0.4);
  EXPECT_NEAR(w.evidence(0).noise_sigma, 0.0, 1e-12) << "a constant reading has none";
}

TEST(JointWindows, ErrorBitsSeenInTheWindowAreItsErrorFlags) {
  const auto w = run([](int, double command) { return command; }, [](int) { return 0.1; }, hal::kJointOverheated);
  EXPECT_EQ(w.evidence(kKnee).error_flags, hal::kJointOverheated);
  EXPECT_EQ(w.evidence(0).error_flags, 0);
  const auto old = run([](int, double command) { return command; }, [](int) { return 0.1; });
  EXPECT_EQ(old.evidence(kKnee).error_flags, 0);
}

TEST(JointWindows, AWindowOutOfRangeIsRefused) {
  EXPECT_THROW(JointWindows(*daemon_test::elvina(), 4, 16), std::invalid_argument);
  EXPECT_THROW(JointWindows(*daemon_test::elvina(), JointWindows::kMaxWindow + 1, 16), std::invalid_argument);
}

}  // namespace
