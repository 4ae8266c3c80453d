#include "evolution/config.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace regait::evolution {
namespace {

using nlohmann::json;

std::string config_error(const json& section) {
  try {
    evolution_config_from_json(section);
  } catch (const ConfigError& error) {
    return error.what();
  }
  return "";
}

TEST(EvolutionConfig, DefaultsAreTable2) {
  const EvolutionConfig config;
  EXPECT_EQ(config.population_size, 800);
  EXPECT_EQ(config.tournament_size, 4);
  EXPECT_EQ(config.crossover_rate, 1.0);
  EXPECT_EQ(config.homologous_ratio, 0.8);
  EXPECT_EQ(config.mutation_rate, 0.8);
  EXPECT_EQ(config.initial_length_mean, 20.0);
  EXPECT_EQ(config.initial_length_sd, 5.0);
  EXPECT_EQ(config.max_length, 256);
  EXPECT_EQ(config.batch_tournaments, 4);
  EXPECT_NO_THROW(validate(config));
}

TEST(EvolutionConfig, Presets) {
  EXPECT_EQ(evolution_preset("default"), EvolutionConfig{});
  EvolutionConfig paper;
  paper.batch_tournaments = 1;
  EXPECT_EQ(evolution_preset("paper"), paper);
  EXPECT_THROW(evolution_preset("fast"), ConfigError);
}

TEST(EvolutionConfig, JsonRoundTripsAndMissingKeysKeepDefaults) {
  EvolutionConfig config;
  config.population_size = 300;
  config.homologous_ratio = 0.5;
  config.cache_capacity = 0;
  EXPECT_EQ(evolution_config_from_json(to_json(config)), config);
  EXPECT_EQ(evolution_config_from_json(json::object()), EvolutionConfig{});
  EXPECT_EQ(evolution_config_from_json(json{{"population_size", 300}}).population_size, 300);
}

TEST(EvolutionConfig, PresetKeyIsTheBase) {
  const EvolutionConfig config =
      evolution_config_from_json(json{{"preset", "paper"}, {"population_size", 100}});
  EXPECT_EQ(config.batch_tournaments, 1);
  EXPECT_EQ(config.population_size, 100);
  EXPECT_EQ(config_error(json{{"preset", "quick"}}),
            "evolution.preset: unknown evolution preset 'quick' (known: default, paper)");
  EXPECT_EQ(config_error(json{{"preset", 3}}), "evolution.preset: expected a string, got 3");
}

TEST(EvolutionConfig, ErrorsNameTheKey) {
  EXPECT_EQ(config_error(json{{"population_size", -3}}),
            "evolution.population_size: expected an integer >= 8, got -3");
  EXPECT_EQ(config_error(json{{"population_size", 7}}),
            "evolution.population_size: expected an integer >= 8, got 7");
  EXPECT_EQ(config_error(json{{"population_size", 80.5}}),
            "evolution.population_size: expected an integer, got 80.5");
  EXPECT_EQ(config_error(json{{"population_size", "800"}}),
            "evolution.population_size: expected an integer, got \"800\"");
  EXPECT_EQ(config_error(json{{"population_size", true}}),
            "evolution.population_size: expected an integer, got true");
  EXPECT_EQ(config_error(json{{"population_size", 1LL << 40}}),
            "evolution.population_size: expected an integer in -2147483648..2147483647, got "
            "1099511627776");
  EXPECT_EQ(config_error(json{{"tournament_size", 5}}),
            "evolution.tournament_size: expected an integer in 4..4, got 5");
  EXPECT_EQ(config_error(json{{"crossover_rate", 1.5}}),
            "evolution.crossover_rate: expected a number in [0, 1], got 1.5");
  EXPECT_EQ(config_error(json{{"mutation_rate", "high"}}),
            "evolution.mutation_rate: expected a number, got \"high\"");
  EXPECT_EQ(config_error(json{{"homologous_ratio", -0.1}}),
            "evolution.homologous_ratio: expected a number in [0, 1], got -0.1");
  EXPECT_EQ(config_error(json{{"max_length", 257}}),
            "evolution.max_length: expected an integer in 1..256, got 257");
  EXPECT_EQ(config_error(json{{"initial_length_mean", 0}}),
            "evolution.initial_length_mean: expected a number in (0, 256], got 0");
  EXPECT_EQ(config_error(json{{"initial_length_sd", -1}}),
            "evolution.initial_length_sd: expected a number in [0, 256], got -1");
  EXPECT_EQ(config_error(json{{"batch_tournaments", 0}}),
            "evolution.batch_tournaments: expected an integer in 1..64, got 0");
  EXPECT_EQ(config_error(json{{"cache_capacity", -1}}),
            "evolution.cache_capacity: expected an integer in 0..100000000, got -1");
  EXPECT_EQ(config_error(json{{"populaton_size", 800}}),
            "evolution.populaton_size: unknown key (known: preset, population_size, "
            "tournament_size, crossover_rate, homologous_ratio, mutation_rate, "
            "initial_length_mean, initial_length_sd, max_length, batch_tournaments, "
            "cache_capacity, seed_variants)");
  EXPECT_EQ(config_error(json::array()), "evolution: expected an object, got []");
}

TEST(EvolutionConfig, IntegersAreAcceptedWhereNumbersAreExpected) {
  const EvolutionConfig config = evolution_config_from_json(json{{"crossover_rate", 1}});
  EXPECT_EQ(config.crossover_rate, 1.0);
}

}  // namespace
}  // namespace regait::evolution
