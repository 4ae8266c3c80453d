#include "evolution/outcome_cache.hpp"

namespace regait::evolution {

std::uint64_t fingerprint(const Genome& genome) noexcept {
  // FNV-1a over the genes, then a splitmix64 finaliser to spread the bits
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (const Instruction& instruction : genome.code()) {
    for (std::uint8_t gene :
         {instruction.src1, instruction.src2, instruction.op, instruction.dst}) {
      hash = (hash ^ gene) * 0x100000001b3ULL;
    }
  }
  hash ^= genome.size();
  hash = (hash ^ (hash >> 30)) * 0xbf58476d1ce4e5b9ULL;
  hash = (hash ^ (hash >> 27)) * 0x94d049bb133111ebULL;
  return hash ^ (hash >> 31);
}

std::optional<Outcome> OutcomeCache::find(const Genome& genome, std::uint64_t key) const {
  const auto bucket = entries_.find(key);
  if (bucket == entries_.end()) return std::nullopt;
  for (const Entry& entry : bucket->second) {
    if (entry.genome == genome) return entry.outcome;
  }
  return std::nullopt;
}

void OutcomeCache::insert(const Genome& genome, std::uint64_t key, const Outcome& outcome) {
  if (capacity_ == 0 || find(genome, key)) return;
  if (order_.size() == capacity_) {
    // entries of one fingerprint are appended in time order, so the oldest is first
    const auto oldest = entries_.find(order_.front());
    oldest->second.erase(oldest->second.begin());
    if (oldest->second.empty()) entries_.erase(oldest);
    order_.pop_front();
  }
  entries_[key].push_back(Entry{genome, outcome});
  order_.push_back(key);
}

}  // namespace regait::evolution
