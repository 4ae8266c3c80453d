// The canonical FaultSet string as far as the archive needs it: to rank body
// conditions by similarity. The string is produced (and fully validated) by models/;
// this parser knows only its shape, "target:kind@p1,p2;target2:kind" (entries in the
// producer's canonical order, "" for an intact body), not what kinds or targets exist.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace regait::storage {

struct FaultKeyEntry {
  std::string target;          // joint or sensor name
  std::string kind;            // "locked", "weak", ...
  std::vector<double> params;  // in the fault kind's units (servo units, factor, ...)
};

// Throws StorageError (invalid_input) naming the string and the bad entry.
std::vector<FaultKeyEntry> parse_fault_key(std::string_view canonical);

// How close a candidate body condition is to a wanted one. Ranking, best first:
// exact string match; same set of faulty targets; more shared targets; more shared
// (target, kind) pairs; fewer extra faults (on targets the wanted one does not
// have); smaller parameter distance on the shared (target, kind) pairs.
struct ConditionSimilarity {
  bool exact = false;
  bool same_targets = false;
  int shared_targets = 0;
  int shared_kinds = 0;
  int extra_faults = 0;
  double param_distance = 0.0;  // sum of |a - b| / max(1, |a|, |b|) per parameter
};

ConditionSimilarity compare_fault_keys(std::string_view wanted_text,
                                       const std::vector<FaultKeyEntry>& wanted,
                                       std::string_view candidate_text,
                                       const std::vector<FaultKeyEntry>& candidate);

// Strict weak order: true if `a` ranks before (is nearer than) `b`.
bool nearer(const ConditionSimilarity& a, const ConditionSimilarity& b);

}  // namespace regait::storage
