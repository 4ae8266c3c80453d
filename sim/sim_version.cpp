#include "sim/sim_version.hpp"

namespace regait::sim {

const char* sim_version() noexcept { return REGAIT_SIM_VERSION; }

}  // namespace regait::sim
