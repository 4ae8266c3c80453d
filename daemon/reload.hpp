// SIGHUP (docs/daemon.md, "Reload"): the daemon re-reads its --config file and applies
// what can change safely at run time; the rest is reported as needing a restart and stays
// as it is. A file that does not parse or validate is refused with its field named, and
// the configuration in effect is kept: the daemon runs on.
//
// What is reloadable is declared by listeners: each names the configuration keys (the
// dotted leaves of to_json(), e.g. "recovery.margin") it applies at run time and is
// called with the configuration in effect after every accepted reload, changed or not
// (so a listener can re-read a file the configuration names, such as the API's token).
// A changed key no listener declared needs a restart.
//
// Threads: the main thread (construction, add_listener, reload).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "daemon/daemon_config.hpp"

namespace regait::daemon {

struct ReloadListener {
  std::string name;               // for the log: "log", "supervisor", "api", ...
  std::vector<std::string> keys;  // the keys it applies at run time ("recovery.margin")
  std::function<void(const DaemonConfig& in_effect)> apply;  // may throw: logged, the rest still applied
};

struct ConfigChange {
  std::string key;     // "recovery.margin"
  std::string before;  // the value: a string bare, others as JSON; "(none)" when absent
  std::string after;
};

struct ReloadReport {
  bool accepted = false;
  std::string error;                    // refused: why, with the field named
  std::vector<ConfigChange> applied;    // changed and in effect now
  std::vector<ConfigChange> restart;    // changed in the file, in effect after a restart
  std::vector<std::string> failed;      // listeners that threw: "name: what"
};

// The recovery settings a reload applies from the next recovery on (Supervisor::
// set_recovery_config); recovery.work_dir needs a restart.
inline const std::vector<std::string> kReloadableRecoveryKeys = {
    "recovery.budget_minutes", "recovery.margin",       "recovery.threads",           "recovery.population",
    "recovery.seed",           "recovery.max_restarts", "recovery.restart_backoff_s", "recovery.hang_timeout_s",
    "recovery.nice"};

// The keys whose value differs between two configurations, sorted by key.
std::vector<ConfigChange> config_changes(const DaemonConfig& before, const DaemonConfig& after);

class ConfigReloader {
 public:
  // `prepare` is what the daemon does to a freshly loaded file before using it (the
  // command-line overrides, the defaults it fills in); it is applied to every reloaded
  // file too, so those never show up as changes. `in_effect` has been prepared.
  ConfigReloader(std::string path, DaemonConfig in_effect, std::function<void(DaemonConfig&)> prepare);

  void add_listener(ReloadListener listener);

  // Reads the file again and applies it; logs one line (config.reloaded or
  // config.reload_refused) and returns what happened.
  ReloadReport reload();

  const DaemonConfig& in_effect() const noexcept { return in_effect_; }
  const std::string& path() const noexcept { return path_; }

 private:
  bool reloadable(const std::string& key) const;

  std::string path_;
  DaemonConfig in_effect_;
  std::function<void(DaemonConfig&)> prepare_;
  std::vector<ReloadListener> listeners_;
};

}  // namespace regait::daemon
