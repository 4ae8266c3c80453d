// --faults SPEC for every subcommand: a canonical FaultSet string or a JSON file.
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/commands.hpp"
#include "models/faults.hpp"

namespace regait::cli {

models::FaultSet load_fault_spec(const std::string& spec) {
  if (std::filesystem::is_regular_file(spec)) {
    std::ifstream in(spec);
    std::stringstream text;
    text << in.rdbuf();
    if (!in) throw std::runtime_error(spec + ": cannot read");
    const std::string content = text.str();
    const auto first = content.find_first_not_of(" \t\r\n");
    try {
      // A JSON file (array or {"faults": [...]}), or a file holding a canonical string.
      if (first != std::string::npos && (content[first] == '[' || content[first] == '{')) {
        return models::FaultSet::from_json(nlohmann::json::parse(content));
      }
      return models::FaultSet::parse(content);
    } catch (const nlohmann::json::exception& e) {
      throw models::FaultError(spec + ": invalid JSON: " + e.what());
    } catch (const models::FaultError& e) {
      throw models::FaultError(spec + ": " + e.what());
    }
  }
  return models::FaultSet::parse(spec);
}

std::shared_ptr<const models::RobotModel> load_model_with_faults(const std::string& model_path,
                                                                 const std::string& fault_spec) {
  auto model = load_model_or_default(model_path);
  if (fault_spec.empty()) return model;
  return std::make_shared<const models::RobotModel>(models::apply(*model, load_fault_spec(fault_spec)));
}

}  // namespace regait::cli
