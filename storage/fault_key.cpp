#include "storage/fault_key.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <set>
#include <tuple>

#include "storage/error.hpp"

namespace regait::storage {
namespace {

[[noreturn]] void refuse(std::string_view canonical, std::string_view entry, const std::string& why) {
  throw StorageError(StorageError::Kind::invalid_input,
                     "fault set '" + std::string(canonical) + "': entry '" + std::string(entry) +
                         "': " + why + " (expected \"joint:kind@param,...\" joined by ';')");
}

bool name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
         c == '_' || c == '-' || c == '.';
}

bool valid_name(std::string_view name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), name_char);
}

double parse_number(std::string_view canonical, std::string_view entry, std::string_view text) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc() || end != text.data() + text.size() ||
      !std::isfinite(value)) {
    refuse(canonical, entry, "parameter '" + std::string(text) + "' is not a finite number");
  }
  return value;
}

}  // namespace

std::vector<FaultKeyEntry> parse_fault_key(std::string_view canonical) {
  std::vector<FaultKeyEntry> entries;
  if (canonical.empty()) return entries;
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = std::min(canonical.find(';', start), canonical.size());
    const std::string_view entry = canonical.substr(start, end - start);
    const std::size_t colon = entry.find(':');
    if (colon == std::string_view::npos) refuse(canonical, entry, "no ':' after the target");
    const std::size_t at = entry.find('@', colon);
    FaultKeyEntry parsed;
    parsed.target = std::string(entry.substr(0, colon));
    parsed.kind = std::string(entry.substr(colon + 1, (at == std::string_view::npos ? entry.size() : at) - colon - 1));
    if (!valid_name(parsed.target)) refuse(canonical, entry, "bad target name");
    if (!valid_name(parsed.kind)) refuse(canonical, entry, "bad fault kind");
    if (at != std::string_view::npos) {
      std::string_view params = entry.substr(at + 1);
      for (;;) {
        const std::size_t comma = std::min(params.find(','), params.size());
        parsed.params.push_back(parse_number(canonical, entry, params.substr(0, comma)));
        if (comma == params.size()) break;
        params.remove_prefix(comma + 1);
      }
    }
    entries.push_back(std::move(parsed));
    if (end == canonical.size()) break;
    start = end + 1;
  }
  return entries;
}

ConditionSimilarity compare_fault_keys(std::string_view wanted_text,
                                       const std::vector<FaultKeyEntry>& wanted,
                                       std::string_view candidate_text,
                                       const std::vector<FaultKeyEntry>& candidate) {
  ConditionSimilarity similarity;
  similarity.exact = wanted_text == candidate_text;
  std::set<std::string_view> wanted_targets, candidate_targets;
  for (const auto& e : wanted) wanted_targets.insert(e.target);
  for (const auto& e : candidate) candidate_targets.insert(e.target);
  similarity.same_targets = wanted_targets == candidate_targets;
  for (const auto& target : candidate_targets) {
    similarity.shared_targets += static_cast<int>(wanted_targets.count(target));
  }
  for (const auto& e : candidate) {
    if (wanted_targets.count(e.target) == 0) ++similarity.extra_faults;
  }
  // Each wanted (target, kind) pairs with at most one candidate entry.
  std::vector<bool> used(candidate.size(), false);
  for (const auto& w : wanted) {
    for (std::size_t i = 0; i < candidate.size(); ++i) {
      const auto& c = candidate[i];
      if (used[i] || c.target != w.target || c.kind != w.kind) continue;
      used[i] = true;
      ++similarity.shared_kinds;
      const std::size_t n = std::max(w.params.size(), c.params.size());
      for (std::size_t p = 0; p < n; ++p) {
        if (p >= w.params.size() || p >= c.params.size()) {
          similarity.param_distance += 1.0;  // a parameter only one side has
          continue;
        }
        const double a = w.params[p], b = c.params[p];
        similarity.param_distance += std::abs(a - b) / std::max({1.0, std::abs(a), std::abs(b)});
      }
      break;
    }
  }
  return similarity;
}

bool nearer(const ConditionSimilarity& a, const ConditionSimilarity& b) {
  // Larger is better for the first four, smaller for the last two.
  return std::tuple(a.exact, a.same_targets, a.shared_targets, a.shared_kinds, -a.extra_faults,
                    -a.param_distance) >
         std::tuple(b.exact, b.same_targets, b.shared_targets, b.shared_kinds, -b.extra_faults,
                    -b.param_distance);
}

}  // namespace regait::storage
