// The simulated twin walking a controller through the robot's own tick (ControlTick):
// a SimHal of the model (its sensor noise, heat and stand-ups), ticked on the calling
// thread as fast as it goes. The supervisor's predictions of what a gait does on the
// robot (the tilt profile) and the tests' walking robot are this, so that what is
// simulated is what the robot runs: measured inputs, falls and resumption included.
#pragma once

#include <memory>

#include "daemon/control_tick.hpp"
#include "evolution/controller.hpp"
#include "hal/sim_hal.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

class TwinWalk {
 public:
  // `controller` may be null (the fallback: standing). The twin is configured and
  // activated; the controller starts from the model's start pose.
  TwinWalk(std::shared_ptr<const models::RobotModel> model, std::unique_ptr<evolution::Controller> controller,
           const LoopConfig& config = {}, hal::SimHalOptions sim_options = {});
  // A deployed genome's controller.
  TwinWalk(std::shared_ptr<const models::RobotModel> model, const DeployedController& controller,
           const LoopConfig& config = {}, hal::SimHalOptions sim_options = {});

  // One tick through ControlTick; `observer` sees the frame before the step.
  TickReport tick(FrameObserver* observer = nullptr) noexcept { return tick_.run(hardware_, observer); }
  // `ticks` ticks; stops early if the HAL fails. Returns the ticks run.
  int run(int ticks, FrameObserver* observer = nullptr) noexcept;

  hal::SimHal& sim() noexcept { return *sim_; }
  hal::HardwareComponent& hardware() noexcept { return hardware_; }
  const hal::Frame& frame() const noexcept { return tick_.frame(); }
  const hal::Command& command() const noexcept { return tick_.command(); }
  evolution::Controller* controller() noexcept { return controller_.get(); }
  const models::RobotModel& model() const noexcept { return *model_; }

 private:
  std::shared_ptr<const models::RobotModel> model_;
  hal::SimHal* sim_;  // owned by hardware_
  hal::HardwareComponent hardware_;
  std::unique_ptr<evolution::Controller> controller_;
  ControlTick tick_;
};

}  // namespace regait::daemon
