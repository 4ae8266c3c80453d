#include "evolution/controller.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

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

VrmController::VrmController(std::shared_ptr<const Program> program, int transition_ticks,
                             ControllerInputs inputs, StateOrigin origin, double units_per_register)
    : program_(std::move(program)),
      transition_ticks_(transition_ticks),
      inputs_(inputs),
      origin_kind_(origin),
      units_per_register_(units_per_register) {
  if (!(units_per_register_ > 0) || !std::isfinite(units_per_register_)) {
    throw std::invalid_argument("VrmController: units_per_register must be > 0, got " +
                                std::to_string(units_per_register_));
  }
  if (!program_) throw std::invalid_argument("VrmController: program is null");
  if (transition_ticks_ < 1) {
    throw std::invalid_argument("VrmController: transition_ticks must be >= 1, got " +
                                std::to_string(transition_ticks_));
  }
}

void VrmController::reset(const JointUnits& start) noexcept {
  origin_ = origin_kind_ == StateOrigin::start_pose ? start : JointUnits{};
  from_ = start;
  next_ = start;
  tick_in_transition_ = 0;
  ran_ = false;
}

void VrmController::step(const JointUnits& measured, ServoTargets& targets) noexcept {
  if (tick_in_transition_ == 0) {
    // load r0..r11 with the inputs and r12..r23 with a copy of them (paper section 3.4)
    for (int j = 0; j < kJointCount; ++j) {
      const bool use_measured = inputs_ == ControllerInputs::measured && std::isfinite(measured[j]);
      const double input = ((use_measured ? measured[j] : next_[j]) - origin_[j]) / units_per_register_;
      regs_[j] = input;
      regs_[kFirstWorkRegister + j] = input;
    }
    program_->run(regs_);
    ran_ = true;
    // the outputs r12..r23 become the next internal state, kept continuous
    from_ = next_;
    for (int j = 0; j < kJointCount; ++j) {
      const double output = regs_[kFirstWorkRegister + j];
      const double units = origin_[j] + output * units_per_register_;
      if (std::isfinite(units)) next_[j] = std::clamp(units, 0.0, kMaxUnits);
    }
  }
  ++tick_in_transition_;
  interpolate(from_, next_, tick_in_transition_, transition_ticks_, targets);
  if (tick_in_transition_ == transition_ticks_) tick_in_transition_ = 0;
}

bool VrmController::holds_posture() const noexcept {
  return inputs_ == ControllerInputs::commanded && ran_ && from_ == next_;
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
