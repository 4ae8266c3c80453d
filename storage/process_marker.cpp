#include "storage/process_marker.hpp"

#include <cerrno>
#include <csignal>
#include <fstream>
#include <sstream>

namespace regait::storage {
namespace {

std::optional<std::string> boot_id() {
  std::ifstream file("/proc/sys/kernel/random/boot_id");
  std::string id;
  if (!(file >> id) || id.empty()) return std::nullopt;
  return id;
}

struct ProcStat {
  char state = '?';
  std::string start_ticks;
};

// /proc/<pid>/stat: "pid (comm) state ppid ...": comm may hold spaces and ')', so
// the fields are counted from the last ')'.
std::optional<ProcStat> read_stat(pid_t pid) {
  std::ifstream file("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(file, line)) return std::nullopt;
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream fields(line.substr(close + 1));
  ProcStat stat;
  fields >> stat.state;
  // Fields 4..21 after the state, then 22 = starttime.
  std::string skipped;
  for (int field = 4; field <= 21; ++field) fields >> skipped;
  fields >> stat.start_ticks;
  if (!fields || stat.start_ticks.empty()) return std::nullopt;
  return stat;
}

}  // namespace

std::optional<std::string> process_start_marker(pid_t pid) {
  if (pid <= 0) return std::nullopt;
  const auto boot = boot_id();
  const auto stat = read_stat(pid);
  if (!boot || !stat) return std::nullopt;
  return *boot + "/" + stat->start_ticks;
}

bool process_may_be_alive(pid_t pid, const std::optional<std::string>& marker) {
  if (pid <= 0) return false;
  if (::kill(pid, 0) == -1 && errno == ESRCH) return false;
  const auto stat = read_stat(pid);
  // A zombie (or dying task) never writes again.
  if (stat && (stat->state == 'Z' || stat->state == 'X')) return false;
  if (!marker) return true;  // recorded without /proc: the pid is all we know
  const auto slash = marker->find('/');
  const auto boot = boot_id();
  if (slash != std::string::npos && boot && marker->substr(0, slash) != *boot) return false;
  if (!stat || !boot) return true;
  return *marker == *boot + "/" + stat->start_ticks;
}

}  // namespace regait::storage
