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

std::shared_ptr<const models::RobotModel> load_model_or_default(const std::string& path) {
  return models::load_model_file(path.empty() ? default_model_path() : path);
}

}  // namespace regait::cli
