// Shell commands and files for the packaging tests (systemd-analyze, cmake --install).
#pragma once

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tests/common/child_guard.hpp"

namespace packaging_test {

struct ShellResult {
  int status = -1;
  std::string output;  // stdout and stderr
};

// Runs `command` with /bin/sh, both streams captured, through a ChildGuard
// (tests/common/child_guard.hpp): killed with its process group after `timeout`; status -1
// if killed by a signal or timed out.
inline ShellResult run(const std::string& command, std::chrono::seconds timeout = std::chrono::seconds(120)) {
  const auto r = test_support::run_shell(command, timeout, true);
  return {r.status, r.out + r.err};  // err: only the guard's note of a timeout
}

inline std::string read(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace packaging_test
