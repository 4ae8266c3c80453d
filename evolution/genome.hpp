// Genome: the linear genome of the paper's Virtual Register Machine (section 3.5).
//
// A genome is a list of instructions of four integers (src1, src2, op, dst).
// Ranges (DESIGN.md section 3): src1, src2 in 0..25; op in 1..5; dst in 12..23.
// r24 and r25 are the clock inputs (sin and cos of the gait phase, docs/decisions.md
// "A clock"): readable, never written; 0 when the controller has no clock, and a
// configuration without the clock (the paper's) draws sources from 0..23 only.
// A genome with no instructions is valid: it holds the start pose.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace regait::evolution {

inline constexpr int kRegisterCount = 26;    // r0..r25
inline constexpr int kIoRegisterCount = 12;  // r0..r11: the robot's state, write-protected
inline constexpr int kFirstWorkRegister = 12;  // r12..r23: written by instructions
inline constexpr int kLastWorkRegister = 23;
inline constexpr int kClockSinRegister = 24;   // r24 = sin(phase), read-only
inline constexpr int kClockCosRegister = 25;   // r25 = cos(phase), read-only
inline constexpr int kPaperRegisterCount = 24; // r0..r23: the paper's VRM, without a clock
inline constexpr int kMaxGenomeLength = 256;   // instructions (Table 2)

enum class Op : std::uint8_t { add = 1, sub = 2, mul = 3, div = 4, sine = 5 };
inline constexpr int kOpCount = 5;

struct Instruction {
  std::uint8_t src1 = 0;  // register 0..23
  std::uint8_t src2 = 0;  // register 0..23 (ignored by SINE)
  std::uint8_t op = 1;    // Op 1..5
  std::uint8_t dst = 12;  // register 12..23

  friend bool operator==(const Instruction&, const Instruction&) = default;
};

// Thrown for a genome that breaks the ranges above or cannot be parsed.
// what() names the instruction (1-based) or text line and the problem.
class GenomeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Genome {
 public:
  Genome() = default;
  // Validates every instruction; throws GenomeError naming the first bad one.
  explicit Genome(std::vector<Instruction> code);

  const std::vector<Instruction>& code() const noexcept { return code_; }
  std::size_t size() const noexcept { return code_.size(); }
  bool empty() const noexcept { return code_.empty(); }

  friend bool operator==(const Genome&, const Genome&) = default;

 private:
  std::vector<Instruction> code_;
};

// Throws GenomeError if `instruction` breaks a range; `index` (0-based) names it.
void validate_instruction(const Instruction& instruction, std::size_t index);

// The paper's text form: one instruction per line, "8, 22, 3, 12,".
// parse accepts blank lines and '#' comments; errors name the line.
Genome parse_genome(std::string_view text);
std::string to_text(const Genome& genome);

// The paper's C-style listing: "Reg12 = Reg8 * Reg22;", "Reg12 = sin(Reg1);".
std::string to_listing(const Genome& genome);

// Content hash: lowercase hex SHA-256 of to_text(genome). The genome's id everywhere.
std::string content_hash(const Genome& genome);

// Reads and parses a genome file; errors name the file.
Genome load_genome_file(const std::string& path);
// Writes atomically (temporary file + rename), so a reader never sees half a genome.
void save_genome_file(const Genome& genome, const std::string& path);

}  // namespace regait::evolution
