#include <algorithm>
#include <cstdint>
#include <exception>
#include <utility>

#include "hal/backend.hpp"

namespace regait::hal {

const char* to_string(State state) noexcept {
  switch (state) {
    case State::unconfigured: return "unconfigured";
    case State::inactive: return "inactive";
    case State::active: return "active";
    case State::error: return "error";
  }
  return "?";
}

const char* to_string(Status status) noexcept {
  switch (status) {
    case Status::ok: return "ok";
    case Status::error: return "error";
    case Status::deactivate: return "deactivate";
  }
  return "?";
}

HardwareComponent::HardwareComponent(std::unique_ptr<Backend> backend) : backend_(std::move(backend)) {}

template <typename F>
bool HardwareComponent::lifecycle(const char* what, F&& call) {
  bool ok = false;
  try {
    ok = call();
    if (!ok) last_error_ = std::string(what) + " failed";
  } catch (const std::exception& e) {
    last_error_ = std::string(what) + " threw: " + e.what();
  } catch (...) {
    last_error_ = std::string(what) + " threw";
  }
  return ok;
}

bool HardwareComponent::configure() {
  if (state_ != State::unconfigured) return false;
  if (!lifecycle("on_configure", [&] { return backend_->on_configure(); })) {
    state_ = State::error;
    return false;
  }
  state_ = State::inactive;
  return true;
}

bool HardwareComponent::activate() {
  if (state_ != State::inactive) return false;
  if (!lifecycle("on_activate", [&] { return backend_->on_activate(); })) {
    state_ = State::error;
    return false;
  }
  state_ = State::active;
  return true;
}

bool HardwareComponent::deactivate() {
  if (state_ != State::active) return false;
  if (!lifecycle("on_deactivate", [&] { return backend_->on_deactivate(); })) {
    state_ = State::error;
    return false;
  }
  state_ = State::inactive;
  return true;
}

bool HardwareComponent::recover() {
  if (state_ != State::error) return false;
  if (tick_error_) {
    last_error_ = tick_error_;
    tick_error_ = nullptr;
  }
  if (!lifecycle("on_error", [&] { return backend_->on_error(); })) return false;
  state_ = State::unconfigured;
  return configure();
}

Status HardwareComponent::read(Frame& frame) noexcept {
  if (state_ != State::active) return Status::error;
  const Status s = backend_->read(frame);
  for (int j = 0; j < kJointCount; ++j)
    frame.joints[j].position_units += (*correction_)[j].load(std::memory_order_relaxed);
  if (s == Status::error) {
    state_ = State::error;
    tick_error_ = "read returned error";
  } else if (s == Status::deactivate) {
    state_ = State::inactive;
  }
  return s;
}

Status HardwareComponent::write(const Command& command) noexcept {
  if (state_ != State::active) return Status::error;
  Command corrected = command;
  for (int j = 0; j < kJointCount; ++j)
    corrected.targets[j] = static_cast<std::uint8_t>(
        std::clamp(static_cast<int>(command.targets[j]) - (*correction_)[j].load(std::memory_order_relaxed), 0, 255));
  const Status s = backend_->write(corrected);
  if (s == Status::error) {
    state_ = State::error;
    tick_error_ = "write returned error";
  } else if (s == Status::deactivate) {
    state_ = State::inactive;
  }
  return s;
}

void HardwareComponent::set_correction(int joint, int units) noexcept {
  if (joint >= 0 && joint < kJointCount) (*correction_)[joint].store(units, std::memory_order_relaxed);
}

int HardwareComponent::correction(int joint) const noexcept {
  return joint >= 0 && joint < kJointCount ? (*correction_)[joint].load(std::memory_order_relaxed) : 0;
}

std::array<int, kJointCount> HardwareComponent::corrections() const noexcept {
  std::array<int, kJointCount> out{};
  for (int j = 0; j < kJointCount; ++j) out[j] = (*correction_)[j].load(std::memory_order_relaxed);
  return out;
}

}  // namespace regait::hal
