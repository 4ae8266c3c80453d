// The SimHal's tick (read and write) allocates and frees nothing, also when a fault
// takes effect or is cleared and when a fallen robot is stood up. Counted on the ticking
// thread only (tests/common/allocation_count.hpp: operator new and delete, and ODE's own
// allocations, so that a change of ODE's working memory would show too).
#include <gtest/gtest.h>
#include <ode/ode.h>

#include <atomic>
#include <thread>

#include "hal/sim_hal.hpp"
#include "models/faults.hpp"
#include "tests/common/allocation_count.hpp"

namespace {

using namespace regait;
using namespace regait::hal;
using test_support::AllocationCount;
using Counts = test_support::AllocationCounts;

std::shared_ptr<const models::RobotModel> elvina() {
  static auto m = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return m;
}

// A SimHal ticked on this thread with the stand pose commanded.
struct Rig {
  explicit Rig(SimHalOptions options = {}) : sim(elvina(), options) {
    for (int j = 0; j < kJointCount; ++j)
      command.targets[j] = static_cast<std::uint8_t>(std::lround(elvina()->joints[j].start_units));
    EXPECT_TRUE(sim.on_configure() && sim.on_activate());
    ticks(125);  // settled on both feet, every buffer of a normal tick in use
  }
  ~Rig() { sim.on_deactivate(); }
  // Ticks; false if a read or write failed.
  bool ticks(int n) {
    bool ok = true;
    for (int t = 0; t < n; ++t) {
      ok &= sim.read(frame) == Status::ok;
      ok &= sim.write(command) == Status::ok;
    }
    return ok;
  }
  // Ticks `n` times, counted.
  Counts counted_ticks(int n) {
    AllocationCount count;
    EXPECT_TRUE(ticks(n));
    return count.counts();
  }
  SimHal sim;
  Command command;
  Frame frame;
};


TEST(SimHalAllocation, TheCountersCount) {
  Counts c;
  {
    AllocationCount count;
    void* p = ::operator new(16);  // a call, not a new-expression: cannot be elided
    ::operator delete(p);
    dFree(dAlloc(16), 16);
    c = count.counts();
  }
  EXPECT_EQ(c.allocated, 1);
  EXPECT_EQ(c.freed, 1);
  EXPECT_EQ(c.ode_allocated, 1);
  EXPECT_EQ(c.ode_freed, 1);
}

TEST(SimHalAllocation, NormalTicksAllocateNothing) {
  Rig rig;
  test_support::expect_no_allocation(rig.counted_ticks(250), "2 s of standing");
}

// (a) and (b): a fault injected and cleared; the tick that takes it allocates nothing
// and frees nothing (the old condition is freed by the next inject or clear).
TEST(SimHalAllocation, AFaultTakingEffectOrClearedAllocatesNothingOnTheTick) {
  Rig rig;
  const int shoulder = elvina()->joint_index("shoulder_l");
  rig.ticks(1);
  const auto rate_before = rig.frame.imu.rate;
  rig.ticks(1);
  ASSERT_NE(rig.frame.imu.rate, rate_before) << "a live gyro's noise";

  rig.sim.inject(models::FaultSet::parse("shoulder_l:locked;imu.rate:sensor_dead;knee_l.position:sensor_noise@3"));
  rig.command.targets[shoulder] = static_cast<std::uint8_t>(rig.command.targets[shoulder] + 40);
  test_support::expect_no_allocation(rig.counted_ticks(5), "the fault taking effect");
  const auto frozen = rig.frame.imu.rate;
  test_support::expect_no_allocation(rig.counted_ticks(100), "ticks with the fault");
  EXPECT_EQ(rig.frame.imu.rate, frozen) << "the dead gyro took effect";
  EXPECT_LT(rig.frame.joints[shoulder].position_units, rig.command.targets[shoulder] - 20) << "locked";

  // two steps on one tick: a noise cleared, the same channel dying
  rig.sim.clear(models::FaultSet::parse("knee_l.position:sensor_noise@3"));
  rig.sim.inject(models::FaultSet::parse("knee_l.position:sensor_dead"));
  test_support::expect_no_allocation(rig.counted_ticks(5), "a fault cleared and another taking effect on one tick");

  rig.sim.clear(models::FaultSet::parse("shoulder_l:locked;imu.rate:sensor_dead"));
  test_support::expect_no_allocation(rig.counted_ticks(5), "faults cleared");
  test_support::expect_no_allocation(rig.counted_ticks(100), "ticks after");
  EXPECT_NE(rig.frame.imu.rate, frozen) << "the gyro back";
  EXPECT_NEAR(rig.frame.joints[shoulder].position_units, rig.command.targets[shoulder], 3) << "unlocked";

  rig.sim.clear_all();
  test_support::expect_no_allocation(rig.counted_ticks(5), "clear_all");
  EXPECT_TRUE(rig.sim.truth().injected.empty());
}

// (c): both knees limp, the robot falls and is stood up after 1 s, again and again.
TEST(SimHalAllocation, AFallAndTheStandUpAllocateNothing) {
  Rig rig(SimHalOptions{.reset_after_fall_s = 1.0});
  ASSERT_EQ(rig.sim.truth().falls, 0);
  rig.sim.inject(models::FaultSet::parse("knee_l:limp;knee_r:limp;imu.accel:sensor_dead;shoulder_r:locked"));
  const std::uint64_t sequence = rig.frame.sequence;
  test_support::expect_no_allocation(rig.counted_ticks(125 * 5), "5 s of falls and stand-ups");
  EXPECT_GE(rig.sim.truth().falls, 3) << "stood up at least twice (a robot falls again only once stood up)";
  EXPECT_EQ(rig.frame.sequence, sequence + 125 * 5);
}

// Another thread injecting and clearing all the while: the tick takes the changes (or
// finds the lock taken and leaves them for the next tick) and still allocates nothing.
TEST(SimHalAllocation, FaultsChangedFromAnotherThreadWhileTicking) {
  Rig rig(SimHalOptions{.reset_after_fall_s = 0.5});
  std::atomic<bool> done{false};
  std::atomic<int> changes{0};
  std::thread injector([&] {
    const auto limp = models::FaultSet::parse("knee_l:limp;knee_r:limp");
    const auto sensors = models::FaultSet::parse("psd:sensor_dead;camera:sensor_noise@0.1");
    for (int k = 0; !done.load(); ++k) {
      if (k % 2 == 0)
        rig.sim.inject(k % 4 == 0 ? limp : sensors);
      else
        rig.sim.clear_all();
      changes.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(300));
    }
  });
  const Counts c = rig.counted_ticks(125 * 8);
  done = true;
  injector.join();
  test_support::expect_no_allocation(c, "8 s with another thread changing the faults");
  EXPECT_GT(changes.load(), 100);
}

}  // namespace
