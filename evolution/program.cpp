#include "evolution/program.hpp"

#include <cmath>

namespace regait::evolution {
namespace {

// Below this magnitude a divisor counts as zero (DESIGN.md section 3).
constexpr double kDivisionEpsilon = 1e-9;

inline double apply(Op op, double a, double b) noexcept {
  switch (op) {
    case Op::add: return a + b;
    case Op::sub: return a - b;
    case Op::mul: return a * b;
    case Op::div: return std::fabs(b) < kDivisionEpsilon ? 1.0 : a / b;
    case Op::sine: return std::sin(a);
  }
  return 0.0;  // unreachable: ops are validated when the Genome is built
}

}  // namespace

// The Genome already validated every register reference and op, so run() needs no checks.
Program::Program(const Genome& genome) : code_(genome.code()) {}

void Program::run(Registers& regs) const noexcept {
  for (const Instruction& instruction : code_) {
    const double result =
        apply(static_cast<Op>(instruction.op), regs[instruction.src1], regs[instruction.src2]);
    regs[instruction.dst] = std::isfinite(result) ? result : 0.0;
  }
}

}  // namespace regait::evolution
