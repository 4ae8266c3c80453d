#include "daemon/repertoire_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <utility>

#include "base/log.hpp"
#include "daemon/recovery_policy.hpp"
#include "evolution/genome.hpp"
#include "models/faults.hpp"
#include "sim/evaluation_config.hpp"
#include "sim/run_config.hpp"
#include "sim/sim_version.hpp"

namespace regait::daemon {

namespace {

using json = nlohmann::json;
using ordered = nlohmann::ordered_json;

std::string prefix(const std::string& path) { return "repertoire '" + path + "': "; }

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw RepertoireError(prefix(path) + what);
}

int role_rank(RepertoireRole role) { return role == RepertoireRole::best ? 0 : 1; }

void sort_entries(std::vector<RepertoireFileEntry>& entries) {
  std::sort(entries.begin(), entries.end(), [](const RepertoireFileEntry& a, const RepertoireFileEntry& b) {
    if (a.condition != b.condition) return a.condition < b.condition;
    if (a.role != b.role) return role_rank(a.role) < role_rank(b.role);
    return a.genome_hash < b.genome_hash;
  });
}

ordered outcome_json(const evolution::Outcome& o) {
  return ordered{{"fitness", o.fitness},         {"distance_m", o.distance_m},
                 {"lateral_m", o.lateral_m},     {"heading_deg", o.heading_deg},
                 {"survived_ticks", o.survived_ticks}, {"fell", o.fell},
                 {"steps", o.steps},             {"slip_m", o.slip_m},
                 {"energy_j", o.energy_j},       {"diverged", o.diverged}};
}

// Field readers: each names the field on a wrong type.
const json& field(const std::string& path, const json& object, const std::string& where, const char* key) {
  const auto it = object.find(key);
  if (it == object.end()) fail(path, where + key + ": missing");
  return *it;
}
std::string text_field(const std::string& path, const json& object, const std::string& where, const char* key) {
  const json& v = field(path, object, where, key);
  if (!v.is_string()) fail(path, where + key + ": expected a string");
  return v.get<std::string>();
}
double number_field(const std::string& path, const json& object, const std::string& where, const char* key) {
  const json& v = field(path, object, where, key);
  if (!v.is_number()) fail(path, where + key + ": expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(path, where + key + ": expected a finite number");
  return d;
}
int integer_field(const std::string& path, const json& object, const std::string& where, const char* key) {
  const json& v = field(path, object, where, key);
  if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > 1'000'000'000)
    fail(path, where + key + ": expected an integer 0..1e9");
  return static_cast<int>(v.get<long long>());
}
bool bool_field(const std::string& path, const json& object, const std::string& where, const char* key) {
  const json& v = field(path, object, where, key);
  if (!v.is_boolean()) fail(path, where + key + ": expected true or false");
  return v.get<bool>();
}

evolution::Outcome outcome_from(const std::string& path, const json& o, const std::string& where) {
  if (!o.is_object()) fail(path, where + ": expected an object");
  const std::string w = where + ".";
  evolution::Outcome out;
  out.fitness = number_field(path, o, w, "fitness");
  out.distance_m = number_field(path, o, w, "distance_m");
  out.lateral_m = number_field(path, o, w, "lateral_m");
  out.heading_deg = number_field(path, o, w, "heading_deg");
  out.survived_ticks = integer_field(path, o, w, "survived_ticks");
  out.fell = bool_field(path, o, w, "fell");
  out.steps = integer_field(path, o, w, "steps");
  out.slip_m = number_field(path, o, w, "slip_m");
  out.energy_j = number_field(path, o, w, "energy_j");
  out.diverged = bool_field(path, o, w, "diverged");
  if (out.slip_m < 0 || out.energy_j < 0) fail(path, where + ": slip_m and energy_j must be >= 0");
  return out;
}

// The first key path where two JSON values differ ("ticks", "fitness.slip_weight").
std::string first_difference(const json& a, const json& b, const std::string& at = "") {
  if (a.is_object() && b.is_object()) {
    std::set<std::string> keys;
    for (auto it = a.begin(); it != a.end(); ++it) keys.insert(it.key());
    for (auto it = b.begin(); it != b.end(); ++it) keys.insert(it.key());
    for (const auto& k : keys) {
      const std::string here = at.empty() ? k : at + "." + k;
      if (!a.contains(k) || !b.contains(k)) return here;
      if (auto d = first_difference(a[k], b[k], here); !d.empty()) return d;
    }
    return "";
  }
  return a == b ? "" : (at.empty() ? std::string("(the whole value)") : at);
}

}  // namespace

const char* to_string(RepertoireRole role) noexcept {
  return role == RepertoireRole::best ? "best" : "reference";
}

sim::EvaluationConfig repertoire_evaluation() { return sim::run_preset("default").evaluation; }

std::size_t best_on_damaged_body(std::span<const Candidate> candidates) {
  const RecoveryPolicyConfig policy;
  std::size_t best = 0;
  for (std::size_t i = 1; i < candidates.size(); ++i) {
    const auto& c = candidates[i];
    const auto& b = candidates[best];
    const int order = compare_on_damaged_body(c.outcome, b.outcome, policy, 0.0);
    if (order > 0 || (order == 0 && (c.outcome.fitness > b.outcome.fitness ||
                                     (c.outcome.fitness == b.outcome.fitness && c.genome_hash < b.genome_hash)))) {
      best = i;
    }
  }
  return best;
}

RepertoireFile collect_repertoire(const storage::Archive& archive, const models::RobotModel& model,
                              std::span<const std::string> reference_hashes) {
  RepertoireFile r;
  r.model = model.name;
  r.model_hash = models::intact_content_hash(model);
  r.sim_version = sim::sim_version();
  r.evaluation = sim::to_json(repertoire_evaluation());
  const std::set<std::string> references(reference_hashes.begin(), reference_hashes.end());
  for (const auto& near : archive.nearest_body_conditions(r.model_hash, "", 10000)) {
    const auto ranked = archive.best({near.condition.id, storage::RankBy::distance, 10000, r.sim_version});
    std::vector<Candidate> candidates;
    std::vector<std::size_t> reference_rows;
    for (std::size_t i = 0; i < ranked.size(); ++i) {
      candidates.push_back({ranked[i].genome.hash, to_outcome(ranked[i].evaluation.numbers)});
      if (references.count(ranked[i].genome.hash)) reference_rows.push_back(i);
    }
    if (reference_rows.empty()) continue;  // not a repertoire condition: the reference never ran on it
    const std::size_t best = best_on_damaged_body(candidates);
    const auto entry = [&](std::size_t i, RepertoireRole role) {
      return RepertoireFileEntry{near.condition.faults, ranked[i].genome.hash, ranked[i].genome.text,
                             candidates[i].outcome, role};
    };
    r.entries.push_back(entry(best, RepertoireRole::best));
    for (std::size_t i : reference_rows) r.entries.push_back(entry(i, RepertoireRole::reference));
  }
  sort_entries(r.entries);
  return r;
}

std::string to_json_text(const RepertoireFile& r) {
  ordered entries = ordered::array();
  for (const auto& e : r.entries) {
    entries.push_back(ordered{{"condition", e.condition},
                              {"genome_hash", e.genome_hash},
                              {"genome", e.genome_text},
                              {"outcome", outcome_json(e.outcome)},
                              {"role", to_string(e.role)}});
  }
  const ordered document{{"format", kRepertoireFormat},
                         {"version", kRepertoireVersion},
                         {"model", r.model},
                         {"model_hash", r.model_hash},
                         {"sim_version", r.sim_version},
                         {"evaluation", ordered::parse(r.evaluation.dump())},
                         {"entries", entries}};
  return document.dump(2) + "\n";
}

void write_repertoire_file(const RepertoireFile& repertoire, const std::string& path) {
  const std::string text = to_json_text(repertoire);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, std::string("cannot create ") + tmp + ": " + std::strerror(errno));
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string what = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      fail(path, "cannot write " + tmp + ": " + what);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string what = std::strerror(errno);
    ::unlink(tmp.c_str());
    fail(path, "cannot write " + tmp + ": " + what);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string what = std::strerror(errno);
    ::unlink(tmp.c_str());
    fail(path, "cannot rename " + tmp + " into place: " + what);
  }
}

RepertoireFile read_repertoire_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open it: " + std::string(std::strerror(errno)));
  std::stringstream buffer;
  buffer << in.rdbuf();
  json document;
  try {
    document = json::parse(buffer.str());
  } catch (const json::exception& e) {
    fail(path, std::string("not JSON: ") + e.what());
  }
  if (!document.is_object()) fail(path, "expected a JSON object");
  const std::string format = text_field(path, document, "", "format");
  if (format != kRepertoireFormat)
    fail(path, "format is '" + format + "', expected '" + kRepertoireFormat + "'");
  const json& version = field(path, document, "", "version");
  if (!version.is_number_integer() || version.get<long long>() != kRepertoireVersion)
    fail(path, "version " + version.dump() + " is not supported (this regait reads version " +
                   std::to_string(kRepertoireVersion) + ")");
  RepertoireFile r;
  r.model = text_field(path, document, "", "model");
  r.model_hash = text_field(path, document, "", "model_hash");
  r.sim_version = text_field(path, document, "", "sim_version");
  if (r.sim_version.empty()) fail(path, "sim_version: empty");
  r.evaluation = field(path, document, "", "evaluation");
  if (!r.evaluation.is_object()) fail(path, "evaluation: expected an object");
  const json& entries = field(path, document, "", "entries");
  if (!entries.is_array()) fail(path, "entries: expected an array");
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const json& e = entries[i];
    const std::string where = "entries[" + std::to_string(i) + "]";
    if (!e.is_object()) fail(path, where + ": expected an object");
    RepertoireFileEntry entry;
    entry.condition = text_field(path, e, where + ".", "condition");
    try {
      const std::string canonical = models::FaultSet::parse(entry.condition).to_string();
      if (canonical != entry.condition)
        fail(path, where + ".condition: '" + entry.condition + "' is not canonical (expected '" + canonical + "')");
    } catch (const models::FaultError& error) {
      fail(path, where + ".condition: " + error.what());
    }
    entry.genome_hash = text_field(path, e, where + ".", "genome_hash");
    entry.genome_text = text_field(path, e, where + ".", "genome");
    try {
      const evolution::Genome genome = evolution::parse_genome(entry.genome_text);
      const std::string actual = evolution::content_hash(genome);
      if (actual != entry.genome_hash)
        fail(path, where + " (" + entry.condition + "): genome_hash " + entry.genome_hash +
                       " does not match its genome's text, whose content hash is " + actual);
      if (evolution::to_text(genome) != entry.genome_text)
        fail(path, where + ".genome: not in the canonical text form");
    } catch (const evolution::GenomeError& error) {
      fail(path, where + ".genome: " + error.what());
    }
    entry.outcome = outcome_from(path, field(path, e, where + ".", "outcome"), where + ".outcome");
    const std::string role = text_field(path, e, where + ".", "role");
    if (role == "best") {
      entry.role = RepertoireRole::best;
    } else if (role == "reference") {
      entry.role = RepertoireRole::reference;
    } else {
      fail(path, where + ".role: '" + role + "', expected 'best' or 'reference'");
    }
    r.entries.push_back(std::move(entry));
  }
  sort_entries(r.entries);
  return r;
}

RepertoireImport import_repertoire_file(storage::Archive& archive, const models::RobotModel& model,
                                        const std::string& path, const sim::EvaluationConfig& config) {
  const RepertoireFile r = read_repertoire_file(path);
  const std::string model_hash = models::intact_content_hash(model);
  if (r.model_hash != model_hash) {
    fail(path, "made for model '" + r.model + "' with content hash " + r.model_hash + ", but model '" +
                   model.name + "' has content hash " + model_hash + "; nothing imported");
  }
  const json evaluation = sim::to_json(config);
  if (r.evaluation != evaluation) {
    fail(path, "its evaluation configuration differs from this regait's at '" +
                   first_difference(r.evaluation, evaluation) +
                   "' (outcomes of another evaluation are not comparable); nothing imported");
  }
  RepertoireImport result;
  result.entries = static_cast<int>(r.entries.size());
  result.file_sim_version = r.sim_version;
  result.reevaluated = r.sim_version != sim::sim_version();

  // Every (genome, condition) once; conditions must fit the model.
  std::map<std::string, const RepertoireFileEntry*> genomes;           // hash -> an entry with its text
  std::map<std::pair<std::string, std::string>, evolution::Outcome> outcomes;  // (condition, hash)
  std::set<std::string> conditions;
  for (const auto& e : r.entries) {
    if (!conditions.count(e.condition)) {
      try {
        models::validate_faults(model, models::FaultSet::parse(e.condition));
      } catch (const models::FaultError& error) {
        fail(path, "condition '" + e.condition + "' does not fit model '" + model.name + "': " + error.what());
      }
      conditions.insert(e.condition);
    }
    genomes.emplace(e.genome_hash, &e);
    const auto key = std::make_pair(e.condition, e.genome_hash);
    const auto [it, inserted] = outcomes.emplace(key, e.outcome);
    if (!inserted && !(it->second == e.outcome))
      fail(path, "genome " + e.genome_hash + " has two different outcomes on '" + e.condition + "'");
  }
  result.conditions = static_cast<int>(conditions.size());

  if (result.reevaluated) {
    log::info("repertoire.reevaluate", {{"file", path}, {"file_sim_version", r.sim_version},
                                        {"sim_version", sim::sim_version()},
                                        {"evaluations", std::to_string(outcomes.size())}});
    std::string current;
    std::unique_ptr<sim::SimEvaluator> evaluator;
    for (auto& [key, outcome] : outcomes) {
      if (!evaluator || current != key.first) {
        current = key.first;
        evaluator = std::make_unique<sim::SimEvaluator>(
            std::make_shared<const models::RobotModel>(models::apply(model, models::FaultSet::parse(current))),
            config);
      }
      outcome = evaluator->evaluate(evolution::parse_genome(genomes.at(key.second)->genome_text));
    }
  }

  std::vector<storage::GenomeRecord> records;
  for (const auto& [hash, entry] : genomes) {
    storage::GenomeRecord record;
    record.hash = hash;
    record.text = entry->genome_text;
    record.length = static_cast<int>(evolution::parse_genome(entry->genome_text).size());
    records.push_back(std::move(record));
  }
  std::vector<storage::ConditionEvaluation> rows;
  for (const auto& [key, outcome] : outcomes) {
    rows.push_back({model_hash, model.name, key.first, key.second, sim::sim_version(), to_numbers(outcome)});
  }
  try {
    const storage::ImportSummary written = archive.write_condition_evaluations(records, rows);
    result.genomes_added = written.genomes_added;
    result.evaluations_written = written.evaluations_written;
  } catch (const storage::StorageError& error) {
    fail(path, error.what());
  }
  return result;
}

}  // namespace regait::daemon
