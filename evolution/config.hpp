// EvolutionConfig: the "evolution" section of the configuration file.
//
// Defaults are the paper's Table 2 except batch_tournaments (the "default" preset runs
// 4 tournaments per batch for parallel evaluation; the "paper" preset runs 1, the
// paper's strictly sequential steady state). JSON keys are the field names; a section
// may start from a preset: {"preset": "paper", "population_size": 300}.
#pragma once

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <string_view>

namespace regait::evolution {

// what() starts with the key path: "evolution.population_size: expected ...".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct EvolutionConfig {
  int population_size = 800;          // members, 8..1000000
  int tournament_size = 4;            // must be 4: best two breed, worst two are replaced
  double crossover_rate = 1.0;        // probability that the two winners cross over, 0..1
  double homologous_ratio = 0.8;      // share of crossovers that are homologous (4 : 1), 0..1
  double mutation_rate = 0.8;         // probability that a child is mutated, 0..1
  double initial_length_mean = 20.0;  // instructions, Normal(mean, sd), > 0
  double initial_length_sd = 5.0;     // instructions, >= 0
  int max_length = 256;               // instructions, 1..256
  int batch_tournaments = 4;          // tournaments evaluated together in parallel, 1..64
  int cache_capacity = 200000;        // outcomes kept for re-born genomes; 0 disables
  // Warm start: the share (0..1) of the initial population's slots after the seed genomes
  // that are variants of the seeds (each a seed with 1..3 point mutations, the seeds in
  // turn); the rest random. 0 (the paper): seeds, then random programs. Without seeds: none.
  double seed_variants = 0.0;
  // Registers a source gene may name: 26 with the controller's clock, 24 without (the
  // paper's). Not a JSON key: derived from the controller (RunConfig, run_config.hpp).
  int source_registers = 26;

  friend bool operator==(const EvolutionConfig&, const EvolutionConfig&) = default;
};

// "default" or "paper"; throws ConfigError for any other name.
EvolutionConfig evolution_preset(std::string_view name);

// Parses the "evolution" sub-object. Rejects unknown keys, wrong types and values out of
// range with a ConfigError naming the key. Missing keys keep the preset's value.
EvolutionConfig evolution_config_from_json(const nlohmann::json& section);
nlohmann::json to_json(const EvolutionConfig& config);

// Throws ConfigError if a field is out of range (the checks from_json applies).
void validate(const EvolutionConfig& config);

}  // namespace regait::evolution
