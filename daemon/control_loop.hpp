// The control loop (DESIGN.md section 2): its own thread, a fixed rate, absolute-time
// sleeping, SCHED_FIFO where permitted. Every tick, in this order:
//   frame = hal.read() -> observer.observe(frame, last command) -> controller.step -> hal.write
// The controller is an immutable compiled program (DeployedController) published by any
// thread with deploy(); the loop picks it up at the start of the next tick, never inside
// one. The tick path does not allocate, lock or log: a deployed controller is handed over
// through an atomic pointer, and the one it replaces goes back through a fixed ring for
// the publishing side to free (an RCU-style deferred free; docs/daemon.md).
//
// What a tick does (fallback on HAL errors, after a recovery, while the robot is down)
// is ControlTick's (daemon/control_tick.hpp), the one tick function of the project.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/control_tick.hpp"
#include "evolution/controller.hpp"
#include "hal/backend.hpp"

namespace regait::daemon {

// Upper bounds of the tick duration histogram's buckets, µs (the last bucket is +Inf).
inline constexpr std::array<double, 9> kTickBucketsUs = {50, 100, 200, 500, 1000, 2000, 4000, 8000, 16000};

struct LoopStatus {
  LoopMode mode = LoopMode::starting;
  bool realtime = false;           // SCHED_FIFO in effect
  std::string realtime_note;       // why not, when not
  std::uint64_t ticks = 0;         // ticks run (each reads once, or tries to recover)
  std::uint64_t deadline_misses = 0;
  std::uint64_t hal_errors = 0;
  std::uint64_t recoveries = 0;
  std::uint64_t fallback_ticks = 0;  // ticks that sent (or held) the fallback
  std::uint64_t falls = 0;           // times the robot fell (IMU tilt beyond fall_tilt_rad)
  std::uint64_t swaps = 0;           // controllers taken up
  std::array<std::uint64_t, kTickBucketsUs.size() + 1> tick_histogram{};  // counts per bucket
  double tick_sum_us = 0;            // µs, over all ticks (for a Prometheus histogram)
  double max_tick_us = 0;
  std::string genome_hash;           // the controller running ("" = none: fallback)
  std::string hal_state;
  std::string hal_last_error;
};

class ControlLoop {
 public:
  // `hardware` and `observer` (may be null) must outlive the loop. `stand_pose` is the
  // fallback posture and the pose a controller starts from.
  ControlLoop(hal::HardwareComponent& hardware, FrameObserver* observer, LoopConfig config,
              evolution::JointUnits stand_pose);
  ~ControlLoop();  // stops
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;

  // Configures and activates the hardware (on the loop's thread) and starts ticking.
  void start();
  // Ends the loop in the fallback pose, deactivates the hardware, joins. Idempotent.
  void stop();

  // Any thread: lends the HAL to another thread (trials on the robot, daemon/on_robot.hpp).
  // The loop finishes its tick and then ticks nothing, leaving the HAL active and as last
  // commanded, until give_back(); its mode reads `trials`. Returns true once the loop has
  // stopped ticking, false if it did not within `timeout` (or does not run: then nothing
  // is lent). On give_back() the loop starts a fresh schedule (no deadline misses for the
  // time lent) and takes up whatever was deployed meanwhile. One borrower at a time: lend()
  // while the HAL is lent returns false at once.
  bool lend(std::chrono::milliseconds timeout);
  void give_back();

  // Any thread: the loop runs `controller` from its next tick on (null: the fallback).
  void deploy(std::shared_ptr<const DeployedController> controller);
  // The controller the loop runs or is about to (the last deployed).
  std::shared_ptr<const DeployedController> deployed() const;

  LoopStatus status() const;
  // Any thread: controllers taken up so far, and the sequence of the first frame the last
  // one ran on (0: none yet). After deploy(), swaps() moving on says it runs.
  std::uint64_t swaps() const noexcept { return swaps_.load(std::memory_order_acquire); }
  std::uint64_t swap_frame() const noexcept { return swap_frame_.load(std::memory_order_acquire); }
  const LoopConfig& config() const noexcept { return config_; }
  // The last command written (a copy; any thread).
  hal::Command last_command() const noexcept;
  // The latest frame read (a copy; any thread; none before the first read). The tick
  // publishes through a triple buffer: it never waits for a reader.
  std::optional<hal::Frame> latest_frame() const;

 private:
  struct Slot;  // a deployed controller as the tick sees it
  void run() noexcept;
  void tick() noexcept;
  void count(const TickReport& report) noexcept;
  void publish_frame() noexcept;
  bool take_pending() noexcept;  // true if it took a controller up
  void free_retired();
  void record_duration(double us) noexcept;
  void set_realtime();

  hal::HardwareComponent& hardware_;
  FrameObserver* observer_;
  LoopConfig config_;

  // publishing side (mutex), never touched by the tick
  mutable std::mutex publish_mutex_;
  std::vector<std::unique_ptr<Slot>> owned_;       // every slot not yet freed
  std::shared_ptr<const DeployedController> last_deployed_;

  // hand-over: the publisher stores, the tick exchanges
  std::atomic<Slot*> pending_{nullptr};
  static constexpr std::size_t kRetireRing = 16;
  std::array<std::atomic<Slot*>, kRetireRing> retired_{};  // SPSC: tick pushes, publisher pops
  std::atomic<std::size_t> retire_head_{0};  // next to write (tick)
  std::atomic<std::size_t> retire_tail_{0};  // next to read (publisher)
  std::atomic<Slot*> active_{nullptr};       // for status()

  // latest frame: a triple buffer. The tick owns frames_[frame_back_], readers (one at a
  // time, under frame_read_mutex_) own frames_[frame_front_]; frame_middle_ holds the
  // third index plus kFrameFresh when the tick has published into it since the last read.
  static constexpr std::uint8_t kFrameFresh = 4;
  mutable std::array<hal::Frame, 3> frames_{};
  std::uint8_t frame_back_ = 0;                 // tick only
  mutable std::atomic<std::uint8_t> frame_middle_{1};
  mutable std::uint8_t frame_front_ = 2;        // guarded by frame_read_mutex_
  mutable bool frame_seen_ = false;             // guarded by frame_read_mutex_
  mutable std::mutex frame_read_mutex_;         // readers only, never the tick

  // the tick's own state
  Slot* running_ = nullptr;
  std::optional<evolution::VrmController> controller_;  // the running slot's, built in place
  ControlTick tick_;

  // counters (written by the tick, read by status())
  std::atomic<LoopMode> mode_{LoopMode::starting};
  std::atomic<std::uint64_t> ticks_{0}, misses_{0}, hal_errors_{0}, recoveries_{0}, fallback_ticks_{0},
      swaps_{0}, falls_{0};
  std::atomic<std::uint64_t> swap_frame_{0};
  std::array<std::atomic<std::uint64_t>, kTickBucketsUs.size() + 1> histogram_{};
  std::atomic<double> tick_sum_us_{0}, max_tick_us_{0};
  std::array<std::atomic<std::uint8_t>, hal::kJointCount> last_targets_{};
  std::atomic<bool> last_torque_{true};
  std::atomic<hal::State> hal_state_{hal::State::unconfigured};

  std::atomic<bool> realtime_{false};
  std::string realtime_note_;  // written before the loop starts ticking; guarded by publish_mutex_
  std::string hal_error_;      // guarded by publish_mutex_, copied off the tick
  std::atomic<bool> stop_{false};
  std::atomic<bool> lend_requested_{false};  // lend(): stop ticking after this tick
  std::atomic<bool> lent_{false};            // the loop has stopped ticking for the borrower
  std::atomic<bool> borrowed_{false};        // a borrower holds the HAL (from lend() to give_back())
  std::thread thread_;
};

// The HAL lent for a scope (ControlLoop::lend), given back on every way out of it.
class HalLoan {
 public:
  HalLoan(ControlLoop& loop, std::chrono::milliseconds timeout) : loop_(loop), lent_(loop.lend(timeout)) {}
  ~HalLoan() {
    if (lent_) loop_.give_back();
  }
  HalLoan(const HalLoan&) = delete;
  HalLoan& operator=(const HalLoan&) = delete;
  explicit operator bool() const noexcept { return lent_; }  // lent: false if the loop did not in time

 private:
  ControlLoop& loop_;
  bool lent_;
};

}  // namespace regait::daemon
