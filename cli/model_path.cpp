#include <cstdlib>
#include <filesystem>

#include "cli/commands.hpp"

namespace regait::cli {

std::string default_model_path() {
  if (const char* env = std::getenv("REGAIT_MODEL"); env && *env) return env;
  // A build runs from its source tree; an installed binary uses the data directory.
  const std::filesystem::path source = std::filesystem::path(REGAIT_SOURCE_DIR) / "models/elvina.json";
  if (std::filesystem::exists(source)) return source.string();
  return std::string(REGAIT_DATA_DIR) + "/models/elvina.json";
}

namespace {

std::string shipped_file(const std::string& in_source, const std::string& installed) {
  for (const std::string& path : {std::string(REGAIT_SOURCE_DIR) + "/" + in_source, std::string(REGAIT_DATA_DIR) + "/" + installed}) {
    if (std::filesystem::exists(path)) return path;
  }
  return "";
}

}  // namespace

std::string default_start_genome() { return shipped_file("models/genomes/start.genome", "genomes/start.genome"); }
std::string default_gait_path() { return shipped_file("models/gaits/elvina-static.gait", "gaits/elvina-static.gait"); }

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::shared_ptr<const models::RobotModel> load_model_or_default(const std::string& path) {
  return models::load_model_file(path.empty() ? default_model_path() : path);
}

}  // namespace regait::cli
