// The simulator's identity: archived fitness is comparable only between evaluations of
// one simulator version (docs/archive.md, docs/decisions.md).
#pragma once

namespace regait::sim {

// This build's simulator version (CMake's REGAIT_SIM_VERSION: regait and ODE versions).
const char* sim_version() noexcept;

}  // namespace regait::sim
