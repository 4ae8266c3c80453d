#include "sim/servo.hpp"

#include <algorithm>

namespace regait::sim {

ThermalConstants thermal_constants(const models::Servo& servo, double dt_s) noexcept {
  ThermalConstants k;
  k.decay = std::exp(-dt_s / servo.thermal_time_s);
  k.overload_ticks = std::max(1, static_cast<int>(std::lround(kOverloadSeconds / dt_s)));
  return k;
}

}  // namespace regait::sim
