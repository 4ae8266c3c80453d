#include "daemon/control_loop.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <iostream>
#include <thread>

#include "hal/sim_hal.hpp"
#include "tests/common/deadline.hpp"
#include "tests/daemon/walk_harness.hpp"
#include "tests/hal/test_backends.hpp"

namespace {

using namespace regait;
using namespace std::chrono_literals;
using test_support::wait_until;

evolution::JointUnits stand_pose() {
  evolution::JointUnits p{};
  p.fill(128);
  return p;
}

// A genome whose every output is one constant: 0 (r = r - r) or 1 (r = r / r).
evolution::Genome constant_genome(int value) {
  std::vector<evolution::Instruction> code;
  for (int j = 0; j < 12; ++j)
    code.push_back({static_cast<std::uint8_t>(j), static_cast<std::uint8_t>(j),
                    static_cast<std::uint8_t>(value == 0 ? 2 : 4), static_cast<std::uint8_t>(12 + j)});
  return evolution::Genome(code);
}

sim::EvaluationConfig literal_config() {
  sim::EvaluationConfig c;
  c.controller = {.transition_ticks = 1,
                  .inputs = evolution::ControllerInputs::commanded,
                  .origin = evolution::StateOrigin::zero,
                  .units_per_register = 1,
                  .clock_period = 0,
                  .mirror = false,
                  .flat_feet = false};
  return c;
}

// Checks every command on the tick itself: all 12 targets from one controller.
class CheckingBackend final : public hal::Backend {
 public:
  std::atomic<std::uint64_t> writes{0}, mixed{0}, zeros{0}, ones{0}, stands{0};
  std::string name() const override { return "checking"; }
  bool on_configure() override { return true; }
  bool on_activate() override { return true; }
  bool on_deactivate() override { return true; }
  bool on_error() override { return true; }
  hal::Status read(hal::Frame& f) noexcept override {
    f.sequence++;
    return hal::Status::ok;
  }
  hal::Status write(const hal::Command& c) noexcept override {
    ++writes;
    const auto first = c.targets[0];
    for (auto t : c.targets)
      if (t != first) ++mixed;
    (first == 0 ? zeros : first == 1 ? ones : stands)++;
    return hal::Status::ok;
  }
};

TEST(ControlLoop, HotSwapUnderLoadNeverGivesATickAHalfSwappedController) {
  auto backend = std::make_unique<CheckingBackend>();
  CheckingBackend* b = backend.get();
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 0;  // as fast as it goes: the most ticks per swap
  config.realtime = false;
  daemon::ControlLoop loop(hw, nullptr, config, stand_pose());
  const auto zero = std::make_shared<const daemon::DeployedController>(constant_genome(0), literal_config(), evolution::JointLayout::identity());
  const auto one = std::make_shared<const daemon::DeployedController>(constant_genome(1), literal_config(), evolution::JointLayout::identity());
  loop.start();
  std::thread publisher([&] {
    // at least 3000 deploys, and on until the loop has taken a few (a loaded machine may
    // give it few ticks meanwhile), for at most 30 s
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    for (int i = 0; i < 3000 || (loop.status().swaps <= 10 && std::chrono::steady_clock::now() < deadline); ++i) {
      loop.deploy(i % 2 ? one : std::make_shared<const daemon::DeployedController>(constant_genome(0), literal_config(), evolution::JointLayout::identity()));
      if (i % 16 == 0) std::this_thread::yield();
    }
  });
  std::thread reader([&] {
    for (int i = 0; i < 2000; ++i) (void)loop.status();
  });
  publisher.join();
  reader.join();
  std::this_thread::sleep_for(20ms);
  loop.stop();
  const auto s = loop.status();
  EXPECT_EQ(b->mixed, 0u);
  EXPECT_GT(b->zeros + b->ones, 100u);
  EXPECT_GT(s.swaps, 10u);
  EXPECT_EQ(s.mode, daemon::LoopMode::stopped);
  EXPECT_EQ(hw.state(), hal::State::inactive);
  EXPECT_EQ(loop.last_command().targets[0], 128) << "ends in the fallback pose";
  (void)zero;
}

TEST(ControlLoop, HoldsTheFallbackWhileTheHalIsInErrorAndAfterItRecovers) {
  auto backend = std::make_unique<hal_test::FailingBackend>();
  hal_test::FailingBackend* b = backend.get();
  b->fail_read_from = 50;
  b->fail_read_until = 1000;  // 0.8 s in error: the test looks at it within that, however loaded the machine
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 10;  // 0.8 ms per tick: slow enough to look at it in error
  config.realtime = false;
  config.recovery_interval_ticks = 5;
  config.fallback_hold_ticks = 20;
  config.stop_fallback_ticks = 3;
  daemon::ControlLoop loop(hw, nullptr, config, stand_pose());
  loop.deploy(std::make_shared<const daemon::DeployedController>(constant_genome(1), literal_config(), evolution::JointLayout::identity()));
  loop.start();
  ASSERT_TRUE(wait_until([&] { return b->reads >= 200; }, 30s, 0ms));
  const auto during = loop.status();
  EXPECT_EQ(during.mode, daemon::LoopMode::hal_error)
      << daemon::to_string(during.mode) << " ticks " << during.ticks << " errors " << during.hal_errors << " reads "
      << b->reads << " writes " << b->writes;
  EXPECT_EQ(loop.last_command().targets[0], 1) << "nothing new was written while in error";
  EXPECT_LT(b->reads.load(), 1000u) << "still in error when looked at";
  ASSERT_TRUE(wait_until([&] { return b->reads >= 1300; }, 30s, 0ms));
  loop.stop();
  const auto s = loop.status();
  EXPECT_GT(s.hal_errors, 10u);
  EXPECT_GT(s.recoveries, 10u);
  EXPECT_GT(b->errors, 10u) << "on_error was called for every failure";
  std::lock_guard lock(b->m);
  const auto& w = b->written;
  ASSERT_GT(w.size(), 49u + 20u + 3u);
  for (std::size_t i = 0; i < 49; ++i) ASSERT_EQ(w[i].targets[0], 1) << i;
  for (std::size_t i = 49; i < 69; ++i) ASSERT_EQ(w[i].targets[0], 128) << "fallback after recovery, write " << i;
  EXPECT_EQ(w[69].targets[0], 1) << "the controller resumes after the hold";
  for (std::size_t i = w.size() - 3; i < w.size(); ++i) EXPECT_EQ(w[i].targets[0], 128) << "stops in the fallback";
}

TEST(ControlLoop, TorqueOffFallback) {
  auto backend = std::make_unique<hal_test::FailingBackend>();
  hal_test::FailingBackend* b = backend.get();
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 0;
  config.realtime = false;
  config.fallback = daemon::FallbackPolicy::torque_off;
  daemon::ControlLoop loop(hw, nullptr, config, stand_pose());
  loop.start();  // no controller: the fallback
  ASSERT_TRUE(wait_until([&] { return b->writes >= 20; }, 30s, 0ms));
  loop.stop();
  std::lock_guard lock(b->m);
  for (const auto& c : b->written) EXPECT_FALSE(c.torque_enabled);
}

// Trials on the robot (daemon/on_robot.hpp) borrow the HAL between two ticks: the loop
// ticks nothing while it is lent, says so, lends it to one borrower at a time, and ticks on
// once it is given back.
TEST(ControlLoop, LendsItsHalBetweenTicksAndTicksOnWhenItComesBack) {
  auto backend = std::make_unique<CheckingBackend>();
  CheckingBackend* b = backend.get();
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 0;
  config.realtime = false;
  daemon::ControlLoop loop(hw, nullptr, config, stand_pose());
  EXPECT_FALSE(loop.lend(100ms));  // not running: nothing to lend
  loop.start();
  ASSERT_TRUE(wait_until([&] { return b->writes >= 50; }, 30s, 0ms));
  ASSERT_TRUE(loop.lend(5s));
  EXPECT_EQ(loop.status().mode, daemon::LoopMode::trials);
  EXPECT_FALSE(loop.lend(100ms)) << "one borrower at a time";
  const std::uint64_t ticks = loop.status().ticks;
  const std::uint64_t writes = b->writes;
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(loop.status().ticks, ticks);
  EXPECT_EQ(b->writes, writes);  // the borrower has the HAL to itself
  EXPECT_EQ(hw.state(), hal::State::active);
  loop.give_back();
  ASSERT_TRUE(wait_until([&] { return b->writes >= writes + 50; }, 30s, 0ms));
  EXPECT_NE(loop.status().mode, daemon::LoopMode::trials);
  EXPECT_GT(loop.status().ticks, ticks);
  ASSERT_TRUE(loop.lend(5s)) << "given back: lent again";
  loop.give_back();
  loop.stop();
}

TEST(ControlLoop, PacedAtItsRateAndSaysWhetherItIsRealTime) {
  auto backend = std::make_unique<hal_test::FailingBackend>();
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 4;  // 500 ticks per second
  daemon::ControlLoop loop(hw, nullptr, config, stand_pose());
  loop.start();
  ASSERT_TRUE(wait_until([&] { return loop.status().ticks > 0; }, 30s, 1ms));
  // a window of ~0.5 s, timed on both sides of each status() (this thread may be
  // preempted too on a loaded machine)
  const auto t0a = std::chrono::steady_clock::now();
  const auto before = loop.status();
  const auto t0b = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(500ms);
  const auto t1a = std::chrono::steady_clock::now();
  const auto after = loop.status();
  const auto t1b = std::chrono::steady_clock::now();
  loop.stop();
  const auto s = loop.status();
  const double rate = 500;  // ticks per second
  const double longest = std::chrono::duration<double>(t1b - t0a).count() * rate;
  const double shortest = std::chrono::duration<double>(t1a - t0b).count() * rate;
  const auto ticks = static_cast<double>(after.ticks - before.ticks);
  // Never faster than its rate. As fast, unless the machine kept it from its schedule: a
  // tick that ends after the next deadline is a miss, and the loop restarts its schedule
  // from then (it does not catch up). Without a miss it kept pace, however loaded the machine.
  EXPECT_LE(ticks, longest * 1.02 + 3);
  if (after.deadline_misses == before.deadline_misses) {
    EXPECT_GE(ticks, shortest * 0.98 - 3);
  } else {
    std::cerr << "loaded machine: " << after.deadline_misses - before.deadline_misses << " deadline misses, "
              << ticks << " ticks in a window of " << shortest << ".." << longest << "\n";
  }
  if (!s.realtime) {
    EXPECT_NE(s.realtime_note.find("SCHED_FIFO"), std::string::npos) << s.realtime_note;
  }
  std::uint64_t counted = 0;
  for (auto n : s.tick_histogram) counted += n;
  EXPECT_EQ(counted, s.ticks);
}

// A walker that falls is held in the stand pose while it is down; stood up again (here by
// the SimHal, after reset_after_fall_s) and upright for resume_upright_ticks, it starts
// its gait afresh and walks on. (Resumed mid-stride instead, a walker is jerked from the
// stand pose into its next fall.) The fall: a limp knee, cleared while the robot is down.
TEST(ControlLoop, AFallenWalkerIsHeldAndStartsAfreshOnceStoodUp) {
  const auto model = daemon_test::elvina();
  auto backend = std::make_unique<hal::SimHal>(model);
  hal::SimHal* sim = backend.get();
  hal::HardwareComponent hw(std::move(backend));
  daemon::LoopConfig config;
  config.time_scale = 0;
  config.realtime = false;
  daemon::ControlLoop loop(hw, nullptr, config, sim::start_pose(*model));
  loop.deploy(std::make_shared<const daemon::DeployedController>(daemon_test::walker()));
  loop.start();
  const auto wait_ticks = [&](std::uint64_t n) {  // free running: a few seconds even under load
    const std::uint64_t until = sim->truth().ticks + n;
    return wait_until([&] { return sim->truth().ticks >= until; }, 120s, 1ms);
  };
  ASSERT_TRUE(wait_ticks(125 * 5));
  EXPECT_EQ(loop.status().falls, 0u) << "walks";
  sim->inject(models::FaultSet::parse("knee_l:limp;knee_r:limp"));
  ASSERT_TRUE(wait_until([&] { return loop.status().mode == daemon::LoopMode::fallen; }, 60s, 1ms))
      << "two limp knees topple it";
  sim->clear_all();
  const std::uint64_t fallback_before = loop.status().fallback_ticks;
  ASSERT_TRUE(wait_until([&] { return loop.status().mode == daemon::LoopMode::running; }, 60s, 1ms))
      << "walks again once stood up";
  EXPECT_GE(loop.status().fallback_ticks - fallback_before, static_cast<std::uint64_t>(config.resume_upright_ticks))
      << "held while down and until upright for resume_upright_ticks";
  const double forward = sim->truth().forward_m;
  ASSERT_TRUE(wait_ticks(125 * 60));
  const auto s = loop.status();
  loop.stop();
  EXPECT_EQ(s.falls, 1u);
  EXPECT_EQ(sim->truth().falls, 1);
  EXPECT_GT(sim->truth().forward_m - forward, 1.5) << "a minute of walking after the stand-up";
}

}  // namespace
