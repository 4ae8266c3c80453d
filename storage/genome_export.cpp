// Export and import of genomes as JSON files (format in docs/archive.md).
#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "storage/archive_impl.hpp"

namespace regait::storage {
namespace {

using detail::Connection;
using json = nlohmann::json;
using Kind = StorageError::Kind;

constexpr const char* kFormat = "regait-genome";
constexpr int kFormatVersion = 1;
constexpr std::streamsize kMaxImportBytes = 64 << 20;  // an export of one genome is KiBs

json genome_json(const StoredGenome& genome) {
  json out = {{"hash", genome.hash},
              {"text", genome.text},
              {"length", genome.length},
              {"parent1", genome.parent1 ? json(*genome.parent1) : json(nullptr)},
              {"parent2", genome.parent2 ? json(*genome.parent2) : json(nullptr)},
              {"created_at", genome.created_at}};
  if (genome.kind != GenomeKind::lgp) out["kind"] = to_string(genome.kind);  // absent: lgp, as before kinds
  return out;
}

json evaluation_json(const StoredEvaluation& e) {
  const EvaluationNumbers& n = e.numbers;
  return {{"model_hash", e.body_condition.model_hash},
          {"model_name", e.body_condition.model_name},
          {"faults", e.body_condition.faults},
          {"sim_version", e.sim_version},
          {"fitness", n.fitness},
          {"distance_m", n.distance_m},
          {"lateral_m", n.lateral_m},
          {"heading_deg", n.heading_deg},
          {"survived_ticks", n.survived_ticks},
          {"fell", n.fell},
          {"steps", n.steps},
          {"slip_m", n.slip_m},
          {"energy_j", n.energy_j},
          {"diverged", n.diverged},
          {"evaluated_at", e.evaluated_at}};
}

// One file's content, fully validated before anything is written.
struct ImportedEvaluation {
  std::string model_hash, model_name, faults;
  std::string sim_version;
  EvaluationNumbers numbers;
  std::string evaluated_at;
};
struct ImportedGenome {
  GenomeRecord record;
  std::string created_at;
};
struct ImportFile {
  std::string path;
  ImportedGenome genome;
  std::vector<ImportedGenome> ancestors;
  std::vector<ImportedEvaluation> evaluations;
};

// Field readers: each failure names the JSON path.
class Reader {
 public:
  explicit Reader(std::string where) : where_(std::move(where)) {}
  [[noreturn]] void fail(const std::string& field, const std::string& why) const {
    throw std::runtime_error(where_ + field + ": " + why);
  }
  const json& member(const json& object, const std::string& key) const {
    if (!object.is_object()) fail("", "expected an object");
    const auto found = object.find(key);
    if (found == object.end()) fail(key, "missing");
    return *found;
  }
  std::string string(const json& object, const std::string& key) const {
    const json& value = member(object, key);
    if (!value.is_string()) fail(key, "expected a string");
    return value.get<std::string>();
  }
  std::optional<std::string> optional_string(const json& object, const std::string& key) const {
    if (!object.contains(key) || object.at(key).is_null()) return std::nullopt;
    return string(object, key);
  }
  double number(const json& object, const std::string& key) const {
    const json& value = member(object, key);
    if (!value.is_number()) fail(key, "expected a number");
    return value.get<double>();
  }
  int integer(const json& object, const std::string& key) const {
    const json& value = member(object, key);
    if (!value.is_number_integer() || value.get<std::int64_t>() < INT32_MIN ||
        value.get<std::int64_t>() > INT32_MAX) {
      fail(key, "expected a 32-bit integer");
    }
    return value.get<int>();
  }
  bool boolean(const json& object, const std::string& key) const {
    const json& value = member(object, key);
    if (!value.is_boolean()) fail(key, "expected true or false");
    return value.get<bool>();
  }
  Reader nested(const std::string& field) const { return Reader(where_ + field + "."); }

 private:
  std::string where_;
};

ImportedGenome read_genome(const std::string& archive_path, const Reader& r, const json& object) {
  ImportedGenome genome;
  genome.record.hash = r.string(object, "hash");
  genome.record.text = r.string(object, "text");
  genome.record.length = r.integer(object, "length");
  genome.record.parent1 = r.optional_string(object, "parent1");
  genome.record.parent2 = r.optional_string(object, "parent2");
  genome.created_at = r.string(object, "created_at");
  if (const auto kind = r.optional_string(object, "kind")) {
    const auto parsed = genome_kind_from_string(*kind);
    if (!parsed) r.fail("kind", "expected \"lgp\" or \"gait\"");
    genome.record.kind = *parsed;
  }
  detail::check_genome_record(archive_path, genome.record);
  return genome;
}

ImportFile read_import_file(const std::string& archive_path, const std::string& file_path) {
  std::ifstream file(file_path, std::ios::binary);
  if (!file) throw std::runtime_error(std::string("cannot read: ") + std::strerror(errno));
  std::ostringstream buffer;
  buffer << file.rdbuf();
  const std::string text = buffer.str();
  if (static_cast<std::streamsize>(text.size()) > kMaxImportBytes) {
    throw std::runtime_error("over 64 MiB: not a genome export");
  }
  json document;
  try {
    document = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, or out_of_range 406 (1e999)
    throw std::runtime_error(std::string("not JSON: ") + e.what());
  }
  const Reader r("");
  if (!document.is_object()) throw std::runtime_error("expected a JSON object");
  if (r.string(document, "format") != kFormat) {
    r.fail("format", std::string("expected \"") + kFormat + "\"");
  }
  const int version = r.integer(document, "format_version");
  if (version != kFormatVersion) {
    r.fail("format_version", "version " + std::to_string(version) + " is not " +
                                 std::to_string(kFormatVersion) + " (the one this regait reads)");
  }
  ImportFile result;
  result.path = file_path;
  result.genome = read_genome(archive_path, r.nested("genome"), r.member(document, "genome"));
  const json& ancestors = r.member(document, "ancestors");
  if (!ancestors.is_array()) r.fail("ancestors", "expected an array");
  for (std::size_t i = 0; i < ancestors.size(); ++i) {
    result.ancestors.push_back(
        read_genome(archive_path, r.nested("ancestors[" + std::to_string(i) + "]"), ancestors[i]));
  }
  const json& evaluations = r.member(document, "evaluations");
  if (!evaluations.is_array()) r.fail("evaluations", "expected an array");
  for (std::size_t i = 0; i < evaluations.size(); ++i) {
    const Reader e = r.nested("evaluations[" + std::to_string(i) + "]");
    const json& object = evaluations[i];
    ImportedEvaluation imported;
    imported.model_hash = e.string(object, "model_hash");
    imported.model_name = e.string(object, "model_name");
    imported.faults = e.string(object, "faults");
    imported.sim_version = e.string(object, "sim_version");
    EvaluationNumbers& n = imported.numbers;
    n.fitness = e.number(object, "fitness");
    n.distance_m = e.number(object, "distance_m");
    n.lateral_m = e.number(object, "lateral_m");
    n.heading_deg = e.number(object, "heading_deg");
    n.survived_ticks = e.integer(object, "survived_ticks");
    n.fell = e.boolean(object, "fell");
    n.steps = e.integer(object, "steps");
    n.slip_m = e.number(object, "slip_m");
    n.energy_j = e.number(object, "energy_j");
    n.diverged = e.boolean(object, "diverged");
    imported.evaluated_at = e.string(object, "evaluated_at");
    detail::check_body_condition_values(archive_path, imported.model_hash, imported.model_name,
                                        imported.faults);
    detail::check_sim_version(archive_path, imported.sim_version);
    detail::check_numbers(archive_path, n);
    result.evaluations.push_back(std::move(imported));
  }
  return result;
}

// Times are checked by SQLite's own parser, the one the schema's CHECKs use.
void check_time(Connection& connection, const std::string& file, const std::string& at) {
  auto row = connection.statement("SELECT julianday(?1) IS NOT NULL");
  row.bind(1, at);
  if (at.size() > 64 || !row.step() || row.integer(0) != 1) {
    throw StorageError(Kind::invalid_input, "archive '" + connection.path() + "': import '" + file +
                                                "': time '" + at + "' is not ISO 8601");
  }
}

}  // namespace

void Archive::export_genome(std::string_view genome_id, const std::string& out_path) const {
  const GenomeDetail detail = genome_detail(genome_id, 100000);
  json ancestors = json::array();
  for (const auto& entry : detail.lineage.ancestors) {
    if (entry.genome) ancestors.push_back(genome_json(*entry.genome));
  }
  json evaluations = json::array();
  for (const auto& e : detail.evaluations) evaluations.push_back(evaluation_json(e));
  const json document = {{"format", kFormat},
                         {"format_version", kFormatVersion},
                         {"genome", genome_json(detail.genome)},
                         {"evaluations", evaluations},
                         {"ancestors", ancestors}};
  const std::string text = document.dump(2) + "\n";
  const std::string temporary = out_path + ".tmp." + std::to_string(::getpid());
  auto fail = [&](const std::string& what) {
    const int error = errno;
    std::remove(temporary.c_str());
    throw StorageError(Kind::io, "archive '" + impl_->path + "': exporting to '" + out_path +
                                     "': " + what + ": " + std::strerror(error));
  };
  std::FILE* file = std::fopen(temporary.c_str(), "wb");
  if (file == nullptr) fail("cannot create " + temporary);
  const bool written = std::fwrite(text.data(), 1, text.size(), file) == text.size();
  const bool flushed = std::fflush(file) == 0 && ::fsync(::fileno(file)) == 0;
  if (std::fclose(file) != 0 || !written || !flushed) fail("cannot write");
  if (std::rename(temporary.c_str(), out_path.c_str()) != 0) fail("cannot rename into place");
}

ImportSummary Archive::import_files(std::span<const std::string> paths) {
  impl_->check_process();
  std::vector<ImportFile> files;
  for (const auto& file_path : paths) {
    try {
      files.push_back(read_import_file(impl_->path, file_path));
    } catch (const std::exception& e) {
      throw StorageError(Kind::invalid_input, "archive '" + impl_->path + "': import '" + file_path +
                                                  "': " + e.what() + "; nothing was imported");
    }
  }
  return impl_->write("importing genomes", [&](Connection& c) {
    ImportSummary summary;
    summary.files = static_cast<int>(files.size());
    for (const auto& file : files) {
      try {
        check_time(c, file.path, file.genome.created_at);
        for (const auto& ancestor : file.ancestors) check_time(c, file.path, ancestor.created_at);
        for (const auto& e : file.evaluations) check_time(c, file.path, e.evaluated_at);
        for (const auto& ancestor : file.ancestors) {
          summary.genomes_added += detail::insert_genome(c, ancestor.record, ancestor.created_at).second;
        }
        summary.genomes_added += detail::insert_genome(c, file.genome.record, file.genome.created_at).second;
        for (const auto& e : file.evaluations) {
          EvaluationRecord record;
          record.genome_hash = file.genome.record.hash;
          record.body_condition_id = detail::ensure_condition(c, e.model_hash, e.model_name, e.faults);
          record.sim_version = e.sim_version;
          record.numbers = e.numbers;
          summary.evaluations_written += detail::upsert_evaluation(c, record, e.evaluated_at);
        }
      } catch (const StorageError& e) {
        if (e.kind() == Kind::busy) throw;  // retried by the transaction
        throw StorageError(e.kind(), std::string(e.what()) + " (import '" + file.path +
                                         "'; nothing was imported)");
      }
    }
    return summary;
  });
}

}  // namespace regait::storage
