// The hardware boundary, after ros2_control's SystemInterface and HardwareComponent
// (STYLE.md): a Backend implements a lifecycle and a per-tick read()/write(); the
// `final` HardwareComponent owns it and enforces the states, so a backend never has to.
//
//   unconfigured --configure--> inactive --activate--> active --deactivate--> inactive
//   any --(a lifecycle call fails, or read/write returns error)--> error
//   error --recover (on_error, then configure)--> inactive
//
// Threads: the lifecycle calls belong to the thread that owns the component (the
// control loop's, once it runs); read() and write() are part of the real-time tick and
// must be fast, never throw, never block on other threads.
#pragma once

#include <array>
#include <atomic>
#include <memory>
#include <string>

#include "hal/frame.hpp"

namespace regait::hal {

// What a tick call returns (ros2_control's return_type).
enum class Status {
  ok,
  error,       // the hardware failed: the component goes to `error`
  deactivate,  // the hardware asks to be deactivated (e.g. an emergency stop)
};

enum class State { unconfigured, inactive, active, error };
const char* to_string(State state) noexcept;
const char* to_string(Status status) noexcept;

class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::string name() const = 0;
  // Lifecycle: return false for failure (the component goes to `error`). May allocate
  // and block; never called on a tick. Exceptions are caught and count as failure.
  virtual bool on_configure() = 0;
  virtual bool on_activate() = 0;
  virtual bool on_deactivate() = 0;
  // After a failure; true: the backend can be configured again.
  virtual bool on_error() = 0;
  // The tick: fill `frame` / send `command`. Real-time: fast, noexcept.
  virtual Status read(Frame& frame) noexcept = 0;
  virtual Status write(const Command& command) noexcept = 0;
};

// Owns a backend and enforces the lifecycle: read/write only when active (else they
// return error without calling the backend, and do not change the state).
class HardwareComponent final {
 public:
  explicit HardwareComponent(std::unique_ptr<Backend> backend);

  State state() const noexcept { return state_; }
  Backend& backend() noexcept { return *backend_; }
  const Backend& backend() const noexcept { return *backend_; }
  // The message of the last failure ("read returned error", "on_activate threw: ...").
  const std::string& last_error() const noexcept { return last_error_; }

  // Each returns true if the transition happened. A call from the wrong state is
  // refused (false, state unchanged); a backend failure moves to `error`.
  bool configure();   // unconfigured -> inactive
  bool activate();    // inactive -> active
  bool deactivate();  // active -> inactive
  // error -> on_error -> unconfigured -> configure -> inactive; then activate() again.
  bool recover();

  // Tick calls, active only. A backend's `error` moves the component to `error` (its
  // on_error is called later by recover(), off the tick); `deactivate` moves it to
  // `inactive` (the backend already stopped; activate() starts it again).
  Status read(Frame& frame) noexcept;
  Status write(const Command& command) noexcept;

  // A calibration correction per joint, in servo units: the daemon's answer to a servo
  // that reaches command + `units` (a calibration error, daemon/offset_probe.hpp). From the
  // next tick on, write() sends command - units (clamped to 0..255) and read() reports
  // the position + units, so everything above the boundary sees the servo as calibrated.
  // Any thread (atomic per joint; a tick may see a change on one joint before another).
  void set_correction(int joint, int units) noexcept;
  int correction(int joint) const noexcept;
  std::array<int, kJointCount> corrections() const noexcept;

 private:
  template <typename F>
  bool lifecycle(const char* what, F&& call);
  std::unique_ptr<Backend> backend_;
  State state_ = State::unconfigured;
  std::string last_error_;
  const char* tick_error_ = nullptr;  // set on the tick (no allocation), copied later
  // behind a pointer: the component stays movable
  std::unique_ptr<std::array<std::atomic<int>, kJointCount>> correction_ =
      std::make_unique<std::array<std::atomic<int>, kJointCount>>();
};

}  // namespace regait::hal
