#include "daemon/reload.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <utility>

#include "base/log.hpp"

namespace regait::daemon {

namespace {

using json = nlohmann::json;

// The leaves of a configuration document, as (dotted key, value), in document order.
void flatten(const json& node, const std::string& prefix, std::vector<std::pair<std::string, json>>& out) {
  if (node.is_object() && !node.empty()) {
    for (const auto& [key, value] : node.items()) flatten(value, prefix.empty() ? key : prefix + "." + key, out);
  } else {
    out.emplace_back(prefix, node);
  }
}

std::vector<std::pair<std::string, json>> leaves(const DaemonConfig& c) {
  std::vector<std::pair<std::string, json>> out;
  flatten(to_json(c), "", out);
  return out;
}

json::json_pointer pointer_of(const std::string& dotted) {
  std::string p = "/" + dotted;
  std::replace(p.begin(), p.end(), '.', '/');
  return json::json_pointer(p);
}

// A value for the log line: strings bare (logfmt quotes the whole field), the rest as JSON.
std::string value_text(const json& v) {
  if (v.is_string()) return v.get<std::string>().empty() ? "\"\"" : v.get<std::string>();
  return v.dump();
}

std::string describe(const std::vector<ConfigChange>& changes) {
  if (changes.empty()) return "-";
  std::string out;
  for (const ConfigChange& c : changes) out += (out.empty() ? "" : ", ") + c.key + " " + c.before + " -> " + c.after;
  return out;
}

}  // namespace

std::vector<ConfigChange> config_changes(const DaemonConfig& before, const DaemonConfig& after) {
  const auto a = leaves(before);
  const auto b = leaves(after);
  std::vector<ConfigChange> out;
  const auto find = [](const auto& list, const std::string& key) -> const json* {
    for (const auto& [k, v] : list)
      if (k == key) return &v;
    return nullptr;
  };
  for (const auto& [key, value] : b) {
    const json* old = find(a, key);
    if (!old || *old != value) out.push_back({key, old ? value_text(*old) : "(none)", value_text(value)});
  }
  for (const auto& [key, value] : a)
    if (!find(b, key)) out.push_back({key, value_text(value), "(none)"});
  return out;
}

ConfigReloader::ConfigReloader(std::string path, DaemonConfig in_effect, std::function<void(DaemonConfig&)> prepare)
    : path_(std::move(path)), in_effect_(std::move(in_effect)), prepare_(std::move(prepare)) {}

void ConfigReloader::add_listener(ReloadListener listener) { listeners_.push_back(std::move(listener)); }

bool ConfigReloader::reloadable(const std::string& key) const {
  for (const ReloadListener& l : listeners_)
    if (std::find(l.keys.begin(), l.keys.end(), key) != l.keys.end()) return true;
  return false;
}

ReloadReport ConfigReloader::reload() {
  ReloadReport report;
  DaemonConfig next;
  try {
    next = load_daemon_config(path_);
    if (prepare_) prepare_(next);
  } catch (const std::exception& e) {  // DaemonConfigError names the field; anything else is refused too
    report.error = e.what();
    log::error("config.reload_refused",
               {{"file", path_}, {"error", report.error}, {"note", "the configuration in effect is kept"}});
    return report;
  }
  for (ConfigChange& change : config_changes(in_effect_, next))
    (reloadable(change.key) ? report.applied : report.restart).push_back(std::move(change));

  // the configuration in effect: the old one with the reloadable keys taken from the file
  json merged = to_json(in_effect_);
  const json fresh = to_json(next);
  for (const ConfigChange& c : report.applied) merged[pointer_of(c.key)] = fresh.at(pointer_of(c.key));
  try {
    DaemonConfig adopted = daemon_config_from_json(merged);
    if (prepare_) prepare_(adopted);
    in_effect_ = std::move(adopted);
  } catch (const std::exception& e) {  // a bug, not a bad file: both halves validated
    report.error = std::string("internal: the merged configuration did not validate: ") + e.what();
    log::error("config.reload_refused", {{"file", path_}, {"error", report.error}});
    return report;
  }
  report.accepted = true;
  for (const ReloadListener& l : listeners_) {
    try {
      l.apply(in_effect_);
    } catch (const std::exception& e) {
      report.failed.push_back(l.name + ": " + e.what());
      log::error("config.reload_listener_failed", {{"listener", l.name}, {"what", e.what()}});
    }
  }
  // after the listeners, so the line shows at the new log level; a level above info
  // still gets it (as a warning): the operator asked for quiet, not to be left guessing
  log::write(log::level() > log::Level::info ? log::Level::warn : log::Level::info, "config.reloaded",
             {{"file", path_}, {"applied", describe(report.applied)}, {"restart_needed", describe(report.restart)}});
  return report;
}

}  // namespace regait::daemon
