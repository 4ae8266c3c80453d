// A walking robot for detector tests: the production TwinWalk (SimHal + a controller
// through ControlTick) + a Detector, ticked in the test's thread as fast as it goes. The controller is the
// hand-made static gait (Walk::Gait::static_gait), the shipped starting genome, the walker
// the daemon runs (Gait::walker), the walker shipped before it, which stands on an edge
// of its stance foot (Gait::edge_walker, tests/daemon/data/edge_walker.genome), or any
// deployed controller; with a genome the detector expects its tilt profile, as the
// supervisor sets it on every deployment.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <string>

#include "daemon/detector.hpp"
#include "daemon/tilt_profile.hpp"
#include "daemon/twin_walk.hpp"
#include "evolution/controller.hpp"
#include "hal/sim_hal.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"

namespace daemon_test {

using namespace regait;

inline std::shared_ptr<const models::RobotModel> elvina() {
  static auto m = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return m;
}

// A genome with the default controller settings (those both walkers were evolved under).
inline daemon::DeployedController default_controller(const std::string& genome_file) {
  return daemon::DeployedController(evolution::load_genome_file(genome_file), sim::run_preset("default").evaluation,
                                    sim::joint_layout(*elvina()));
}
inline const daemon::DeployedController& walker() {
  static const daemon::DeployedController d = default_controller(REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  return d;
}
// The starting genome of 0.2.0 (seed 1, 14 minutes: 0.52 m in 20 s, shuffling).
inline const daemon::DeployedController& edge_walker() {
  static const daemon::DeployedController d = default_controller(REGAIT_SOURCE_DIR "/tests/daemon/data/edge_walker.genome");
  return d;
}

// Sees each frame for a test, then hands it to the detector: `doctor` may alter the
// detector's copy (tick t of the run), `spy` sees what the detector sees.
class TestObserver final : public daemon::FrameObserver {
 public:
  TestObserver(daemon::Detector& detector, const std::function<void(int t, hal::Frame&)>& doctor,
               const std::function<void(const hal::Frame&, const hal::Command&)>& spy)
      : detector_(detector), doctor_(doctor), spy_(spy) {}
  void observe(const hal::Frame& frame, const hal::Command& last_command) noexcept override {
    const int t = tick_++;
    if (!doctor_ && !spy_) return detector_.observe(frame, last_command);
    hal::Frame copy = frame;
    if (doctor_) doctor_(t, copy);
    if (spy_) spy_(copy, last_command);
    detector_.observe(copy, last_command);
  }

 private:
  daemon::Detector& detector_;
  const std::function<void(int, hal::Frame&)>& doctor_;
  const std::function<void(const hal::Frame&, const hal::Command&)>& spy_;
  int tick_ = 0;
};

// The robot walking for a detector: the production TwinWalk (ControlTick on a SimHal)
// with a Detector watching every frame.
struct Walk {
  enum class Gait { static_gait, walker, edge_walker };

  explicit Walk(daemon::DetectorConfig config = {}, Gait kind = Gait::static_gait)
      : Walk(config, kind == Gait::walker ? &walker() : kind == Gait::edge_walker ? &edge_walker() : nullptr) {}
  // A genome's controller, judged against its tilt profile (as the supervisor deploys it).
  Walk(daemon::DetectorConfig config, const daemon::DeployedController& controller) : Walk(config, &controller) {}
  // A controller of the test's own (no tilt profile).
  Walk(daemon::DetectorConfig config, std::unique_ptr<evolution::Controller> controller)
      : twin(elvina(), std::move(controller)), sim(&twin.sim()), detector(elvina(), config) {}

  // Runs `ticks` ticks; returns the detector's events of them. `doctor`, if given, alters
  // each frame (tick t of the run) between the HAL's read and the detector; `spy` sees
  // each frame as the detector does, with the command of the tick before.
  std::vector<daemon::DetectorEvent> run(int ticks, const std::function<void(int t, hal::Frame&)>& doctor = {},
                                         const std::function<void(const hal::Frame&, const hal::Command&)>& spy = {}) {
    TestObserver observer(detector, doctor, spy);
    std::vector<daemon::DetectorEvent> events;
    for (int t = 0; t < ticks; ++t) {
      if (!twin.tick(&observer).read) {
        ADD_FAILURE() << "the SimHal failed to read at tick " << t << " of the run";
        break;
      }
      if (t % 500 == 499) {
        auto e = detector.take_events();
        events.insert(events.end(), e.begin(), e.end());
      }
    }
    auto e = detector.take_events();
    events.insert(events.end(), e.begin(), e.end());
    return events;
  }
  daemon::TwinWalk twin;
  hal::SimHal* sim;  // owned by twin
  daemon::Detector detector;

 private:
  static std::unique_ptr<evolution::Controller> controller_of(const daemon::DeployedController* controller) {
    if (controller == nullptr)
      return std::make_unique<evolution::GaitController>(
          evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait"));
    return std::make_unique<evolution::VrmController>(controller->program, controller->settings, controller->mirror);
  }
  Walk(daemon::DetectorConfig config, const daemon::DeployedController* controller)  // null: the static gait
      : twin(elvina(), controller_of(controller)), sim(&twin.sim()), detector(elvina(), config) {
    if (controller) detector.expect_tilt(daemon::simulate_tilt_profile(elvina(), *controller, config));
  }
};

}  // namespace daemon_test
