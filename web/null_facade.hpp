// A DaemonFacade that answers every call with an empty object: for what exercises the API
// alone (the router's fuzz target, the router and stream tests), which override the calls
// they need. No daemon behind it.
#pragma once

#include <nlohmann/json.hpp>

#include "web/daemon_facade.hpp"

namespace regait::web {

class NullFacade : public DaemonFacade {
 public:
  nlohmann::json status() override { return nlohmann::json::object(); }
  nlohmann::json frame() override { return nlohmann::json::object(); }
  nlohmann::json controller() override { return nlohmann::json::object(); }
  nlohmann::json deploy(const std::string&) override { return nlohmann::json::object(); }
  nlohmann::json faults(int) override { return nlohmann::json::object(); }
  nlohmann::json inject(const std::string&, const std::string&, const std::vector<double>&) override {
    return nlohmann::json::object();
  }
  nlohmann::json clear_fault(std::int64_t) override { return nlohmann::json::object(); }
  nlohmann::json genomes(const std::string&, int) override { return nlohmann::json::object(); }
  nlohmann::json genome(const std::string&) override { return nlohmann::json::object(); }
  nlohmann::json runs(int) override { return nlohmann::json::object(); }
  nlohmann::json run_stats(std::int64_t) override { return nlohmann::json::object(); }
  MetricsSnapshot metrics() override { return {}; }
};

}  // namespace regait::web
