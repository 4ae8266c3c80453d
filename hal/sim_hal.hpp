// SimHal: the simulated robot twin as a hal::Backend (like ros2_control's mock
// components, beside the interface). Each write() steps the ODE robot one control tick
// with the command; read() reports what its servo bus and sensors would (noise and
// dead channels applied by sim::SimState). The pace is the caller's: the control loop
// ticks it in real time, or faster with a time scale.
//
// The simulated world is created by activate() and dropped by deactivate(), on the
// ticking thread: a re-activated SimHal starts again from the start pose, with the
// injected faults. Faults can be injected and cleared from any thread while it runs; they take effect
// between two ticks. Nothing in a Frame says which faults are active: the daemon has
// to detect them from the readings, as on hardware. The ground truth (injected faults,
// distance walked) is available to tests and the summary line through truth().
//
// read() and write() allocate and free nothing, also on the tick a fault change takes
// effect (inject/clear prepare the new body condition on their own thread; the tick
// swaps it in) and on a stand-up (the world is put back at the start pose in place:
// sim::SimState::restart). tests/hal/sim_hal_allocation_test.cpp counts it.
#pragma once

#include <array>
#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "hal/backend.hpp"
#include "hal/fault_injector.hpp"
#include "models/fault_set.hpp"
#include "models/faults.hpp"
#include "models/robot_model.hpp"

namespace regait::sim {
class SimState;
}

namespace regait::hal {

struct SimHalOptions {
  // A robot that has fallen (torso tilt over 60 degrees or head below half its start
  // height) for this long is stood up again at the start pose, faults and the servos'
  // heat kept, as a person would on the bench. 0: never.
  double reset_after_fall_s = 2.0;
};

// What the simulator knows and the daemon must not use for detection.
struct SimTruth {
  models::FaultSet injected;   // faults injected and not cleared
  double forward_m = 0.0;      // m, torso's forward travel since activation (all stand-ups)
  int falls = 0;               // falls since the SimHal was made
  int stand_ups = 0;           // times it was stood up again since then
  std::uint64_t ticks = 0;     // steps simulated since activation
  // The torso where it is now, in the world (a stand-up puts it back at the start pose):
  // x, y (m) and the yaw of its forward axis (rad, 0: forward along -y, the start's).
  // Each number is current; together they may be a tick apart.
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;
};

class SimHal final : public Backend, public FaultInjector {
 public:
  explicit SimHal(std::shared_ptr<const models::RobotModel> model, SimHalOptions options = {});
  ~SimHal() override;

  std::string name() const override { return "sim"; }
  bool on_configure() override;
  bool on_activate() override;
  bool on_deactivate() override;
  bool on_error() override;
  Status read(Frame& frame) noexcept override;
  Status write(const Command& command) noexcept override;

  // Any thread. Validates against the model and the faults already injected (throws
  // models::FaultError, nothing changes); applied before the next tick.
  void inject(const models::FaultSet& faults) override;
  void clear(const models::FaultSet& faults) override;
  models::FaultSet injected() const override;
  void clear_all();
  SimTruth truth() const;
  const models::RobotModel& model() const noexcept { return *model_; }

 private:
  // A fault change made ready off the tick: the injected sets the state is to go
  // through, each with its body condition, and the set it ends with (a copy for
  // applied_). After the tick has taken it, it holds what the state had before, freed
  // when the next change replaces it (on the injecting thread).
  struct FaultChange {
    struct Step {
      models::FaultSet injected;
      models::BodyCondition condition;
    };
    std::array<Step, 2> steps;
    int count = 0;
    models::FaultSet applied;
  };
  FaultChange prepare(const models::FaultSet& wanted) const;  // guarded
  void apply_pending_faults() noexcept;
  void stand_up() noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  SimHalOptions options_;
  std::unique_ptr<sim::SimState> state_;  // the tick thread's
  std::uint64_t sequence_ = 0;
  std::uint64_t ticks_ = 0;
  double head_start_m_ = 0.0;
  double torso_y_start_ = 0.0;
  double forward_before_m_ = 0.0;  // m, travel of earlier stand-ups
  int fallen_ticks_ = 0;

  mutable std::mutex faults_mutex_;         // never waited for on the tick (try_lock)
  models::FaultSet wanted_;                 // guarded: what inject/clear asked for
  models::FaultSet applied_;                // guarded: the faults the state has (the tick sets it)
  FaultChange change_;                      // guarded: from applied_ to wanted_
  bool faults_changed_ = false;             // guarded
  std::atomic<double> forward_m_{0.0};
  std::atomic<int> falls_{0};
  std::atomic<int> stand_ups_{0};
  std::atomic<double> x_m_{0.0}, y_m_{0.0}, yaw_rad_{0.0};
  std::atomic<std::uint64_t> truth_ticks_{0};
};

}  // namespace regait::hal
