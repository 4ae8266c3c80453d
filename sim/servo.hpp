// The servo's thermal model, one tick at a time (docs/model-format.md, "Servo thermal
// model"). Pure functions of the servo's parameters: SimState runs them per joint.
#pragma once

#include <cmath>

#include "models/robot_model.hpp"

namespace regait::sim {

// Load at or above this fraction of the stall torque counts as saturated; saturated for
// kOverloadSeconds sets the overload error flag (a servo bus's "overload" bit).
inline constexpr double kSaturatedLoad = 0.95;
inline constexpr double kOverloadSeconds = 0.5;

struct ServoThermal {
  double temperature_c = 25.0;  // °C
  bool shut_down = false;       // overheated: limp until cooled to resume_c
  int saturated_ticks = 0;      // consecutive ticks at >= kSaturatedLoad
};

// Per-servo constants of the update, computed once (no exp() on the tick).
struct ThermalConstants {
  double decay = 1.0;        // exp(-dt / thermal_time_s)
  int overload_ticks = 1;    // kOverloadSeconds in ticks
};

ThermalConstants thermal_constants(const models::Servo& servo, double dt_s) noexcept;

// One tick: the temperature relaxes exactly (exponentially) towards
// ambient + thermal_rise_c * load² over the tick; at or above shutdown_c the servo shuts
// down and stays down until it has cooled to resume_c. `load` is the electrical load as
// a fraction of the stall torque, 0..1.
inline void thermal_step(const models::Servo& servo, const ThermalConstants& k, double ambient_c,
                         double load, ServoThermal& state) noexcept {
  const double equilibrium = ambient_c + servo.thermal_rise_c * load * load;
  state.temperature_c = equilibrium + (state.temperature_c - equilibrium) * k.decay;
  if (!state.shut_down && state.temperature_c >= servo.shutdown_c) state.shut_down = true;
  if (state.shut_down && state.temperature_c <= servo.resume_c) state.shut_down = false;
  state.saturated_ticks = load >= kSaturatedLoad ? state.saturated_ticks + 1 : 0;
}

inline bool overloaded(const ServoThermal& state, const ThermalConstants& k) noexcept {
  return state.saturated_ticks >= k.overload_ticks;
}

}  // namespace regait::sim
