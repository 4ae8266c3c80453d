// The fault repertoire as a file (docs/repertoire.md): for each body condition of a
// model, the best genome the archive knows on it and how the reference walker(s) do on
// it, each with its outcome of the deterministic 20-s evaluation, so that the daemon knows
// before a fault what to deploy for it. `regait repertoire export` writes it from an
// archive, `regait repertoire import` (and the daemon at start-up) reads it back into one.
//
// {"format": "regait-repertoire", "version": 1, "model": "elvina", "model_hash": "…",
//  "sim_version": "…", "evaluation": {the evaluation configuration},
//  "entries": [{"condition": "knee_l:limp", "genome_hash": "…", "genome": "8, 22, 3, 12,\n…",
//               "outcome": {"fitness": …, "distance_m": …, …}, "role": "best"}, …]}
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "evolution/evaluator.hpp"
#include "models/robot_model.hpp"
#include "sim/evaluation.hpp"
#include "daemon/repertoire.hpp"
#include "storage/archive.hpp"

namespace regait::daemon {

inline constexpr const char* kRepertoireFormat = "regait-repertoire";
inline constexpr int kRepertoireVersion = 1;

// A repertoire file that cannot be used; what() starts with "repertoire 'FILE': " and
// names what is wrong (the field, the entry, both hashes).
class RepertoireError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class RepertoireRole { best, reference };
const char* to_string(RepertoireRole role) noexcept;

struct RepertoireFileEntry {
  std::string condition;       // canonical FaultSet string ("" = intact)
  std::string genome_hash;     // evolution::content_hash of the genome
  std::string genome_text;     // evolution::to_text form
  evolution::Outcome outcome;  // the deterministic evaluation on `condition`
  RepertoireRole role = RepertoireRole::best;
};

struct RepertoireFile {
  std::string model;       // the model's name
  std::string model_hash;  // models::content_hash of the model without faults
  std::string sim_version;
  nlohmann::json evaluation;             // sim::to_json(EvaluationConfig)
  std::vector<RepertoireFileEntry> entries;  // sorted: condition, role (best first), genome hash
};

// The evaluation a repertoire's outcomes come from: the default run preset's (the
// daemon's default `evaluation`), deterministic.
sim::EvaluationConfig repertoire_evaluation();

struct Candidate {
  std::string genome_hash;
  evolution::Outcome outcome;
};
// The index of the best candidate on a damaged body: compare_on_damaged_body with no
// margin (no fall > walks >= 0.2 m > farther), then higher fitness, then the smaller
// hash, so the choice is deterministic. Requires a non-empty span.
std::size_t best_on_damaged_body(std::span<const Candidate> candidates);

// evolution::Outcome <-> the archive's numbers: to_outcome / to_numbers (daemon/repertoire.hpp).

// From the archive: every body condition of `model` on which one of `reference_hashes`
// has an evaluation under this build's simulator version, with the best genome evaluated
// on it (role best) and each reference's evaluation (role reference).
RepertoireFile collect_repertoire(const storage::Archive& archive, const models::RobotModel& model,
                              std::span<const std::string> reference_hashes);

// The file's text: deterministic (entries sorted, keys in a fixed order, numbers that
// read back bit for bit), ending in a newline.
std::string to_json_text(const RepertoireFile& repertoire);
// Writes atomically: a temporary file in the same directory, fsync, rename.
void write_repertoire_file(const RepertoireFile& repertoire, const std::string& path);

// Reads and checks a file: format and version, every field's type, each condition a
// canonical FaultSet string, each genome's text against its content hash. Throws
// RepertoireError. The model, simulator and evaluation are checked by the import.
RepertoireFile read_repertoire_file(const std::string& path);

struct RepertoireImport {
  int entries = 0;
  int conditions = 0;
  int genomes_added = 0;
  int evaluations_written = 0;
  bool reevaluated = false;       // the file's simulator version was not this build's
  std::string file_sim_version;
};

// Imports `path` into `archive` for `model`: refuses (RepertoireError, nothing written)
// a file of another model (naming both hashes), another evaluation configuration, a
// condition that does not fit the model, a genome whose text does not match its hash.
// Outcomes of another simulator version are recomputed on this one (reevaluated). Writes
// the genomes, body conditions and evaluations in one transaction; importing the same
// file again changes nothing. `evaluation`: the configuration the file's must equal (a
// daemon configured with another evaluation passes its own).
RepertoireImport import_repertoire_file(storage::Archive& archive, const models::RobotModel& model,
                                        const std::string& path,
                                        const sim::EvaluationConfig& evaluation = repertoire_evaluation());

}  // namespace regait::daemon
