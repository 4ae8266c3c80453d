// Program: the compiled, validated form of a Genome, and the VRM interpreter.
#pragma once

#include <array>
#include <vector>

#include "evolution/genome.hpp"

namespace regait::evolution {

using Registers = std::array<double, kRegisterCount>;

// Immutable once built; safe to share between threads.
class Program {
 public:
  Program() = default;  // the empty program
  explicit Program(const Genome& genome);

  // Runs every instruction once, in order, on `regs`. Writes only r12..r23.
  // DIV is protected (|b| < 1e-9 gives 1.0); SINE takes sin(src1) and ignores src2;
  // a non-finite result is stored as 0. No allocation, no exceptions.
  void run(Registers& regs) const noexcept;

  std::size_t size() const noexcept { return code_.size(); }

 private:
  std::vector<Instruction> code_;
};

}  // namespace regait::evolution
