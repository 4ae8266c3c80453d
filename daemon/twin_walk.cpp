#include "daemon/twin_walk.hpp"

#include "sim/evaluation.hpp"

namespace regait::daemon {

TwinWalk::TwinWalk(std::shared_ptr<const models::RobotModel> model, std::unique_ptr<evolution::Controller> controller,
                   const LoopConfig& config, hal::SimHalOptions sim_options)
    : model_(std::move(model)),
      sim_(new hal::SimHal(model_, sim_options)),
      hardware_(std::unique_ptr<hal::Backend>(sim_)),
      controller_(std::move(controller)),
      tick_(config, sim::start_pose(*model_)) {
  hardware_.configure();
  hardware_.activate();
  tick_.set_controller(controller_.get());
}

TwinWalk::TwinWalk(std::shared_ptr<const models::RobotModel> model, const DeployedController& controller,
                   const LoopConfig& config, hal::SimHalOptions sim_options)
    : TwinWalk(std::move(model),
               std::make_unique<evolution::VrmController>(controller.program, controller.settings, controller.mirror),
               config, sim_options) {}

int TwinWalk::run(int ticks, FrameObserver* observer) noexcept {
  int t = 0;
  for (; t < ticks && hardware_.state() == hal::State::active; ++t) tick(observer);
  return t;
}

}  // namespace regait::daemon
