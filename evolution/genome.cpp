#include "evolution/genome.hpp"

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <sstream>

#include "evolution/text_file.hpp"
#include "evolution/text_lines.hpp"
#include "models/sha256.hpp"

namespace regait::evolution {
namespace {

struct GeneRange {
  const char* name;
  int lo;
  int hi;
};

// Gene order within an instruction: src1, src2, op, dst.
constexpr GeneRange kGeneRanges[4] = {
    {"src1", 0, kRegisterCount - 1},
    {"src2", 0, kRegisterCount - 1},
    {"op", 1, kOpCount},
    {"dst", kFirstWorkRegister, kLastWorkRegister},
};

int gene_value(const Instruction& instruction, int gene) noexcept {
  switch (gene) {
    case 0: return instruction.src1;
    case 1: return instruction.src2;
    case 2: return instruction.op;
    default: return instruction.dst;
  }
}

// "dst 7 out of range 12..23", or empty if the gene is in range.
std::string range_problem(int gene, long long value) {
  const GeneRange& range = kGeneRanges[gene];
  if (value >= range.lo && value <= range.hi) return {};
  return std::string(range.name) + " " + std::to_string(value) + " out of range " +
         std::to_string(range.lo) + ".." + std::to_string(range.hi);
}

// Splits "8, 22, 3, 12," into its fields; one trailing comma is allowed.
std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  line = trim(line);
  if (!line.empty() && line.back() == ',') line.remove_suffix(1);
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

Instruction parse_instruction_line(std::string_view line, std::size_t line_number) {
  const std::string where = "line " + std::to_string(line_number) + ": ";
  const std::vector<std::string_view> fields = split_fields(line);
  if (fields.size() != 4) {
    throw GenomeError(where + "expected 4 integers, got " + std::to_string(fields.size()));
  }
  int values[4] = {};
  for (int gene = 0; gene < 4; ++gene) {
    const std::string_view field = fields[gene];
    long long value = 0;
    const auto [end, error] = std::from_chars(field.data(), field.data() + field.size(), value);
    if (field.empty() || error != std::errc() || end != field.data() + field.size()) {
      throw GenomeError(where + kGeneRanges[gene].name + ": '" + std::string(field) +
                        "' is not an integer");
    }
    const std::string problem = range_problem(gene, value);
    if (!problem.empty()) throw GenomeError(where + problem);
    values[gene] = static_cast<int>(value);
  }
  return Instruction{static_cast<std::uint8_t>(values[0]), static_cast<std::uint8_t>(values[1]),
                     static_cast<std::uint8_t>(values[2]), static_cast<std::uint8_t>(values[3])};
}

std::string reg(int index) { return "Reg" + std::to_string(index); }

std::string listing_line(const Instruction& instruction) {
  const std::string dst = reg(instruction.dst) + " = ";
  const std::string a = reg(instruction.src1);
  const std::string b = reg(instruction.src2);
  switch (static_cast<Op>(instruction.op)) {
    case Op::add: return dst + a + " + " + b + ";";
    case Op::sub: return dst + a + " - " + b + ";";
    case Op::mul: return dst + a + " * " + b + ";";
    case Op::div: return dst + a + " / " + b + ";";
    case Op::sine: return dst + "sin(" + a + ");";
  }
  return dst + "?;";  // unreachable: the genome was validated
}

std::string errno_text(int error) { return std::strerror(error); }

}  // namespace

void validate_instruction(const Instruction& instruction, std::size_t index) {
  for (int gene = 0; gene < 4; ++gene) {
    const std::string problem = range_problem(gene, gene_value(instruction, gene));
    if (!problem.empty()) {
      throw GenomeError("instruction " + std::to_string(index + 1) + ": " + problem);
    }
  }
}

Genome::Genome(std::vector<Instruction> code) : code_(std::move(code)) {
  if (code_.size() > static_cast<std::size_t>(kMaxGenomeLength)) {
    throw GenomeError("genome has " + std::to_string(code_.size()) +
                      " instructions, more than the maximum " + std::to_string(kMaxGenomeLength));
  }
  for (std::size_t i = 0; i < code_.size(); ++i) validate_instruction(code_[i], i);
}

Genome parse_genome(std::string_view text) {
  std::vector<Instruction> code;
  for_each_content_line(text, [&](std::string_view line, std::size_t line_number) {
    if (code.size() == static_cast<std::size_t>(kMaxGenomeLength)) {
      throw GenomeError("line " + std::to_string(line_number) + ": more than " +
                        std::to_string(kMaxGenomeLength) + " instructions");
    }
    code.push_back(parse_instruction_line(line, line_number));
  });
  return Genome(std::move(code));
}

std::string to_text(const Genome& genome) {
  std::string text;
  text.reserve(genome.size() * 16);
  for (const Instruction& instruction : genome.code()) {
    text += std::to_string(instruction.src1) + ", " + std::to_string(instruction.src2) + ", " +
            std::to_string(instruction.op) + ", " + std::to_string(instruction.dst) + ",\n";
  }
  return text;
}

std::string to_listing(const Genome& genome) {
  std::string listing;
  for (const Instruction& instruction : genome.code()) listing += listing_line(instruction) + "\n";
  return listing;
}

std::string content_hash(const Genome& genome) { return models::sha256_hex(to_text(genome)); }

Genome load_genome_file(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw GenomeError("cannot open '" + path + "': " + errno_text(errno));
  std::ostringstream contents;
  contents << file.rdbuf();
  if (file.bad()) throw GenomeError("cannot read '" + path + "': " + errno_text(errno));
  try {
    return parse_genome(contents.str());
  } catch (const GenomeError& error) {
    throw GenomeError(path + ": " + error.what());
  }
}

void save_genome_file(const Genome& genome, const std::string& path) {
  if (const std::string error = replace_file_durably(path, to_text(genome)); !error.empty()) throw GenomeError(error);
}

}  // namespace regait::evolution
