#include <nlohmann/json.hpp>

#include "evolution/evaluator.hpp"

namespace regait::evolution {

nlohmann::json to_json(const Outcome& o) {
  return {{"fitness", o.fitness},         {"distance_m", o.distance_m},
          {"lateral_m", o.lateral_m},     {"heading_deg", o.heading_deg},
          {"survived_ticks", o.survived_ticks}, {"fell", o.fell},
          {"steps", o.steps},             {"slip_m", o.slip_m},
          {"energy_j", o.energy_j},       {"diverged", o.diverged}};
}

}  // namespace regait::evolution
