// A walking robot for detector tests: SimHal + a controller + a Detector, ticked in the
// test's thread as fast as it goes (no sleeping, no loop thread). The controller is the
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

struct Walk {
  enum class Gait { static_gait, walker, edge_walker };

  explicit Walk(daemon::DetectorConfig config = {}, Gait kind = Gait::static_gait)
      : Walk(config, kind == Gait::walker ? &walker() : kind == Gait::edge_walker ? &edge_walker() : nullptr) {}
  // A genome's controller, judged against its tilt profile (as the supervisor deploys it).
  Walk(daemon::DetectorConfig config, const daemon::DeployedController& controller) : Walk(config, &controller) {}

  // Runs `ticks` ticks; returns the detector's events of them. `doctor`, if given, alters
  // each frame (tick t of the run) between the HAL's read and the detector.
  std::vector<daemon::DetectorEvent> run(int ticks, const std::function<void(int t, hal::Frame&)>& doctor = {}) {
    std::vector<daemon::DetectorEvent> events;
    for (int t = 0; t < ticks; ++t) {
      if (component.read(frame) != hal::Status::ok) {
        ADD_FAILURE() << "the SimHal failed to read at tick " << t << " of the run";
        break;
      }
      if (doctor) doctor(t, frame);
      detector.observe(frame, command);
      step();
      component.write(command);
      if (t % 500 == 499) {
        auto e = detector.take_events();
        events.insert(events.end(), e.begin(), e.end());
      }
    }
    auto e = detector.take_events();
    events.insert(events.end(), e.begin(), e.end());
    return events;
  }
  // The controller's next targets into `command` (for tests that doctor the command).
  void step() {
    evolution::JointUnits measured{};
    gait->step(measured, command.targets);
  }
  hal::SimHal* sim;  // owned by component
  hal::HardwareComponent component;
  daemon::Detector detector;
  std::unique_ptr<evolution::Controller> gait;
  hal::Frame frame;
  hal::Command command;

 private:
  Walk(daemon::DetectorConfig config, const daemon::DeployedController* controller)  // null: the static gait
      : sim(new hal::SimHal(elvina())),
        component(std::unique_ptr<hal::Backend>(sim)),
        detector(elvina(), config) {
    if (controller == nullptr) {
      gait = std::make_unique<evolution::GaitController>(
          evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait"));
    } else {
      gait = std::make_unique<evolution::VrmController>(controller->program, controller->settings, controller->mirror);
      detector.expect_tilt(daemon::simulate_tilt_profile(elvina(), *controller, config));
    }
    component.configure();
    component.activate();
    const evolution::JointUnits start = sim::start_pose(*elvina());
    gait->reset(start);
    for (int j = 0; j < hal::kJointCount; ++j) command.targets[j] = evolution::to_servo_units(start[j]);
  }
};

}  // namespace daemon_test
