// packaging/regait.service under systemd's own checker: `systemd-analyze security
// --offline=yes` must rate its exposure 2.5 or less, and `systemd-analyze verify` must
// accept it. Skipped (with a message) only where systemd-analyze is missing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
// GCC 12 reports -Wmaybe-uninitialized inside <regex> when built with the sanitizers (a
// false positive in the library's own code).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <regex>
#pragma GCC diagnostic pop
#include <sstream>
#include <string>

#include "shell_util.hpp"

namespace {

namespace fs = std::filesystem;

using packaging_test::read;
using packaging_test::run;
using packaging_test::ShellResult;

bool have_systemd_analyze() { return run("command -v systemd-analyze").status == 0; }

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-packaging-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// "→ Overall exposure level for regait.service: 1.9 OK"
double exposure(const std::string& output) {
  const std::regex overall(R"(Overall exposure level for [^:]+: ([0-9]+\.[0-9]+))");
  std::smatch m;
  if (!std::regex_search(output, m, overall)) return -1;
  return std::stod(m[1]);
}

TEST(Unit, SecurityExposureIsAtMost2_5) {
  if (!have_systemd_analyze()) GTEST_SKIP() << "systemd-analyze is missing (Debian package systemd): not checked";
  for (const char* unit : {REGAIT_PACKAGED_UNIT, REGAIT_INSTALLED_UNIT}) {
    const ShellResult r = run(std::string("systemd-analyze security --offline=yes --no-pager ") + unit);
    const double score = exposure(r.output);
    ASSERT_GE(score, 0) << "no overall exposure in the output of systemd-analyze for " << unit << ":\n" << r.output;
    EXPECT_LE(score, 2.5) << unit << ":\n" << r.output;
    std::cerr << unit << ": exposure " << score << "\n";
  }
}

TEST(Unit, SaysWhatTheDaemonNeeds) {
  const std::string unit = read(REGAIT_PACKAGED_UNIT);
  for (const char* line :
       {"Type=notify\n", "NotifyAccess=main\n", "WatchdogSec=", "Restart=on-failure\n", "StateDirectory=regait\n",
        "ExecReload=/bin/kill -HUP $MAINPID\n", "CapabilityBoundingSet=CAP_SYS_NICE\n",
        "AmbientCapabilities=CAP_SYS_NICE\n", "RestrictRealtime=no\n", "DevicePolicy=closed\n",
        "ExecStart=/usr/local/bin/regait daemon --config /etc/regait/regait.json\n"})
    EXPECT_NE(unit.find(line), std::string::npos) << line;
  // the installed copy names where `make install` puts the binary
  const std::string installed = read(REGAIT_INSTALLED_UNIT);
  EXPECT_NE(installed.find(std::string("ExecStart=") + REGAIT_INSTALL_BINDIR + "/regait daemon --config "),
            std::string::npos)
      << installed;
}

// verify wants the ExecStart binary to exist: a copy of the installed unit runs the built one.
TEST(Unit, SystemdAnalyzeVerifyAcceptsIt) {
  if (!have_systemd_analyze()) GTEST_SKIP() << "systemd-analyze is missing (Debian package systemd): not checked";
  const fs::path dir = scratch("verify");
  std::string unit = read(REGAIT_INSTALLED_UNIT);
  const std::string exec = std::string(REGAIT_INSTALL_BINDIR) + "/regait daemon";
  const auto at = unit.find(exec);
  ASSERT_NE(at, std::string::npos);
  unit.replace(at, exec.size(), std::string(REGAIT_BINARY) + " daemon");
  std::ofstream(dir / "regait.service") << unit;
  const ShellResult r = run("systemd-analyze verify --man=no " + (dir / "regait.service").string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("regait.service"), std::string::npos) << "no complaint about the unit:\n" << r.output;
}

}  // namespace
