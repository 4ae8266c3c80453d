// OutcomeCache: outcomes of genomes already evaluated, so that a genome re-born by
// variation is never simulated twice. Evaluation is deterministic, so the cache changes
// only speed, never results. Main thread only (not thread-safe).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <unordered_map>
#include <vector>

#include "evolution/evaluator.hpp"
#include "evolution/genome.hpp"

namespace regait::evolution {

// 64-bit fingerprint of a genome's instructions (not a content id: use content_hash for
// that). Equal genomes have equal fingerprints; the cache compares genomes on a match.
std::uint64_t fingerprint(const Genome& genome) noexcept;

class OutcomeCache {
 public:
  explicit OutcomeCache(std::size_t capacity) : capacity_(capacity) {}

  std::optional<Outcome> find(const Genome& genome, std::uint64_t key) const;
  // Keeps at most `capacity` entries, evicting the oldest; capacity 0 stores nothing.
  void insert(const Genome& genome, std::uint64_t key, const Outcome& outcome);

  std::size_t size() const noexcept { return order_.size(); }

 private:
  struct Entry {
    Genome genome;
    Outcome outcome;
  };
  std::size_t capacity_;
  std::unordered_map<std::uint64_t, std::vector<Entry>> entries_;  // by fingerprint
  std::deque<std::uint64_t> order_;  // fingerprints, oldest first: the eviction order
};

}  // namespace regait::evolution
