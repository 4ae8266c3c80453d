// The tilt residual a controller's gait leaves on a healthy body (Detector::expect_tilt),
// measured in simulation: the simulated twin (SimHal, intact model, the model's sensor
// noise) walks the controller for a while, a Detector watches, and the mean single-support
// residual per foot and axis is that gait's normal. A gait that stands on the outer edge
// of its stance foot shows, say, +0.025 rad of roll every step; without this the detector
// would need a threshold above every gait's normal, or cry wolf on some.
#pragma once

#include <memory>

#include "daemon/control_loop.hpp"
#include "daemon/detector.hpp"
#include "models/robot_model.hpp"

namespace regait::daemon {

struct TiltProfileOptions {
  double seconds = 24.0;       // simulated, after the start-up below
  double skip_seconds = 4.0;   // the first steps from the start pose are not the gait's
};

// Runs on the calling thread (~3000 ticks of simulation: a few tenths of a second).
// A foot with no single support in the run keeps 0.
TiltProfile simulate_tilt_profile(std::shared_ptr<const models::RobotModel> model,
                                  const DeployedController& controller, const DetectorConfig& config,
                                  const TiltProfileOptions& options = {});

}  // namespace regait::daemon
