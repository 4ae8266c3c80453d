#include "daemon/control_loop.hpp"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "base/log.hpp"

namespace regait::daemon {

namespace {

std::int64_t now_ns() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

timespec to_timespec(std::int64_t ns) noexcept {
  return {static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

void atomic_max(std::atomic<double>& a, double v) noexcept {
  double cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

}  // namespace

struct ControlLoop::Slot {
  std::shared_ptr<const DeployedController> controller;  // null: the fallback
};

ControlLoop::ControlLoop(hal::HardwareComponent& hardware, FrameObserver* observer, LoopConfig config,
                         evolution::JointUnits stand_pose)
    : hardware_(hardware), observer_(observer), config_(config), tick_(config, stand_pose) {
  if (!(config_.rate_hz > 0)) throw std::invalid_argument("rate_hz must be > 0");
  if (!(config_.time_scale >= 0)) throw std::invalid_argument("time_scale must be >= 0");
  for (int j = 0; j < hal::kJointCount; ++j) last_targets_[j].store(tick_.command().targets[j]);
}

ControlLoop::~ControlLoop() { stop(); }

void ControlLoop::start() {
  if (thread_.joinable()) return;
  stop_ = false;
  thread_ = std::thread([this] { run(); });
}

void ControlLoop::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(publish_mutex_);
  free_retired();
}

void ControlLoop::deploy(std::shared_ptr<const DeployedController> controller) {
  std::lock_guard lock(publish_mutex_);
  owned_.push_back(std::make_unique<Slot>(Slot{controller}));
  last_deployed_ = std::move(controller);
  Slot* previous = pending_.exchange(owned_.back().get(), std::memory_order_acq_rel);
  if (previous) {
    // never taken up by the tick: free it now
    std::erase_if(owned_, [&](const auto& s) { return s.get() == previous; });
  }
  free_retired();
}

bool ControlLoop::lend(std::chrono::milliseconds timeout) {
  if (!thread_.joinable()) return false;
  bool free = false;
  if (!borrowed_.compare_exchange_strong(free, true, std::memory_order_acq_rel)) return false;  // lent to another
  lend_requested_.store(true, std::memory_order_release);
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!lent_.load(std::memory_order_acquire)) {
    if (std::chrono::steady_clock::now() >= end || stop_.load(std::memory_order_relaxed)) {
      lend_requested_.store(false, std::memory_order_release);
      // it may have stopped at the last moment: wait for it to tick again
      while (lent_.load(std::memory_order_acquire) && thread_.joinable()) std::this_thread::yield();
      borrowed_.store(false, std::memory_order_release);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  return true;
}

void ControlLoop::give_back() {
  if (!borrowed_.load(std::memory_order_acquire)) return;
  lend_requested_.store(false, std::memory_order_release);
  borrowed_.store(false, std::memory_order_release);
}

std::shared_ptr<const DeployedController> ControlLoop::deployed() const {
  std::lock_guard lock(publish_mutex_);
  return last_deployed_;
}

// Publisher side, under publish_mutex_: frees the slots the tick has let go of.
void ControlLoop::free_retired() {
  std::size_t tail = retire_tail_.load(std::memory_order_relaxed);
  const std::size_t head = retire_head_.load(std::memory_order_acquire);
  for (; tail != head; ++tail) {
    Slot* s = retired_[tail % kRetireRing].load(std::memory_order_relaxed);
    std::erase_if(owned_, [&](const auto& o) { return o.get() == s; });
  }
  retire_tail_.store(tail, std::memory_order_release);
}

hal::Command ControlLoop::last_command() const noexcept {
  hal::Command c;
  for (int j = 0; j < hal::kJointCount; ++j) c.targets[j] = last_targets_[j].load(std::memory_order_relaxed);
  c.torque_enabled = last_torque_.load(std::memory_order_relaxed);
  return c;
}

void ControlLoop::publish_frame() noexcept {
  frames_[frame_back_] = tick_.frame();
  frame_back_ = frame_middle_.exchange(static_cast<std::uint8_t>(frame_back_ | kFrameFresh), std::memory_order_acq_rel) &
                static_cast<std::uint8_t>(kFrameFresh - 1);
}

std::optional<hal::Frame> ControlLoop::latest_frame() const {
  std::lock_guard lock(frame_read_mutex_);
  if (frame_middle_.load(std::memory_order_acquire) & kFrameFresh) {
    frame_front_ = frame_middle_.exchange(frame_front_, std::memory_order_acq_rel) & static_cast<std::uint8_t>(kFrameFresh - 1);
    frame_seen_ = true;
  }
  if (!frame_seen_) return std::nullopt;
  return frames_[frame_front_];
}

LoopStatus ControlLoop::status() const {
  LoopStatus s;
  s.mode = mode_.load();
  s.realtime = realtime_.load();
  s.ticks = ticks_.load();
  s.deadline_misses = misses_.load();
  s.hal_errors = hal_errors_.load();
  s.recoveries = recoveries_.load();
  s.fallback_ticks = fallback_ticks_.load();
  s.falls = falls_.load();
  s.swaps = swaps_.load();
  for (std::size_t b = 0; b < histogram_.size(); ++b) s.tick_histogram[b] = histogram_[b].load();
  s.tick_sum_us = tick_sum_us_.load();
  s.max_tick_us = max_tick_us_.load();
  s.hal_state = hal::to_string(hal_state_.load());
  std::lock_guard lock(publish_mutex_);
  s.realtime_note = realtime_note_;
  s.hal_last_error = hal_error_;
  // The active slot is freed only under this mutex, after the tick has retired it.
  if (const Slot* a = active_.load(std::memory_order_acquire); a && a->controller) s.genome_hash = a->controller->hash;
  return s;
}

void ControlLoop::set_realtime() {
  std::string note;
  if (!config_.realtime) {
    note = "disabled by configuration";
  } else {
    sched_param param{};
    param.sched_priority = config_.realtime_priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (rc == 0) {
      realtime_ = true;
      log::info("loop.realtime", {{"policy", "SCHED_FIFO"}, {"priority", std::to_string(config_.realtime_priority)}});
      return;
    }
    note = std::string("SCHED_FIFO refused: ") + std::strerror(rc) +
           " (needs CAP_SYS_NICE or an rtprio limit); running at normal priority";
  }
  log::warn("loop.realtime", {{"realtime", "false"}, {"reason", note}});
  std::lock_guard lock(publish_mutex_);
  realtime_note_ = note;
}

// ---- the loop thread ---------------------------------------------------------------

bool ControlLoop::take_pending() noexcept {
  // Only when the retire ring has room for the slot being replaced.
  const std::size_t head = retire_head_.load(std::memory_order_relaxed);
  if (head - retire_tail_.load(std::memory_order_acquire) >= kRetireRing) return false;
  if (!pending_.load(std::memory_order_relaxed)) return false;
  Slot* next = pending_.exchange(nullptr, std::memory_order_acq_rel);
  if (!next) return false;
  if (next->controller) {
    const DeployedController& d = *next->controller;
    // No allocation: the controller shares the program the slot keeps alive.
    controller_.emplace(d.program, d.settings, d.mirror);
    tick_.set_controller(&*controller_);
  } else {
    tick_.set_controller(nullptr);
    controller_.reset();
  }
  // active_ first: once the publisher sees the old slot retired, status() no longer reaches it.
  active_.store(next, std::memory_order_release);
  if (running_) {
    retired_[head % kRetireRing].store(running_, std::memory_order_relaxed);
    retire_head_.store(head + 1, std::memory_order_release);
  }
  running_ = next;
  return true;
}

void ControlLoop::record_duration(double us) noexcept {
  std::size_t b = 0;
  while (b < kTickBucketsUs.size() && us > kTickBucketsUs[b]) ++b;
  histogram_[b].fetch_add(1, std::memory_order_relaxed);
  tick_sum_us_.store(tick_sum_us_.load(std::memory_order_relaxed) + us, std::memory_order_relaxed);
  atomic_max(max_tick_us_, us);
}

void ControlLoop::count(const TickReport& r) noexcept {
  mode_.store(r.mode, std::memory_order_relaxed);
  if (r.hal_error) hal_errors_.fetch_add(1, std::memory_order_relaxed);
  if (r.fallback) fallback_ticks_.fetch_add(1, std::memory_order_relaxed);
  if (r.fell) falls_.fetch_add(1, std::memory_order_relaxed);
  if (r.recovered) recoveries_.fetch_add(1, std::memory_order_relaxed);
}

void ControlLoop::tick() noexcept {
  const bool swapped = take_pending();
  const TickReport report = tick_.run(hardware_, observer_);
  if (swapped) {
    swap_frame_.store(report.read ? tick_.frame().sequence : 0, std::memory_order_relaxed);
    swaps_.fetch_add(1, std::memory_order_release);
  }
  count(report);
  if (report.recovery_attempted) {
    std::unique_lock lock(publish_mutex_, std::try_to_lock);
    if (lock.owns_lock()) hal_error_ = hardware_.last_error();
  }
  if (report.read) publish_frame();
  const hal::Command& command = tick_.command();
  for (int j = 0; j < hal::kJointCount; ++j) last_targets_[j].store(command.targets[j], std::memory_order_relaxed);
  last_torque_.store(command.torque_enabled, std::memory_order_relaxed);
  hal_state_.store(hardware_.state(), std::memory_order_relaxed);
}

void ControlLoop::run() noexcept {
  set_realtime();
  try {
    if (hardware_.state() == hal::State::unconfigured) hardware_.configure();
    if (hardware_.state() == hal::State::inactive) hardware_.activate();
  } catch (...) {
  }
  {
    std::lock_guard lock(publish_mutex_);
    hal_error_ = hardware_.last_error();
  }
  hal_state_.store(hardware_.state());
  const bool paced = config_.time_scale > 0;
  const auto period_ns = static_cast<std::int64_t>(1e9 / (config_.rate_hz * (paced ? config_.time_scale : 1.0)));
  std::int64_t next = now_ns();
  while (!stop_.load(std::memory_order_relaxed)) {
    if (lend_requested_.load(std::memory_order_acquire)) {
      // the HAL is lent (lend()): tick nothing until it comes back
      const LoopMode before = mode_.load(std::memory_order_relaxed);
      mode_.store(LoopMode::trials, std::memory_order_relaxed);
      lent_.store(true, std::memory_order_release);
      const timespec pause{0, 1'000'000};
      while (lend_requested_.load(std::memory_order_acquire) && !stop_.load(std::memory_order_relaxed)) {
        clock_nanosleep(CLOCK_MONOTONIC, 0, &pause, nullptr);
      }
      mode_.store(before, std::memory_order_relaxed);
      lent_.store(false, std::memory_order_release);
      next = now_ns();  // a fresh schedule: the time lent is no deadline missed
      continue;
    }
    const std::int64_t begin = now_ns();
    tick();
    const std::int64_t end = now_ns();
    ticks_.fetch_add(1, std::memory_order_relaxed);
    record_duration(static_cast<double>(end - begin) / 1e3);
    if (!paced) continue;
    next += period_ns;
    if (end > next) {
      // Late: count it and start again from now rather than rushing to catch up.
      misses_.fetch_add(1, std::memory_order_relaxed);
      next = end;
      continue;
    }
    const timespec wake = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
    }
  }
  // End in the fallback pose.
  std::int64_t wake_ns = now_ns();
  for (int t = 0; t < config_.stop_fallback_ticks && hardware_.state() == hal::State::active; ++t) {
    if (tick_.hold_fallback(hardware_)) fallback_ticks_.fetch_add(1, std::memory_order_relaxed);
    if (paced) {
      wake_ns += period_ns;
      const timespec wake = to_timespec(wake_ns);
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr);
    }
  }
  for (int j = 0; j < hal::kJointCount; ++j) last_targets_[j].store(tick_.command().targets[j]);
  last_torque_.store(tick_.command().torque_enabled);
  if (hardware_.state() == hal::State::active) hardware_.deactivate();
  hal_state_.store(hardware_.state());
  mode_.store(LoopMode::stopped);
}

}  // namespace regait::daemon
