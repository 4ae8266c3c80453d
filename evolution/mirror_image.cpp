#include "evolution/mirror_image.hpp"

#include <array>
#include <utility>
#include <vector>

namespace regait::evolution {

namespace {

constexpr auto kSub = static_cast<std::uint8_t>(Op::sub);

bool reads(const Instruction& in, int reg) noexcept {
  return in.src1 == reg || (in.op != static_cast<std::uint8_t>(Op::sine) && in.src2 == reg);
}

bool is_clock(int reg) noexcept { return reg == kClockSinRegister || reg == kClockCosRegister; }

// Is the value `reg` holds just before code[i] never read again? (`ignored`: the final
// values the controller does not use.)
bool dead_before(const std::vector<Instruction>& code, int reg, std::size_t i,
                 const std::array<bool, kRegisterCount>& ignored) noexcept {
  for (std::size_t k = i; k < code.size(); ++k) {
    if (reads(code[k], reg)) return false;
    if (code[k].dst == reg) return true;
  }
  return ignored[reg];
}

// A genome whose every clock read is a negation "w = c - c; w = w - c" (one or two of
// them, of both clocks) and the instruction right after, the only one to read that w:
// the image of the genome that reads c there (what mirror_image makes). That genome,
// or none.
std::optional<Genome> undone(const std::vector<Instruction>& code, const std::array<bool, kRegisterCount>& ignored) {
  std::vector<Instruction> out;
  bool any = false;
  for (std::size_t i = 0; i < code.size();) {
    std::array<std::pair<int, int>, 2> negated{};  // (clock, w)
    int n = 0;
    while (n < 2 && i + 1 < code.size() && is_clock(code[i].src1) && code[i].src2 == code[i].src1 &&
           code[i].op == kSub && code[i + 1].src1 == code[i].dst && code[i + 1].src2 == code[i].src1 &&
           code[i + 1].op == kSub && code[i + 1].dst == code[i].dst &&
           (n == 0 || (negated[0].first != code[i].src1 && negated[0].second != code[i].dst))) {
      negated[n++] = {code[i].src1, code[i].dst};
      i += 2;
    }
    if (i >= code.size()) return std::nullopt;
    Instruction in = code[i];
    if (reads(in, kClockSinRegister) || reads(in, kClockCosRegister)) return std::nullopt;  // a plain read
    for (int k = 0; k < n; ++k) {
      const auto [clock, w] = negated[k];
      if (!reads(in, w) || (in.dst != w && !dead_before(code, w, i + 1, ignored))) return std::nullopt;
      if (in.src1 == w) in.src1 = static_cast<std::uint8_t>(clock);
      if (in.op != static_cast<std::uint8_t>(Op::sine) && in.src2 == w) in.src2 = static_cast<std::uint8_t>(clock);
      any = true;
    }
    out.push_back(in);
    ++i;
  }
  if (!any) return std::nullopt;
  return Genome(std::move(out));
}

}  // namespace

std::optional<Genome> mirror_image(const Genome& genome, const JointLayout& layout) {
  const std::vector<Instruction>& code = genome.code();
  // a work register whose final value the controller does not use (a mirrored joint's)
  std::array<bool, kRegisterCount> ignored{};
  for (int j = 0; j < kJointCount; ++j) ignored[kFirstWorkRegister + j] = !layout.primary[j];
  // an image (of an image...) is mirrored back to what it was made from
  if (auto original = undone(code, ignored)) return original;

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
        if (w != taken && !reads(code[i], w) && dead_before(code, w, i, ignored)) temp = w;
      }
      if (temp < 0) return std::nullopt;
      taken = temp;
      const auto c = static_cast<std::uint8_t>(clock), w = static_cast<std::uint8_t>(temp);
      out.push_back({c, c, kSub, w});  // w = 0
      out.push_back({w, c, kSub, w});  // w = -clock
      if (in.src1 == clock) in.src1 = w;
      if (in.op != static_cast<std::uint8_t>(Op::sine) && in.src2 == clock) in.src2 = w;
    }
    out.push_back(in);
  }
  if (!reads_clock) return genome;
  if (out.size() > static_cast<std::size_t>(kMaxGenomeLength)) return std::nullopt;
  return Genome(std::move(out));
}

}  // namespace regait::evolution
