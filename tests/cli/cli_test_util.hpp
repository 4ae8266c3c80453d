// Running the regait binary from tests: real child processes (each owned by a guard, each
// with a timeout), real files.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tests/common/child_guard.hpp"

namespace cli_test {

namespace fs = std::filesystem;

struct Result {
  int status = -1;  // exit status, -1 if killed by a signal
  std::string out;
  std::string err;
};

// A fresh, empty directory under the temporary directory, unique to this process.
inline fs::path scratch(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("regait-cli-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Points the default archive ($XDG_DATA_HOME/regait/archive.db) of every child into a
// scratch directory, so tests never write the user's archive.
inline void isolate_default_archive() {
  static const bool done = [] {
    ::setenv("XDG_DATA_HOME", scratch("xdg").c_str(), 1);
    return true;
  }();
  (void)done;
}

// How long one command may take (the slowest here is a short evolution, seconds on a
// loaded machine): one that runs longer is killed, with its process group, and fails.
constexpr std::chrono::seconds kCommandTimeout{120};

// Runs the regait binary with `args` (a shell-quoted string), capturing both streams,
// through a ChildGuard (tests/common/child_guard.hpp).
inline Result regait(const std::string& args, std::chrono::seconds timeout = kCommandTimeout) {
  isolate_default_archive();
  const auto r = test_support::run_shell("exec " + std::string(REGAIT_BINARY) + " " + args, timeout);
  return {r.status, r.out, r.err};
}

inline std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A configuration small enough for tests: short evaluations, a small population.
inline fs::path small_config(const fs::path& dir) {
  const fs::path path = dir / "small.json";
  std::ofstream(path) << R"({"evolution": {"population_size": 16}, "evaluation": {"ticks": 250}})";
  return path;
}

}  // namespace cli_test
