// Running the regait binary from tests: real child processes, real files.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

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

// Runs the regait binary with `args` (a shell-quoted string), capturing both streams.
inline Result regait(const std::string& args) {
  isolate_default_archive();
  const fs::path err_file =
      fs::temp_directory_path() / ("regait-cli-test-" + std::to_string(::getpid()) + ".err");
  const std::string command = std::string(REGAIT_BINARY) + " " + args + " 2>" + err_file.string();
  Result r;
  FILE* pipe = ::popen(command.c_str(), "r");
  std::array<char, 4096> buffer{};
  while (std::size_t n = std::fread(buffer.data(), 1, buffer.size(), pipe))
    r.out.append(buffer.data(), n);
  const int raw = ::pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::ifstream err(err_file);
  std::stringstream text;
  text << err.rdbuf();
  r.err = text.str();
  fs::remove(err_file);
  return r;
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
