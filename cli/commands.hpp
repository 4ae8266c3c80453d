// regait's subcommands. Each takes the arguments after its name and returns the exit
// status: 0 done, 1 failed at run time, 2 bad command line or bad input file.
#pragma once

#include <chrono>
#include <filesystem>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "base/log.hpp"
#include "models/fault_set.hpp"
#include "models/robot_model.hpp"

namespace regait::cli {

int cmd_show(int argc, char** argv);
int cmd_replay(int argc, char** argv);
int cmd_evolve(int argc, char** argv);
int cmd_evolve_gait(int argc, char** argv);
int cmd_archive(int argc, char** argv);
int cmd_repertoire(int argc, char** argv);
int cmd_model(int argc, char** argv);
int cmd_bus_emulator(int argc, char** argv);

// The model used when no --model is given: $REGAIT_MODEL, else the source tree's or
// the installed models/elvina.json.
std::string default_model_path();
std::shared_ptr<const models::RobotModel> load_model_or_default(const std::string& path);
// Files shipped with regait, from the source tree in a build, else the installed data
// directory; "" when neither exists.
std::string default_start_genome();  // models/genomes/start.genome
std::string default_gait_path();     // models/gaits/elvina-static.gait

// Writes `value` (indented) to `path` through a temporary renamed into place.
void write_json_file(const std::filesystem::path& path, const nlohmann::json& value);

// Wall time since `start`, seconds (progress lines, time budgets).
double seconds_since(std::chrono::steady_clock::time_point start);

// `value` with `digits` digits after the point, for progress lines and summaries.
using log::fixed;

// --faults SPEC: an existing file (JSON, or holding a canonical string), else the
// canonical string itself (docs/faults.md). Throws models::FaultError.
models::FaultSet load_fault_spec(const std::string& spec);
// The model (default if `model_path` is empty) with the faults of `fault_spec` applied
// ("" = as it is).
std::shared_ptr<const models::RobotModel> load_model_with_faults(const std::string& model_path,
                                                                 const std::string& fault_spec);

}  // namespace regait::cli
