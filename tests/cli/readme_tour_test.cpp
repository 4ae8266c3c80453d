// README.md's "A 5-minute tour", run as written: its commands are taken from the README
// itself, so a tour that stops working (a hash no fresh archive holds, a renamed flag)
// fails here. They run in a scratch directory (`models` linked to the checkout's), with a
// fresh default archive ($XDG_DATA_HOME), and these rewrites, each of which must apply:
//
//   R=build/regait         -> the binary under test
//   --minutes 2            -> --minutes 0.05 (3 s instead of two minutes, each of 4 evolutions)
//   --run-for 60           -> --run-for 20 --api-port P (P a free port: tests run side by side
//   127.0.0.1:8080         -> 127.0.0.1:P                and beside a daemon on 8080)
//
// Each command must exit 0; the one in the background (the daemon) is waited for at the end.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_util.hpp"

namespace {

using namespace cli_test;
using namespace std::chrono_literals;

// The ```sh block under "## A 5-minute tour", its commands one per entry (a line ending
// in '\' joined with the next; blank and comment-only lines left out).
std::vector<std::string> tour_commands(const std::string& readme) {
  const auto section = readme.find("## A 5-minute tour");
  if (section == std::string::npos) return {};
  const auto begin = readme.find("```sh\n", section);
  const auto end = readme.find("\n```", begin + 1);
  if (begin == std::string::npos || end == std::string::npos) return {};
  std::istringstream lines(readme.substr(begin + 6, end - begin - 6));
  std::vector<std::string> commands;
  std::string pending;
  for (std::string line; std::getline(lines, line);) {
    if (!pending.empty()) line = pending + "\n" + line;
    pending.clear();
    if (!line.empty() && line.back() == '\\') {
      pending = line;
      continue;
    }
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    commands.push_back(line);
  }
  return commands;
}

// Replaces every `from` in `text`; how many.
int replace_all(std::string& text, const std::string& from, const std::string& to) {
  int n = 0;
  for (auto at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()), ++n)
    text.replace(at, from.size(), to);
  return n;
}

// A port nothing listens on now (bound and released: the daemon takes it a moment later).
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof a;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &length) == 0)
    port = ntohs(a.sin_port);
  ::close(fd);
  return port;
}

TEST(ReadmeTour, TheTourCommandsExtractedFromTheReadme) {
  const std::string readme = read(fs::path(REGAIT_SOURCE_DIR) / "README.md");
  const auto commands = tour_commands(readme);
  ASSERT_GE(commands.size(), 15u) << "no tour found in README.md";
  EXPECT_EQ(commands.front(), "R=build/regait");
  bool joined = false;
  for (const auto& c : commands) joined |= c.find("\\\n") != std::string::npos;
  EXPECT_TRUE(joined) << "the POST to /api/faults is one command over two lines";
}

TEST(ReadmeTour, EveryCommandRunsAsWritten) {
  const fs::path dir = scratch("readme-tour");
  fs::create_symlink(fs::path(REGAIT_SOURCE_DIR) / "models", dir / "models");
  const int port = free_port();
  ASSERT_NE(port, 0);
  std::vector<std::string> commands = tour_commands(read(fs::path(REGAIT_SOURCE_DIR) / "README.md"));
  ASSERT_FALSE(commands.empty());

  int rewritten_binary = 0, minutes = 0, run_for = 0, ports = 0;
  for (auto& c : commands) {
    rewritten_binary += replace_all(c, "R=build/regait", std::string("R=") + REGAIT_BINARY);
    minutes += replace_all(c, "--minutes 2 ", "--minutes 0.05 ");
    run_for += replace_all(c, "--run-for 60", "--run-for 20 --api-port " + std::to_string(port));
    ports += replace_all(c, "127.0.0.1:8080", "127.0.0.1:" + std::to_string(port));
    // what was not rewritten would run minutes, or on the port of someone's daemon
    EXPECT_FALSE(std::regex_search(c, std::regex("--minutes [1-9]"))) << c;
    EXPECT_EQ(c.find("8080"), std::string::npos) << c;
  }
  EXPECT_EQ(rewritten_binary, 1);
  EXPECT_EQ(minutes, 4) << "the tour's four two-minute evolutions";
  EXPECT_EQ(run_for, 1);
  EXPECT_GE(ports, 2);

  // One script: each command in braces (its comments stay comments), its exit status
  // checked; a command in the background is waited for at the end.
  std::ostringstream script;
  script << "tour_failed() { echo \"readme tour: command $1 exited $2\" >&2; exit 1; }\n";
  std::vector<int> background;
  for (std::size_t i = 0; i < commands.size(); ++i) {
    const std::string& c = commands[i];
    if (std::regex_search(c, std::regex("[^&]&\\s*$"))) {
      script << c << "\ntour_bg_" << i << "=$!\n";
      background.push_back(static_cast<int>(i));
      continue;
    }
    script << "{\n" << c << "\n} || tour_failed " << i << " $?\n";
  }
  for (const int i : background) script << "wait $tour_bg_" << i << " || tour_failed " << i << " $?\n";
  script << "echo 'readme tour: done'\n";
  std::ofstream(dir / "tour.sh") << script.str();

  const fs::path log = dir / "tour.log";
  test_support::ChildGuard tour({{"/bin/sh", (dir / "tour.sh").string()},
                                 {{"XDG_DATA_HOME", (dir / "xdg").string()}, {"HOME", (dir / "home").string()}},
                                 test_support::Output::file(log),
                                 test_support::Output::to_stdout(),
                                 dir});
  const auto status = tour.wait(240s);
  const std::string output = read(log);
  const std::string tail = output.substr(output.size() > 6000 ? output.size() - 6000 : 0);
  ASSERT_TRUE(status) << "the tour did not end within 240 s\n" << tail;
  std::string failed;
  std::smatch m;
  if (std::regex_search(output, m, std::regex("readme tour: command ([0-9]+) exited ([0-9]+)")))
    failed = commands[std::stoul(m[1])] + " (exit " + m[2].str() + ")";
  ASSERT_EQ(test_support::exit_code(*status), 0) << "failed: " << failed << "\n" << tail;
  EXPECT_NE(output.find("readme tour: done"), std::string::npos) << tail;

  // what the tour says it makes
  for (const char* file : {"runs/try/best.genome", "runs/try/stats.csv", "runs/try/summary.json",
                           "runs/try/trajectory.csv", "runs/knee/best.genome", "runs/paper/best.genome",
                           "runs/d/archive.db", "fit.csv", "xdg/regait/archive.db"})
    EXPECT_TRUE(fs::exists(dir / file)) << file;
  EXPECT_EQ(read(dir / "fit.csv").rfind("tournament,", 0), 0u) << read(dir / "fit.csv");
  EXPECT_NE(output.find("\"ticks\""), std::string::npos) << "/api/status answered\n" << tail;
  EXPECT_NE(output.find("event=fault.injected faults=knee_l:locked"), std::string::npos)
      << "the POST injected the fault\n" << tail;
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);  // runs, archives: kept only to look into a failure
}

}  // namespace
