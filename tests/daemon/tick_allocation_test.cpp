// The hot paths allocate nothing: the control tick (ControlTick::run with the SimHal and
// the walker), Detector::observe on the healthy path and Odometry::observe, counted on
// every thread (tests/common/allocation_count.hpp: operator new and delete, and ODE's).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "daemon/control_loop.hpp"
#include "daemon/odometry.hpp"
#include "daemon/twin_walk.hpp"
#include "tests/common/allocation_count.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using test_support::AllocationCount;


TEST(TickAllocation, TheTickAndTheDetectorAllocateNothingWhileTheWalkerWalks) {
  daemon_test::Walk w({}, daemon_test::Walk::Gait::walker);
  ASSERT_TRUE(w.run(125 * 4).empty()) << "warm-up: windows filled, the gait under way";
  test_support::AllocationCounts c;
  int read = 0;
  {
    AllocationCount count(AllocationCount::Threads::every);
    for (int t = 0; t < 125 * 20; ++t) read += w.twin.tick(&w.detector).read;
    c = count.counts();
  }
  EXPECT_EQ(read, 125 * 20);
  test_support::expect_no_allocation(c, "20 s of ticks");
  EXPECT_GT(w.sim->truth().forward_m, 0.5) << "the walker walked";
  EXPECT_TRUE(w.detector.take_events().empty()) << "the healthy path";
}

// The daemon's observers as it wires them: the detector and the odometry behind one chain.
TEST(TickAllocation, TheOdometryAllocatesNothingBesideTheDetector) {
  daemon_test::Walk w({}, daemon_test::Walk::Gait::walker);
  daemon::Odometry odometry(daemon_test::elvina());
  daemon::ObserverChain observers{&w.detector, &odometry};
  for (int t = 0; t < 125 * 4; ++t) w.twin.tick(&observers);  // warm-up
  test_support::AllocationCounts c;
  {
    AllocationCount count(AllocationCount::Threads::every);
    for (int t = 0; t < 125 * 20; ++t) w.twin.tick(&observers);
    // readers on another thread allocate nothing either (the API's status, the supervisor)
    (void)odometry.status();
    (void)odometry.progress_over(10);
    c = count.counts();
  }
  test_support::expect_no_allocation(c, "20 s of ticks");
  EXPECT_GT(odometry.forward_m(), 0.5) << "the odometry saw the walker walk";
  EXPECT_GT(odometry.status().stance_changes, 20u);
  EXPECT_TRUE(w.detector.take_events().empty()) << "the healthy path";
}

// The loop's own thread: its tick, the hand-over checks and the pacing, as fast as it goes.
TEST(TickAllocation, TheControlLoopsThreadAllocatesNothingBetweenSwaps) {
  auto model = daemon_test::elvina();
  hal::HardwareComponent hw(std::make_unique<hal::SimHal>(model));
  daemon::Detector detector(model);
  daemon::LoopConfig config;
  config.time_scale = 0;  // as fast as it goes
  config.realtime = false;
  daemon::ControlLoop loop(hw, &detector, config, sim::start_pose(*model));
  loop.deploy(std::make_shared<const daemon::DeployedController>(daemon_test::walker()));
  loop.start();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (loop.status().ticks < 500 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const std::uint64_t before = loop.status().ticks;
  ASSERT_GE(before, 500u) << "the loop did not tick";
  test_support::AllocationCounts c;
  {
    AllocationCount count(AllocationCount::Threads::every);  // this thread only sleeps meanwhile
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    c = count.counts();
  }
  const daemon::LoopStatus after = loop.status();
  loop.stop();
  EXPECT_GT(after.ticks, before + 100) << "ticks while counted";
  EXPECT_EQ(after.mode, daemon::LoopMode::running);
  test_support::expect_no_allocation(c, "half a second of the loop's thread");
}

}  // namespace
