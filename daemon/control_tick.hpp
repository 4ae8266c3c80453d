// The control tick, written once (DESIGN.md section 2):
//   frame = hal.read() -> observer.observe(frame, last command) -> controller.step -> hal.write
// with the robot's safety around it: the fallback while the HAL is in error (and a
// recovery attempt now and then), after a recovery, while no controller runs, and while
// the robot is down. The ControlLoop runs it on its real-time thread; the supervisor's
// simulations of the robot (TwinWalk: the tilt profile) and the tests run the very same
// function on the simulated twin, so what is simulated is what the robot runs.
//
// A robot that falls (the IMU's tilt beyond fall_tilt_rad) gets the fallback: a gait run
// on the floor only strains the servos. Once it has been upright again for
// resume_upright_ticks (stood up by a person, or by the SimHal), the controller starts
// afresh from the stand pose, as on its first tick: a controller resumed mid-stride from
// the stand pose jerks the robot into the next fall.
//
// Threads: one at a time (the loop's, or the simulating thread). run() does not allocate,
// lock or log, except when it tries to recover the HAL (a lifecycle transition).
#pragma once

#include <array>
#include <cmath>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>

#include "evolution/controller.hpp"
#include "evolution/genome.hpp"
#include "evolution/program.hpp"
#include "hal/backend.hpp"
#include "sim/evaluation_config.hpp"

namespace regait::daemon {

static_assert(hal::kJointCount == evolution::kJointCount, "one joint per VRM I/O register");

// What the loop runs: a genome compiled once, with the evaluation's controller settings
// (so the robot runs exactly what the simulator scored). Immutable once built.
struct DeployedController {
  DeployedController(evolution::Genome genome, const sim::EvaluationConfig& config,
                     const evolution::JointLayout& layout);  // sim::joint_layout of the model
  evolution::Genome genome;
  std::string hash;  // content hash
  std::shared_ptr<const evolution::Program> program;
  evolution::VrmSettings settings;
  evolution::JointLayout mirror;
};

// The cosine of the body's up axis' tilt from vertical, from the IMU's roll and pitch.
inline double cos_tilt(const hal::ImuFrame& imu) noexcept {
  return std::cos(imu.orientation[0]) * std::cos(imu.orientation[1]);
}

enum class FallbackPolicy { hold_stand, torque_off };
const char* to_string(FallbackPolicy policy) noexcept;

struct LoopConfig {
  double rate_hz = 125.0;      // control ticks per second (of robot time)
  double time_scale = 1.0;     // robot seconds per wall second; 0: as fast as possible
  FallbackPolicy fallback = FallbackPolicy::hold_stand;
  bool realtime = true;        // try SCHED_FIFO
  int realtime_priority = 40;  // 1..99
  int recovery_interval_ticks = 125;  // ticks between attempts to recover the HAL
  int fallback_hold_ticks = 125;      // ticks of fallback after a recovery
  int stop_fallback_ticks = 13;       // ticks of fallback written before stopping
  double fall_tilt_rad = 1.0471975511965976;  // IMU tilt from vertical beyond this: fallen (60°)
  int resume_upright_ticks = 125;     // upright this long after a fall: the controller starts again
};

// Sees every frame on the tick (the fault detector). Must be allocation-free and fast.
class FrameObserver {
 public:
  virtual ~FrameObserver() = default;
  virtual void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept = 0;
};

// Several observers behind the tick's one (the detector and the odometry): each sees
// every frame, in the order added. Fixed capacity, no allocation; filled before the
// loop starts (add() is not for the tick's thread while it runs).
class ObserverChain final : public FrameObserver {
 public:
  static constexpr int kCapacity = 4;
  ObserverChain() = default;
  // Null entries are skipped; throws std::length_error beyond kCapacity.
  ObserverChain(std::initializer_list<FrameObserver*> observers) {
    for (FrameObserver* o : observers) add(o);
  }
  void add(FrameObserver* observer) {
    if (observer == nullptr) return;
    if (count_ >= kCapacity) throw std::length_error("ObserverChain: more than 4 observers");
    observers_[count_++] = observer;
  }
  int size() const noexcept { return count_; }
  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override {
    for (int i = 0; i < count_; ++i) observers_[i]->observe(frame, last_command);
  }

 private:
  std::array<FrameObserver*, kCapacity> observers_{};
  int count_ = 0;
};

// trials: the loop has lent the HAL to trials on the robot (ControlLoop::lend) and ticks nothing.
enum class LoopMode { starting, running, fallback, fallen, hal_error, stopped, trials };
const char* to_string(LoopMode mode) noexcept;

// What one tick did, for the caller's counters.
struct TickReport {
  LoopMode mode = LoopMode::running;
  bool read = false;                // a frame was read (frame() is this tick's)
  bool hal_error = false;           // read or write failed
  bool fallback = false;            // the fallback was sent, or held while the HAL is down
  bool fell = false;                // the robot fell on this tick
  bool recovery_attempted = false;  // the HAL's recovery was tried (its last_error may be new)
  bool recovered = false;
};

class ControlTick {
 public:
  // `stand_pose`: the fallback posture and the pose a controller starts from.
  ControlTick(const LoopConfig& config, evolution::JointUnits stand_pose);

  // Runs `controller` (not owned; null: the fallback) from the next tick on, starting from
  // the stand pose. No allocation.
  void set_controller(evolution::Controller* controller) noexcept;
  evolution::Controller* controller() const noexcept { return controller_; }

  // One tick on `hardware`; `observer` (may be null) sees the frame before the step.
  TickReport run(hal::HardwareComponent& hardware, FrameObserver* observer) noexcept;
  // Reads and sends the fallback (the loop's last ticks before it stops); false if the
  // HAL is not active or the read failed.
  bool hold_fallback(hal::HardwareComponent& hardware) noexcept;

  const hal::Frame& frame() const noexcept { return frame_; }
  const hal::Command& command() const noexcept { return command_; }
  const hal::Command& fallback_command() const noexcept { return fallback_command_; }
  bool fallen() const noexcept { return fallen_; }

 private:
  bool track_fall(TickReport& report) noexcept;
  void write_fallback(hal::HardwareComponent& hardware, TickReport& report) noexcept;

  LoopConfig config_;
  evolution::JointUnits stand_pose_;
  hal::Command fallback_command_;
  double cos_fall_tilt_ = 0.5;

  evolution::Controller* controller_ = nullptr;
  hal::Frame frame_{};
  hal::Command command_{};
  evolution::JointUnits measured_{};
  int hold_ticks_ = 0;
  std::uint64_t error_ticks_ = 0;
  bool fallen_ = false;
  int upright_ticks_ = 0;  // since the IMU's tilt came back under fall_tilt_rad
};

}  // namespace regait::daemon
