#include "daemon/control_tick.hpp"

#include <cmath>

namespace regait::daemon {

DeployedController::DeployedController(evolution::Genome g, const sim::EvaluationConfig& config,
                                       const evolution::JointLayout& joint_layout)
    : genome(std::move(g)),
      hash(evolution::content_hash(genome)),
      program(std::make_shared<const evolution::Program>(genome)),
      settings(config.controller),
      mirror(joint_layout) {
  // the loop builds its controller from these on the tick, where it must not throw
  evolution::VrmController check(program, settings, mirror);
}

const char* to_string(FallbackPolicy policy) noexcept {
  return policy == FallbackPolicy::hold_stand ? "hold_stand" : "torque_off";
}

const char* to_string(LoopMode mode) noexcept {
  switch (mode) {
    case LoopMode::starting: return "starting";
    case LoopMode::running: return "running";
    case LoopMode::fallback: return "fallback";
    case LoopMode::fallen: return "fallen";
    case LoopMode::hal_error: return "hal_error";
    case LoopMode::stopped: return "stopped";
    case LoopMode::trials: return "trials";
  }
  return "?";
}

ControlTick::ControlTick(const LoopConfig& config, evolution::JointUnits stand_pose)
    : config_(config), stand_pose_(stand_pose), cos_fall_tilt_(std::cos(config.fall_tilt_rad)) {
  for (int j = 0; j < hal::kJointCount; ++j) fallback_command_.targets[j] = evolution::to_servo_units(stand_pose_[j]);
  fallback_command_.torque_enabled = config_.fallback == FallbackPolicy::hold_stand;
  command_ = fallback_command_;
  command_.torque_enabled = true;
}

void ControlTick::set_controller(evolution::Controller* controller) noexcept {
  controller_ = controller;
  if (controller_) controller_->reset(stand_pose_);
}

// True while the robot is down (or not yet upright for resume_upright_ticks again).
bool ControlTick::track_fall(TickReport& report) noexcept {
  if (!frame_.imu.present) return false;
  // tilt of the body's up axis from vertical, from roll and pitch
  const bool tilted = cos_tilt(frame_.imu) < cos_fall_tilt_;
  if (tilted) {
    report.fell = !fallen_;
    fallen_ = true;
    upright_ticks_ = 0;
    return true;
  }
  if (!fallen_) return false;
  if (++upright_ticks_ < config_.resume_upright_ticks) return true;
  fallen_ = false;
  if (controller_) controller_->reset(stand_pose_);
  return false;
}

void ControlTick::write_fallback(hal::HardwareComponent& hardware, TickReport& report) noexcept {
  command_ = fallback_command_;
  report.fallback = true;
  if (hardware.write(command_) != hal::Status::ok) report.hal_error = true;
}

TickReport ControlTick::run(hal::HardwareComponent& hardware, FrameObserver* observer) noexcept {
  TickReport report;
  if (hardware.state() != hal::State::active) {
    // Fallback while the HAL is down: nothing can be sent; try to recover now and then.
    report.mode = LoopMode::hal_error;
    report.fallback = true;
    if (error_ticks_++ % static_cast<std::uint64_t>(config_.recovery_interval_ticks) == 0) {
      // A recovery is a lifecycle transition, not a tick: it may allocate.
      report.recovery_attempted = true;
      report.recovered = hardware.state() == hal::State::error ? hardware.recover() && hardware.activate()
                                                               : hardware.activate();
      if (report.recovered) {
        hold_ticks_ = config_.fallback_hold_ticks;
        error_ticks_ = 0;
      }
    }
    return report;
  }
  if (hardware.read(frame_) != hal::Status::ok) {
    report.mode = LoopMode::hal_error;
    report.hal_error = true;
    return report;
  }
  report.read = true;
  if (observer) observer->observe(frame_, command_);
  if (track_fall(report)) {
    report.mode = LoopMode::fallen;
    write_fallback(hardware, report);
  } else if (hold_ticks_ > 0 || !controller_) {
    if (hold_ticks_ > 0 && --hold_ticks_ == 0 && controller_) controller_->reset(stand_pose_);
    report.mode = LoopMode::fallback;
    write_fallback(hardware, report);
  } else {
    for (int j = 0; j < hal::kJointCount; ++j) measured_[j] = frame_.joints[j].position_units;
    command_.torque_enabled = true;
    controller_->step(measured_, command_.targets);
    report.mode = LoopMode::running;
    if (hardware.write(command_) != hal::Status::ok) report.hal_error = true;
  }
  if (report.hal_error) report.mode = LoopMode::hal_error;
  return report;
}

bool ControlTick::hold_fallback(hal::HardwareComponent& hardware) noexcept {
  if (hardware.state() != hal::State::active || hardware.read(frame_) != hal::Status::ok) return false;
  TickReport ignored;
  write_fallback(hardware, ignored);
  return true;
}

}  // namespace regait::daemon
