// The fault log (docs/daemon.md, "Recovery"): the archive's fault_events as the daemon
// keeps them open. Each fault the operator injects and each the detector diagnoses is
// one row, open until it is cleared; one open row per (source, target, kind). The
// supervisor decides when; this keeps the ids and writes the rows.
// Thread-safe: injections come from the API's thread, diagnoses from the supervisor's.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

#include "models/fault_set.hpp"
#include "storage/archive.hpp"

namespace regait::daemon {

class FaultLog {
 public:
  enum class Source { injected, detected };
  using Key = std::pair<std::string, std::string>;  // target, kind name

  explicit FaultLog(storage::Archive& archive) : archive_(archive) {}

  static Key key_of(const models::Fault& fault);
  // The row for `fault` (its parameters; `confidence` and `evidence_json` for a diagnosis),
  // written open; returns its id. A key already open is re-pointed at the new row.
  std::int64_t open(Source source, const models::Fault& fault, double confidence = 0,
                    std::optional<std::string> evidence_json = std::nullopt);
  // Clears the open row of `key` in the archive; false if none was open.
  bool close(Source source, const Key& key);
  bool is_open(Source source, const Key& key) const;
  // The key of the open injected row `id`, if there is one.
  std::optional<Key> injected_key(std::int64_t id) const;

 private:
  std::map<Key, std::int64_t>& rows(Source source) { return source == Source::injected ? injected_ : detected_; }
  const std::map<Key, std::int64_t>& rows(Source source) const {
    return source == Source::injected ? injected_ : detected_;
  }

  storage::Archive& archive_;
  mutable std::mutex mutex_;  // the maps (archive calls are made outside it)
  std::map<Key, std::int64_t> injected_, detected_;
};

}  // namespace regait::daemon
