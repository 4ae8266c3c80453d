#include "daemon/fault_log.hpp"

#include <nlohmann/json.hpp>

namespace regait::daemon {

FaultLog::Key FaultLog::key_of(const models::Fault& fault) {
  return {fault.target, std::string(models::fault_kind_name(fault.kind))};
}

std::int64_t FaultLog::open(Source source, const models::Fault& fault, double confidence,
                            std::optional<std::string> evidence_json) {
  storage::NewFaultEvent e;
  const Key key = key_of(fault);
  e.joint_or_sensor = key.first;
  e.kind = key.second;
  e.params_json = nlohmann::json(fault.params).dump();
  e.source = source == Source::injected ? "injected" : "detected";
  if (source == Source::detected) e.confidence = confidence;
  e.evidence_json = std::move(evidence_json);
  const std::int64_t id = archive_.record_fault_event(e);
  std::lock_guard lock(mutex_);
  rows(source)[key] = id;
  return id;
}

bool FaultLog::close(Source source, const Key& key) {
  std::int64_t id = 0;
  {
    std::lock_guard lock(mutex_);
    auto& r = rows(source);
    const auto it = r.find(key);
    if (it == r.end()) return false;
    id = it->second;
    r.erase(it);
  }
  archive_.clear_fault_event(id);
  return true;
}

bool FaultLog::is_open(Source source, const Key& key) const {
  std::lock_guard lock(mutex_);
  return rows(source).contains(key);
}

std::optional<FaultLog::Key> FaultLog::injected_key(std::int64_t id) const {
  std::lock_guard lock(mutex_);
  for (const auto& [key, row] : injected_)
    if (row == id) return key;
  return std::nullopt;
}

}  // namespace regait::daemon
