#include "evolution/controller.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "evolution/text_file.hpp"
#include "models/sha256.hpp"
#include "evolution/text_lines.hpp"

namespace regait::evolution {
namespace {

constexpr double kMaxUnits = 255.0;  // servo units

// Targets for tick `tick` (1..ticks) of a transition from `from` to `to`.
void interpolate(const JointUnits& from, const JointUnits& to, int tick, int ticks,
                 ServoTargets& targets) noexcept {
  const double fraction = static_cast<double>(tick) / ticks;
  for (int j = 0; j < kJointCount; ++j) {
    // std::lerp is exact at fraction 1: the transition ends on the posture itself.
    targets[j] = to_servo_units(std::lerp(from[j], to[j], fraction));
  }
}

std::string line_prefix(std::size_t line_number) {
  return "line " + std::to_string(line_number) + ": ";
}

std::vector<std::string_view> split_whitespace(std::string_view text) {
  std::vector<std::string_view> words;
  std::size_t start = 0;
  while (true) {
    start = text.find_first_not_of(" \t", start);
    if (start == std::string_view::npos) break;
    const std::size_t end = text.find_first_of(" \t", start);
    words.push_back(text.substr(start, end - start));
    if (end == std::string_view::npos) break;
    start = end;
  }
  return words;
}

template <typename Number>
bool parse_number(std::string_view word, Number& value) {
  const auto [end, error] = std::from_chars(word.data(), word.data() + word.size(), value);
  return !word.empty() && error == std::errc() && end == word.data() + word.size();
}

int parse_ticks(std::string_view word, const std::string& where) {
  int ticks = 0;
  if (!parse_number(word, ticks) || ticks < 1) {
    throw GaitError(where + "ticks must be an integer >= 1, got '" + std::string(word) + "'");
  }
  return ticks;
}

GaitTable::Posture parse_posture_line(std::string_view line, std::size_t line_number) {
  const std::string where = line_prefix(line_number);
  const std::size_t colon = line.find(':');
  if (colon == std::string_view::npos) {
    throw GaitError(where + "expected 'ticks: u0 ... u11', no ':' found");
  }
  GaitTable::Posture posture;
  posture.ticks = parse_ticks(trim(line.substr(0, colon)), where);
  const std::vector<std::string_view> words = split_whitespace(line.substr(colon + 1));
  if (words.size() != static_cast<std::size_t>(kJointCount)) {
    throw GaitError(where + "expected " + std::to_string(kJointCount) + " joint units, got " +
                    std::to_string(words.size()));
  }
  for (int j = 0; j < kJointCount; ++j) {
    double units = 0.0;
    if (!parse_number(words[j], units) || !(units >= 0.0 && units <= kMaxUnits)) {
      throw GaitError(where + "joint " + std::to_string(j) + ": '" + std::string(words[j]) +
                      "' is not a number in 0..255");
    }
    posture.units[j] = units;
  }
  return posture;
}

void validate_gait(const GaitTable& table) {
  if (table.postures.empty()) throw std::invalid_argument("gait table has no postures");
  for (std::size_t i = 0; i < table.postures.size(); ++i) {
    const GaitTable::Posture& posture = table.postures[i];
    const std::string where = "posture " + std::to_string(i + 1) + ": ";
    if (posture.ticks < 1) throw std::invalid_argument(where + "ticks must be >= 1");
    for (double units : posture.units) {
      if (!(units >= 0.0 && units <= kMaxUnits)) {
        throw std::invalid_argument(where + "joint units must be in 0..255");
      }
    }
  }
}

}  // namespace

std::uint8_t to_servo_units(double units) noexcept {
  if (!(units > 0.0)) return 0;  // also NaN
  if (units >= kMaxUnits) return 255;
  return static_cast<std::uint8_t>(std::lround(units));  // halves round away from zero
}

// ---------------------------------------------------------------- VrmController

void validate(const VrmSettings& settings) {
  if (settings.transition_ticks < 1) {
    throw std::invalid_argument("transition_ticks must be >= 1, got " + std::to_string(settings.transition_ticks));
  }
  if (!(settings.units_per_register > 0) || !std::isfinite(settings.units_per_register)) {
    throw std::invalid_argument("units_per_register must be > 0, got " + std::to_string(settings.units_per_register));
  }
  if (settings.flat_feet && settings.origin != StateOrigin::start_pose) {
    throw std::invalid_argument("flat_feet needs state_origin start_pose (the couplings add offsets from it)");
  }
  if (settings.clock_period < 0) {
    throw std::invalid_argument("clock_period must be >= 0, got " + std::to_string(settings.clock_period));
  }
}

JointLayout JointLayout::identity() noexcept {
  JointLayout m;
  for (int j = 0; j < kJointCount; ++j) m.partner[j] = static_cast<std::uint8_t>(j);
  m.primary.fill(true);
  return m;  // couplings all 0
}

VrmController::VrmController(std::shared_ptr<const Program> program, const VrmSettings& settings,
                             const JointLayout& layout)
    : program_(std::move(program)), settings_(settings), layout_(layout) {
  if (!settings_.mirror) {
    layout_.partner = JointLayout::identity().partner;
    layout_.primary = JointLayout::identity().primary;
  }
  if (!settings_.flat_feet) layout_.couplings.fill(0);
  for (int j = 0; j < kJointCount; ++j) {
    if (layout_.couplings[j] > JointLayout::kMaxCouplings) {
      throw std::invalid_argument("VrmController: joint " + std::to_string(j) + " has too many couplings");
    }
    for (int c = 0; c < layout_.couplings[j]; ++c) {
      if (layout_.above[j][c] >= kJointCount || layout_.above[j][c] == j) {
        throw std::invalid_argument("VrmController: joint " + std::to_string(j) + " is coupled to a bad joint");
      }
    }
  }
  if (!program_) throw std::invalid_argument("VrmController: program is null");
  for (int j = 0; j < kJointCount; ++j) {
    const int partner = layout_.partner[j];
    const bool paired = partner != j;
    if (partner >= kJointCount || layout_.partner[partner] != j ||
        (paired && layout_.primary[j] == layout_.primary[partner]) || (!paired && !layout_.primary[j])) {
      throw std::invalid_argument("VrmController: joint mirror is not a pairing with one primary side (joint " +
                                  std::to_string(j) + ")");
    }
  }
  try {
    validate(settings_);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("VrmController: ") + e.what());
  }
}

void VrmController::reset(const JointUnits& start) noexcept {
  origin_ = settings_.origin == StateOrigin::start_pose ? start : JointUnits{};
  from_ = start;
  next_ = start;
  from_posture_ = next_posture_ = posture_of(start);
  tick_in_transition_ = 0;
  phase_ = 0;
  unchanged_runs_ = 0;
  regs_ = Registers{};
}

void VrmController::run_program(const JointUnits& inputs, double phase) noexcept {
  // r0..r11 hold the inputs and r12..r23 a copy of them (paper section 3.4)
  for (int j = 0; j < kJointCount; ++j) {
    regs_[j] = inputs[j];
    regs_[kFirstWorkRegister + j] = inputs[j];
  }
  if (settings_.clock_period > 0) {
    regs_[kClockSinRegister] = std::sin(phase);
    regs_[kClockCosRegister] = std::cos(phase);
  }
  program_->run(regs_);
}

JointUnits VrmController::posture_of(const JointUnits& state) const noexcept {
  JointUnits posture = state;
  for (int j = 0; j < kJointCount; ++j) {
    for (int c = 0; c < layout_.couplings[j]; ++c) {
      const int above = layout_.above[j][c];
      posture[j] -= state[above] - origin_[above];
    }
    posture[j] = std::clamp(posture[j], 0.0, kMaxUnits);
  }
  return posture;
}

void VrmController::step(const JointUnits& measured, ServoTargets& targets) noexcept {
  if (tick_in_transition_ == 0) {
    JointUnits inputs;
    for (int j = 0; j < kJointCount; ++j) {
      const bool use_measured = settings_.inputs == ControllerInputs::measured && std::isfinite(measured[j]);
      inputs[j] = ((use_measured ? measured[j] : next_[j]) - origin_[j]) / settings_.units_per_register;
    }
    const double phase =
        settings_.clock_period > 0 ? 2.0 * std::numbers::pi * phase_ / settings_.clock_period : 0.0;
    if (settings_.clock_period > 0) phase_ = (phase_ + 1) % settings_.clock_period;
    run_program(inputs, phase);
    for (int j = 0; j < kJointCount; ++j) outputs_[j] = regs_[kFirstWorkRegister + j];
    if (settings_.mirror) {
      // The other side: the same program on the mirrored state, half a cycle later; a
      // right joint takes what it computes for the left partner.
      JointUnits mirrored;
      for (int j = 0; j < kJointCount; ++j) mirrored[j] = inputs[layout_.partner[j]];
      run_program(mirrored, phase + std::numbers::pi);
      for (int j = 0; j < kJointCount; ++j) {
        if (!layout_.primary[j]) outputs_[j] = regs_[kFirstWorkRegister + layout_.partner[j]];
      }
    }
    // the outputs become the next internal state, kept continuous
    from_ = next_;
    for (int j = 0; j < kJointCount; ++j) {
      const double units = origin_[j] + outputs_[j] * settings_.units_per_register;
      if (std::isfinite(units)) next_[j] = std::clamp(units, 0.0, kMaxUnits);
    }
    unchanged_runs_ = from_ == next_ ? unchanged_runs_ + 1 : 0;
    from_posture_ = next_posture_;
    next_posture_ = posture_of(next_);
  }
  ++tick_in_transition_;
  interpolate(from_posture_, next_posture_, tick_in_transition_, settings_.transition_ticks, targets);
  if (tick_in_transition_ == settings_.transition_ticks) tick_in_transition_ = 0;
}

bool VrmController::holds_posture() const noexcept {
  // Without a clock, one run that maps the state onto itself is a fixed point; with a
  // clock, the posture must have stood through every phase of a cycle.
  const int runs_needed = settings_.clock_period > 0 ? settings_.clock_period : 1;
  return settings_.inputs == ControllerInputs::commanded && unchanged_runs_ >= runs_needed;
}

// ---------------------------------------------------------------- gait tables

GaitTable parse_gait(std::string_view text) {
  GaitTable table;
  for_each_content_line(text, [&](std::string_view line, std::size_t line_number) {
    table.postures.push_back(parse_posture_line(line, line_number));
  });
  if (table.postures.empty()) throw GaitError("gait table has no postures");
  return table;
}

GaitTable load_gait_file(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw GaitError("cannot open gait file '" + path + "': " + std::strerror(errno));
  std::ostringstream contents;
  contents << file.rdbuf();
  try {
    return parse_gait(contents.str());
  } catch (const GaitError& error) {
    throw GaitError(path + ": " + error.what());
  }
}

std::string to_text(const GaitTable& table, std::string_view header) {
  std::ostringstream out;
  while (!header.empty()) {
    const std::size_t newline = header.find('\n');
    out << "# " << header.substr(0, newline) << "\n";
    header = newline == std::string_view::npos ? std::string_view{} : header.substr(newline + 1);
  }
  out << std::setprecision(17);
  for (const GaitTable::Posture& posture : table.postures) {
    out << posture.ticks << ":";
    for (double units : posture.units) out << ' ' << units;
    out << "\n";
  }
  return out.str();
}

std::string content_hash(const GaitTable& table) { return models::sha256_hex(to_text(table)); }

void save_gait_file(const GaitTable& table, const std::string& path, std::string_view header) {
  if (const std::string error = replace_file_durably(path, to_text(table, header)); !error.empty()) throw GaitError(error);
}

GaitController::GaitController(GaitTable table) : table_(std::move(table)) {
  validate_gait(table_);
}

void GaitController::reset(const JointUnits& start) noexcept {
  from_ = start;
  index_ = 0;
  tick_in_transition_ = 0;
}

void GaitController::step(const JointUnits& /*measured*/, ServoTargets& targets) noexcept {
  const GaitTable::Posture& posture = table_.postures[index_];
  ++tick_in_transition_;
  interpolate(from_, posture.units, tick_in_transition_, posture.ticks, targets);
  if (tick_in_transition_ == posture.ticks) {
    from_ = posture.units;
    index_ = (index_ + 1) % table_.postures.size();
    tick_in_transition_ = 0;
  }
}

}  // namespace regait::evolution
