// Controllers: what turns the robot's state into 12 servo targets each control tick.
//
// Both kinds follow the paper's servo locomotion module (section 2): the controller
// chooses the next posture once per transition, and the targets in between are
// interpolated in equal increments from the current posture to the next one.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "evolution/program.hpp"

namespace regait::evolution {

inline constexpr int kJointCount = 12;
using JointUnits = std::array<double, kJointCount>;          // servo units, continuous
using ServoTargets = std::array<std::uint8_t, kJointCount>;  // servo units 0..255

// clamp(round(x), 0, 255): what a continuous posture sends to a servo.
std::uint8_t to_servo_units(double units) noexcept;

class Controller {
 public:
  virtual ~Controller() = default;
  // Starts from `start` (the model's start pose); called before the first step.
  virtual void reset(const JointUnits& start) noexcept = 0;
  // One control tick. `measured` is the measured joint positions in units (used only
  // by controllers with feedback inputs); writes the targets for this tick.
  // Allocation-free and noexcept: it runs on the control tick.
  virtual void step(const JointUnits& measured, ServoTargets& targets) noexcept = 0;
  // True once the controller will send the same targets on every later tick whatever it
  // measures (a fixed point): then a robot at rest stays at rest, and an evaluation may
  // stop early (sim::EvaluationConfig::stop_at_rest).
  virtual bool holds_posture() const noexcept { return false; }
};

// Which registers r0..r11 hold before each program run.
enum class ControllerInputs { commanded, measured };

// Where the registers' zero lies: at servo unit 0 (the paper: r_j is the state in units)
// or at the start pose (r_j is the state's offset from it, so that a program's small
// numbers are small motions around standing; docs/decisions.md).
enum class StateOrigin { zero, start_pose };

// The VRM controller (DESIGN.md section 3): every `transition_ticks` ticks, the program
// maps the internal state (the last commanded posture, or the measured one) to the next
// posture; the internal state is continuous and clamped to 0..255, never rounded.
class VrmController final : public Controller {
 public:
  // Throws std::invalid_argument for a null program or transition_ticks < 1.
  // With measured inputs, a non-finite measurement is replaced by the internal state.
  // `units_per_register` scales registers to servo units: a register value of 1 is that
  // many units of posture (1: the paper's registers in units).
  VrmController(std::shared_ptr<const Program> program, int transition_ticks,
                ControllerInputs inputs = ControllerInputs::commanded,
                StateOrigin origin = StateOrigin::zero, double units_per_register = 1.0);
  void reset(const JointUnits& start) noexcept override;
  void step(const JointUnits& measured, ServoTargets& targets) noexcept override;
  // Commanded inputs and the program mapped the state onto itself.
  bool holds_posture() const noexcept override;

  const JointUnits& state() const noexcept { return next_; }

 private:
  std::shared_ptr<const Program> program_;
  int transition_ticks_;
  ControllerInputs inputs_;
  StateOrigin origin_kind_;
  double units_per_register_;
  JointUnits origin_{};  // units subtracted from the state before a run, added back after
  JointUnits from_{};   // posture at the start of the current transition
  JointUnits next_{};   // posture at its end: the internal state
  int tick_in_transition_ = 0;
  bool ran_ = false;  // the program has run at least once since reset
  Registers regs_{};
};

// A gait table (the paper's section 2 controller): m postures J_1..J_m, looped.
// Each transition to the next posture takes `ticks` control ticks.
struct GaitTable {
  struct Posture {
    JointUnits units{};
    int ticks = 16;  // control ticks spent moving to this posture
  };
  std::vector<Posture> postures;
};

// Thrown for a gait text that cannot be parsed; what() names the line (and the file).
class GaitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Text format (docs/gait-format.md): '#' comments; one posture per line:
//   ticks: u0 u1 ... u11
// `ticks` is the number of control ticks of the transition into this posture.
GaitTable parse_gait(std::string_view text);
GaitTable load_gait_file(const std::string& path);

class GaitController final : public Controller {
 public:
  // Throws std::invalid_argument for an empty table, ticks < 1 or units outside 0..255.
  explicit GaitController(GaitTable table);
  void reset(const JointUnits& start) noexcept override;
  void step(const JointUnits& measured, ServoTargets& targets) noexcept override;

 private:
  GaitTable table_;
  JointUnits from_{};
  std::size_t index_ = 0;
  int tick_in_transition_ = 0;
};

}  // namespace regait::evolution
