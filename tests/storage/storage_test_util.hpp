// Helpers for the storage tests: a temporary directory removed at the end, and
// genomes / numbers made from an integer, so every test writes real, distinct rows.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "storage/archive.hpp"

namespace regait::storage::testing {

class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "regait-storage-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::permissions(path_, std::filesystem::perms::owner_all, ignored);
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string file(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// A 64-hex "content hash" unique to (i, salt); tests need distinct ids, not SHA-256.
inline std::string hash_of(long long i, unsigned salt = 0) {
  char buffer[65];
  std::snprintf(buffer, sizeof buffer, "%08x%016llx%08x%016llx%016llx", salt,
                static_cast<unsigned long long>(i) * 0x9e3779b97f4a7c15ULL, salt ^ 0xabcdefu,
                static_cast<unsigned long long>(i), static_cast<unsigned long long>(i) ^ 0x5555ULL);
  return std::string(buffer, 64);
}

// A genome of `length` instructions in the paper's text form, varying with i.
inline GenomeRecord genome_of(long long i, int length = 3, unsigned salt = 0) {
  GenomeRecord genome;
  genome.hash = hash_of(i, salt);
  for (int k = 0; k < length; ++k) {
    genome.text += std::to_string((i + k) % 24) + ", " + std::to_string(k % 24) + ", " +
                   std::to_string(1 + (i + k) % 5) + ", " + std::to_string(12 + k % 12) + ",\n";
  }
  genome.length = length;
  return genome;
}

inline EvaluationNumbers numbers_of(double fitness, double distance = 0.0) {
  EvaluationNumbers n;
  n.fitness = fitness;
  n.distance_m = distance;
  n.lateral_m = 0.1;
  n.heading_deg = -3.5;
  n.survived_ticks = 2500;
  n.fell = false;
  n.steps = 12;
  n.slip_m = 0.02;
  n.energy_j = 40.0;
  return n;
}

// Runs `f` and returns the StorageError it throws (fails the test if none).
template <typename F>
StorageError error_of(F&& f) {
  try {
    f();
  } catch (const StorageError& e) {
    return e;
  }
  ADD_FAILURE() << "no StorageError thrown";
  return StorageError(StorageError::Kind::internal, "none");
}

}  // namespace regait::storage::testing
