// A walking robot for detector tests: SimHal + the hand-made static gait + a Detector,
// ticked in the test's thread as fast as it goes (no sleeping, no loop thread).
#pragma once

#include <memory>

#include "daemon/detector.hpp"
#include "evolution/controller.hpp"
#include "hal/sim_hal.hpp"

namespace daemon_test {

using namespace regait;

inline std::shared_ptr<const models::RobotModel> elvina() {
  static auto m = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return m;
}

struct Walk {
  explicit Walk(daemon::DetectorConfig config = {})
      : sim(new hal::SimHal(elvina())),
        component(std::unique_ptr<hal::Backend>(sim)),
        detector(elvina(), config),
        gait(evolution::load_gait_file(REGAIT_SOURCE_DIR "/models/gaits/elvina-static.gait")) {
    component.configure();
    component.activate();
    evolution::JointUnits start{};
    for (int j = 0; j < hal::kJointCount; ++j) start[j] = elvina()->joints[j].start_units;
    gait.reset(start);
    for (int j = 0; j < hal::kJointCount; ++j) command.targets[j] = evolution::to_servo_units(start[j]);
  }
  // Runs `ticks` ticks; returns the detector's events of them.
  std::vector<daemon::DetectorEvent> run(int ticks) {
    std::vector<daemon::DetectorEvent> events;
    for (int t = 0; t < ticks; ++t) {
      if (component.read(frame) != hal::Status::ok) break;
      detector.observe(frame, command);
      evolution::JointUnits measured{};
      gait.step(measured, command.targets);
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
  hal::SimHal* sim;  // owned by component
  hal::HardwareComponent component;
  daemon::Detector detector;
  evolution::GaitController gait;
  hal::Frame frame;
  hal::Command command;
};

}  // namespace daemon_test
