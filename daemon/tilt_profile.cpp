#include "daemon/tilt_profile.hpp"

#include "daemon/twin_walk.hpp"

namespace regait::daemon {

TiltProfile simulate_tilt_profile(std::shared_ptr<const models::RobotModel> model,
                                  const DeployedController& controller, const DetectorConfig& config,
                                  const TiltProfileOptions& options) {
  TwinWalk twin(model, controller);
  Detector detector(model, config);
  const double hz = model->world.control_hz;
  const int skip = static_cast<int>(options.skip_seconds * hz);
  const int ticks = skip + static_cast<int>(options.seconds * hz);
  const int window = config.tilt_window_ticks;
  std::array<double, hal::kMaxFeet> roll{}, pitch{}, weight{};
  for (int t = 1; t <= ticks; ++t) {
    if (!twin.tick(&detector).read) break;
    if (t > skip && (t - skip) % window == 0) {  // one tilt window's means, weighted by its stance
      for (int f = 0; f < twin.frame().foot_count && f < hal::kMaxFeet; ++f) {
        const TiltResidual r = detector.tilt_residual(f);
        roll[f] += r.roll * r.ticks;
        pitch[f] += r.pitch * r.ticks;
        weight[f] += r.ticks;
      }
    }
  }
  TiltProfile profile;
  for (int f = 0; f < hal::kMaxFeet; ++f)
    if (weight[f] > 0) {
      profile.roll[f] = roll[f] / weight[f];
      profile.pitch[f] = pitch[f] / weight[f];
    }
  return profile;
}

}  // namespace regait::daemon
