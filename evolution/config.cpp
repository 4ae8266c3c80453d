#include "evolution/config.hpp"

#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "evolution/genome.hpp"

namespace regait::evolution {
namespace {

constexpr std::string_view kSection = "evolution";
constexpr int kMaxPopulationSize = 1000000;  // members: far beyond any useful run

std::string key_path(std::string_view key) {
  return std::string(kSection) + "." + std::string(key);
}

[[noreturn]] void fail(std::string_view key, const std::string& expected, const std::string& got) {
  throw ConfigError(key_path(key) + ": expected " + expected + ", got " + got);
}

void check_int(std::string_view key, long long value, long long lo, long long hi) {
  if (value < lo || value > hi) {
    fail(key, "an integer in " + std::to_string(lo) + ".." + std::to_string(hi),
         std::to_string(value));
  }
}

void check_double(std::string_view key, double value, double lo, double hi, bool lo_open) {
  const bool above_lo = lo_open ? value > lo : value >= lo;
  if (!(above_lo && value <= hi)) {
    std::ostringstream expected;
    expected << "a number in " << (lo_open ? "(" : "[") << lo << ", " << hi << "]";
    std::ostringstream got;
    got << value;
    fail(key, expected.str(), got.str());
  }
}

int read_int(std::string_view key, const nlohmann::json& value) {
  if (!value.is_number_integer()) fail(key, "an integer", value.dump());
  const long long number = value.get<long long>();
  check_int(key, number, -(1LL << 31), (1LL << 31) - 1);
  return static_cast<int>(number);
}

double read_double(std::string_view key, const nlohmann::json& value) {
  if (!value.is_number()) fail(key, "a number", value.dump());
  return value.get<double>();
}

// One field: its key and how to read it into a config.
struct Field {
  std::string_view key;
  std::function<void(EvolutionConfig&, std::string_view, const nlohmann::json&)> read;
};

template <typename Member>
Field int_field(std::string_view key, Member member) {
  return {key, [member](EvolutionConfig& c, std::string_view k, const nlohmann::json& v) {
            c.*member = read_int(k, v);
          }};
}

template <typename Member>
Field double_field(std::string_view key, Member member) {
  return {key, [member](EvolutionConfig& c, std::string_view k, const nlohmann::json& v) {
            c.*member = read_double(k, v);
          }};
}

const std::vector<Field>& fields() {
  static const std::vector<Field> all = {
      int_field("population_size", &EvolutionConfig::population_size),
      int_field("tournament_size", &EvolutionConfig::tournament_size),
      double_field("crossover_rate", &EvolutionConfig::crossover_rate),
      double_field("homologous_ratio", &EvolutionConfig::homologous_ratio),
      double_field("mutation_rate", &EvolutionConfig::mutation_rate),
      double_field("initial_length_mean", &EvolutionConfig::initial_length_mean),
      double_field("initial_length_sd", &EvolutionConfig::initial_length_sd),
      int_field("max_length", &EvolutionConfig::max_length),
      int_field("batch_tournaments", &EvolutionConfig::batch_tournaments),
      int_field("cache_capacity", &EvolutionConfig::cache_capacity),
      double_field("seed_variants", &EvolutionConfig::seed_variants),
  };
  return all;
}

std::string known_keys() {
  std::string keys = "preset";
  for (const Field& field : fields()) keys += ", " + std::string(field.key);
  return keys;
}

const Field* find_field(std::string_view key) {
  for (const Field& field : fields()) {
    if (field.key == key) return &field;
  }
  return nullptr;
}

EvolutionConfig base_config(const nlohmann::json& section) {
  const auto preset = section.find("preset");
  if (preset == section.end()) return EvolutionConfig{};
  if (!preset->is_string()) fail("preset", "a string", preset->dump());
  try {
    return evolution_preset(preset->get<std::string>());
  } catch (const ConfigError& error) {
    throw ConfigError(key_path("preset") + ": " + error.what());
  }
}

}  // namespace

EvolutionConfig evolution_preset(std::string_view name) {
  if (name == "default") return EvolutionConfig{};
  if (name == "paper") {
    EvolutionConfig paper;
    paper.batch_tournaments = 1;
    return paper;
  }
  throw ConfigError("unknown evolution preset '" + std::string(name) + "' (known: default, paper)");
}

void validate(const EvolutionConfig& c) {
  if (c.population_size < 8) {
    fail("population_size", "an integer >= 8", std::to_string(c.population_size));
  }
  check_int("population_size", c.population_size, 8, kMaxPopulationSize);
  check_int("tournament_size", c.tournament_size, 4, 4);
  check_double("crossover_rate", c.crossover_rate, 0.0, 1.0, false);
  check_double("homologous_ratio", c.homologous_ratio, 0.0, 1.0, false);
  check_double("mutation_rate", c.mutation_rate, 0.0, 1.0, false);
  check_int("max_length", c.max_length, 1, kMaxGenomeLength);
  check_double("initial_length_mean", c.initial_length_mean, 0.0, c.max_length, true);
  check_double("initial_length_sd", c.initial_length_sd, 0.0, c.max_length, false);
  check_int("batch_tournaments", c.batch_tournaments, 1, 64);
  check_int("cache_capacity", c.cache_capacity, 0, 100000000);
  check_double("seed_variants", c.seed_variants, 0.0, 1.0, false);
}

EvolutionConfig evolution_config_from_json(const nlohmann::json& section) {
  if (!section.is_object()) {
    throw ConfigError(std::string(kSection) + ": expected an object, got " + section.dump());
  }
  EvolutionConfig config = base_config(section);
  for (const auto& [key, value] : section.items()) {
    if (key == "preset") continue;
    const Field* field = find_field(key);
    if (field == nullptr) {
      throw ConfigError(key_path(key) + ": unknown key (known: " + known_keys() + ")");
    }
    field->read(config, key, value);
  }
  validate(config);
  return config;
}

nlohmann::json to_json(const EvolutionConfig& c) {
  // clang-format off
  return nlohmann::json{
      {"population_size", c.population_size},
      {"tournament_size", c.tournament_size},
      {"crossover_rate", c.crossover_rate},
      {"homologous_ratio", c.homologous_ratio},
      {"mutation_rate", c.mutation_rate},
      {"initial_length_mean", c.initial_length_mean},
      {"initial_length_sd", c.initial_length_sd},
      {"max_length", c.max_length},
      {"batch_tournaments", c.batch_tournaments},
      {"cache_capacity", c.cache_capacity},
      {"seed_variants", c.seed_variants},
  };
  // clang-format on
}

}  // namespace regait::evolution
