#include "evolution/mirror_image.hpp"

#include <array>
#include <vector>

namespace regait::evolution {

namespace {

bool reads(const Instruction& in, int reg) noexcept {
  return in.src1 == reg || (in.op != static_cast<std::uint8_t>(Op::sine) && in.src2 == reg);
}

}  // namespace

std::optional<Genome> mirror_image(const Genome& genome, const JointLayout& layout) {
  const std::vector<Instruction>& code = genome.code();
  // a work register whose final value the controller does not use (a mirrored joint's)
  std::array<bool, kRegisterCount> ignored{};
  for (int j = 0; j < kJointCount; ++j) ignored[kFirstWorkRegister + j] = !layout.primary[j];
  // Is the value `reg` holds just before instruction i never read again?
  const auto dead_before = [&](int reg, std::size_t i) {
    for (std::size_t k = i; k < code.size(); ++k) {
      if (reads(code[k], reg)) return false;
      if (code[k].dst == reg) return true;
    }
    return ignored[reg];
  };

  std::vector<Instruction> out;
  bool reads_clock = false;
  for (std::size_t i = 0; i < code.size(); ++i) {
    Instruction in = code[i];
    int taken = -1;  // the temporary of this instruction's first clock register
    for (const int clock : {kClockSinRegister, kClockCosRegister}) {
      if (!reads(code[i], clock)) continue;
      reads_clock = true;
      // the instruction's own destination first: it is written right after the read
      int temp = -1;
      for (int offset = 0; offset <= kLastWorkRegister - kFirstWorkRegister && temp < 0; ++offset) {
        const int w = kFirstWorkRegister + (code[i].dst - kFirstWorkRegister + offset) %
                                               (kLastWorkRegister - kFirstWorkRegister + 1);
        if (w != taken && !reads(code[i], w) && dead_before(w, i)) temp = w;
      }
      if (temp < 0) return std::nullopt;
      taken = temp;
      const auto c = static_cast<std::uint8_t>(clock), w = static_cast<std::uint8_t>(temp);
      const auto sub = static_cast<std::uint8_t>(Op::sub);
      out.push_back({c, c, sub, w});  // w = 0
      out.push_back({w, c, sub, w});  // w = -clock
      if (in.src1 == clock) in.src1 = w;
      if (in.src2 == clock) in.src2 = w;
    }
    out.push_back(in);
  }
  if (!reads_clock) return genome;
  if (out.size() > static_cast<std::size_t>(kMaxGenomeLength)) return std::nullopt;
  return Genome(std::move(out));
}

}  // namespace regait::evolution
