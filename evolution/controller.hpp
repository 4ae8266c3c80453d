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
#include "models/joint_count.hpp"

namespace regait::evolution {

inline constexpr int kJointCount = models::kJointCount;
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

// How a VRM controller runs its program (the "evaluation" section's controller keys,
// docs/configuration.md). The defaults are regait's; the paper preset is
// {1, commanded, zero, 1.0, 0, no mirror, no flat feet}.
struct VrmSettings {
  int transition_ticks = 24;  // ticks per posture transition: the program runs once per transition
  ControllerInputs inputs = ControllerInputs::commanded;
  StateOrigin origin = StateOrigin::start_pose;
  // Servo units per register unit: a register value of 1 is that many units of posture
  // (1: the paper's registers in units).
  double units_per_register = 12.0;
  // Transitions per cycle of the clock inputs r24 = sin(phase), r25 = cos(phase), with
  // phase = 2 pi k / clock_period at the k-th run of the program; 0: no clock (r24 = r25
  // = 0, the paper's VRM). docs/decisions.md, "A clock".
  int clock_period = 8;
  // Left-right symmetry (docs/decisions.md, "Mirror"): the program computes the left
  // side's joints; each right joint takes what the program computes for its left partner
  // from the mirrored state half a clock cycle later. false: all 12 outputs are used.
  bool mirror = true;
  // Feet kept flat (docs/decisions.md, "Flat feet"): each ankle's target adds the
  // negative offsets of the joints above it in its plane (ankle pitch: hip pitch and knee;
  // ankle roll: hip roll), so the program's ankle outputs are the sole's tilt from flat.
  bool flat_feet = true;

  friend bool operator==(const VrmSettings&, const VrmSettings&) = default;
};

// What a VRM controller knows of the robot's joints; sim::joint_layout builds it from a
// model's joint names.
// Mirror: partner[j] is joint j's counterpart on the other side (j itself for a joint
// without one); a primary joint takes the program's own output, the others their
// partner's output of the mirrored run.
// Flat feet: joint j's target offset is its state's offset plus, for each of its
// `couplings`, -1 x the offset of joint `above` (the chain from the hip to that ankle).
struct JointLayout {
  static constexpr int kMaxCouplings = 2;
  std::array<std::uint8_t, kJointCount> partner{};
  std::array<bool, kJointCount> primary{};
  std::array<std::array<std::uint8_t, kMaxCouplings>, kJointCount> above{};
  std::array<std::uint8_t, kJointCount> couplings{};  // 0..kMaxCouplings
  static JointLayout identity() noexcept;  // every joint its own partner, all primary, no coupling
};

// Throws std::invalid_argument naming the bad field (transition_ticks < 1,
// units_per_register not > 0, clock_period < 0, flat_feet without the start-pose origin).
void validate(const VrmSettings& settings);

// The VRM controller (DESIGN.md section 3): every `transition_ticks` ticks, the program
// maps the internal state (the last commanded posture, or the measured one) and the
// clock to the next posture; the internal state is continuous and clamped to 0..255,
// never rounded.
class VrmController final : public Controller {
 public:
  // Throws std::invalid_argument for a null program or invalid settings. With measured
  // inputs, a non-finite measurement is replaced by the internal state. `layout`'s
  // partners are used only with settings.mirror, its ankle chains only with flat_feet.
  VrmController(std::shared_ptr<const Program> program, const VrmSettings& settings,
                const JointLayout& layout = JointLayout::identity());
  void reset(const JointUnits& start) noexcept override;
  void step(const JointUnits& measured, ServoTargets& targets) noexcept override;
  // Commanded inputs and the program mapped the state onto itself (with the clock: for
  // a whole clock cycle, after which everything repeats).
  bool holds_posture() const noexcept override;

  // The internal state (the program's coordinates); with flat feet, the targets are
  // computed from it.
  const JointUnits& state() const noexcept { return next_; }

 private:
  // Loads the registers from `inputs` (offsets in register units) and the clock at
  // `phase` (radians; no clock: 0), runs the program once.
  void run_program(const JointUnits& inputs, double phase) noexcept;
  // The posture the servos are sent to for internal state `state`.
  JointUnits posture_of(const JointUnits& state) const noexcept;

  std::shared_ptr<const Program> program_;
  VrmSettings settings_;
  JointLayout layout_;
  JointUnits origin_{};  // units subtracted from the state before a run, added back after
  JointUnits from_{};   // posture at the start of the current transition
  JointUnits next_{};   // posture at its end: the internal state
  JointUnits from_posture_{}, next_posture_{};  // what the servos get: posture_of(from_, next_)
  int tick_in_transition_ = 0;
  int phase_ = 0;        // program runs since reset, modulo clock_period
  int unchanged_runs_ = 0;  // consecutive runs that left the posture as it was
  Registers regs_{};
  JointUnits outputs_{};  // the next posture's offsets, register units
};

// A gait table (the paper's section 2 controller): m postures J_1..J_m, looped.
// Each transition to the next posture takes `ticks` control ticks.
struct GaitTable {
  struct Posture {
    JointUnits units{};
    int ticks = 16;  // control ticks spent moving to this posture

    friend bool operator==(const Posture&, const Posture&) = default;
  };
  std::vector<Posture> postures;

  friend bool operator==(const GaitTable&, const GaitTable&) = default;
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
// The text form: `header` (each line prefixed "# "), then one "ticks: u0 .. u11" line per
// posture; parse_gait(to_text(t)) == t (units printed with 17 significant digits).
std::string to_text(const GaitTable& table, std::string_view header = {});
// Content hash: lowercase hex SHA-256 of to_text(table) (no header): its archive id.
std::string content_hash(const GaitTable& table);
// Writes to_text() to `path` through a temporary file renamed into place; throws
// GaitError naming the file.
void save_gait_file(const GaitTable& table, const std::string& path, std::string_view header = {});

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
