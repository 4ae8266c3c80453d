// The hot paths allocate nothing: the control tick (ControlTick::run with the SimHal and
// the walker), Detector::observe on the healthy path and Odometry::observe, counted by
// replacing the global operator new and delete of this test binary.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <new>
#include <thread>

#include "daemon/control_loop.hpp"
#include "daemon/odometry.hpp"
#include "daemon/twin_walk.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0}, frees{0};

void* allocate(std::size_t n) {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void release(void* p) noexcept {
  if (p && counting.load(std::memory_order_relaxed)) frees.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}

// Counts the allocations and frees of every thread while it lives.
struct AllocationCount {
  AllocationCount() {
    allocations = 0;
    frees = 0;
    counting = true;
  }
  ~AllocationCount() { counting = false; }
  long allocated() const { return allocations.load(); }
  long freed() const { return frees.load(); }
};
}  // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return allocate(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }

namespace {

using namespace regait;

TEST(TickAllocation, TheTickAndTheDetectorAllocateNothingWhileTheWalkerWalks) {
  daemon_test::Walk w({}, daemon_test::Walk::Gait::walker);
  ASSERT_TRUE(w.run(125 * 4).empty()) << "warm-up: windows filled, the gait under way";
  long allocated = 0, freed = 0;
  int read = 0;
  {
    AllocationCount count;
    for (int t = 0; t < 125 * 20; ++t) read += w.twin.tick(&w.detector).read;
    allocated = count.allocated();
    freed = count.freed();
  }
  EXPECT_EQ(read, 125 * 20);
  EXPECT_EQ(allocated, 0) << "allocations in 20 s of ticks";
  EXPECT_EQ(freed, 0);
  EXPECT_GT(w.sim->truth().forward_m, 0.5) << "the walker walked";
  EXPECT_TRUE(w.detector.take_events().empty()) << "the healthy path";
}

// The daemon's observers as it wires them: the detector and the odometry behind one chain.
TEST(TickAllocation, TheOdometryAllocatesNothingBesideTheDetector) {
  daemon_test::Walk w({}, daemon_test::Walk::Gait::walker);
  daemon::Odometry odometry(daemon_test::elvina());
  daemon::ObserverChain observers{&w.detector, &odometry};
  for (int t = 0; t < 125 * 4; ++t) w.twin.tick(&observers);  // warm-up
  long allocated = 0, freed = 0;
  {
    AllocationCount count;
    for (int t = 0; t < 125 * 20; ++t) w.twin.tick(&observers);
    // readers on another thread allocate nothing either (the API's status, the supervisor)
    (void)odometry.status();
    (void)odometry.progress_over(10);
    allocated = count.allocated();
    freed = count.freed();
  }
  EXPECT_EQ(allocated, 0) << "allocations in 20 s of ticks";
  EXPECT_EQ(freed, 0);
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
  long allocated = 0;
  {
    AllocationCount count;  // this thread only sleeps meanwhile
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    allocated = count.allocated();
  }
  const daemon::LoopStatus after = loop.status();
  loop.stop();
  EXPECT_GT(after.ticks, before + 100) << "ticks while counted";
  EXPECT_EQ(after.mode, daemon::LoopMode::running);
  EXPECT_EQ(allocated, 0);
}

}  // namespace
