// SIGHUP reload: ConfigReloader in process (what changed, what is applied, what needs a
// restart, refusal of a bad file), and the real `regait daemon` binary: a changed log
// level and recovery margin applied at run time, a bad file refused while the loop ticks on.
#include "daemon/reload.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "storage/archive.hpp"
#include "tests/daemon/daemon_process.hpp"
#include "tests/web/api_test_util.hpp"  // its HTTP client

namespace {

using namespace regait;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::vector<std::string> keys_of(const std::vector<daemon::ConfigChange>& changes) {
  std::vector<std::string> out;
  for (const auto& c : changes) out.push_back(c.key);
  return out;
}

struct Reloadable {
  explicit Reloadable(const std::string& name) : dir(daemon_test::scratch_dir(name)), path(dir / "config.json") {
    write(R"({"log_level": "info", "recovery": {"margin": 0.02}})");
  }
  void write(const std::string& text) const { std::ofstream(path) << text; }
  fs::path dir, path;
};

TEST(ConfigChanges, NamesTheDottedKeysThatDiffer) {
  daemon::DaemonConfig a, b;
  EXPECT_TRUE(daemon::config_changes(a, b).empty());
  b.recovery.margin = 0.5;
  b.loop.rate_hz = 100;
  b.detector.frozen_ticks = 70;
  const auto changes = daemon::config_changes(a, b);
  EXPECT_EQ(keys_of(changes), (std::vector<std::string>{"detector.frozen_ticks", "rate_hz", "recovery.margin"}));
  EXPECT_EQ(changes[2].before, "0.02");
  EXPECT_EQ(changes[2].after, "0.5");
}

TEST(ConfigReloader, AppliesReloadableKeysReportsTheRestAndCallsEveryListener) {
  Reloadable file("reloader");
  daemon::ConfigReloader reloader(file.path.string(), daemon::load_daemon_config(file.path.string()), nullptr);
  double margin = -1;
  int supervisor_calls = 0, token_calls = 0;
  reloader.add_listener({"supervisor", {"recovery.margin"}, [&](const daemon::DaemonConfig& c) {
                           margin = c.recovery.margin;
                           ++supervisor_calls;
                         }});
  reloader.add_listener({"token", {}, [&](const daemon::DaemonConfig&) { ++token_calls; }});

  // nothing changed: accepted, listeners still called (a token file may have changed)
  auto r = reloader.reload();
  EXPECT_TRUE(r.accepted) << r.error;
  EXPECT_TRUE(r.applied.empty());
  EXPECT_TRUE(r.restart.empty());
  EXPECT_EQ(token_calls, 1);

  file.write(R"({"log_level": "info", "rate_hz": 100, "recovery": {"margin": 0.5, "budget_minutes": 3}})");
  r = reloader.reload();
  ASSERT_TRUE(r.accepted) << r.error;
  EXPECT_EQ(keys_of(r.applied), std::vector<std::string>{"recovery.margin"});
  EXPECT_EQ(keys_of(r.restart), (std::vector<std::string>{"rate_hz", "recovery.budget_minutes"}))
      << "no listener declared budget_minutes here";
  EXPECT_EQ(margin, 0.5);
  EXPECT_EQ(supervisor_calls, 2);
  // in effect: the reloadable key taken, the others kept until a restart
  EXPECT_EQ(reloader.in_effect().recovery.margin, 0.5);
  EXPECT_EQ(reloader.in_effect().loop.rate_hz, 125);
  EXPECT_EQ(reloader.in_effect().recovery.budget_minutes, 10);
  // so a later reload of the same file still says a restart is needed for them
  r = reloader.reload();
  EXPECT_TRUE(r.applied.empty());
  EXPECT_EQ(keys_of(r.restart), (std::vector<std::string>{"rate_hz", "recovery.budget_minutes"}));

  // a bad file: refused with the field named, nothing applied, nothing called
  file.write(R"({"recovery": {"margin": -1}})");
  r = reloader.reload();
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.error.find("recovery.margin: expected a number in 0..1e+06, got -1"), std::string::npos) << r.error;
  EXPECT_EQ(reloader.in_effect().recovery.margin, 0.5);
  EXPECT_EQ(supervisor_calls, 3);
  file.write("{not json");
  r = reloader.reload();
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.error.find("invalid JSON"), std::string::npos) << r.error;
  fs::remove(file.path);
  r = reloader.reload();
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.error.find("cannot read"), std::string::npos) << r.error;
  EXPECT_EQ(token_calls, 3);
}

TEST(ConfigReloader, AListenerThatThrowsIsReportedAndTheOthersStillRun) {
  Reloadable file("reloader-throw");
  daemon::ConfigReloader reloader(file.path.string(), daemon::load_daemon_config(file.path.string()), nullptr);
  bool second = false;
  reloader.add_listener({"api", {}, [](const daemon::DaemonConfig&) { throw std::runtime_error("token file unreadable"); }});
  reloader.add_listener({"log", {"log_level"}, [&](const daemon::DaemonConfig&) { second = true; }});
  const auto r = reloader.reload();
  EXPECT_TRUE(r.accepted);
  EXPECT_TRUE(second);
  EXPECT_EQ(r.failed, std::vector<std::string>{"api: token file unreadable"});
}

TEST(ConfigReloader, PrepareIsAppliedToTheReloadedFileSoOverridesAreNoChange) {
  Reloadable file("reloader-prepare");
  const auto prepare = [](daemon::DaemonConfig& c) { c.loop.time_scale = 8; };  // a --time-scale 8
  daemon::DaemonConfig start = daemon::load_daemon_config(file.path.string());
  prepare(start);
  daemon::ConfigReloader reloader(file.path.string(), start, prepare);
  const auto r = reloader.reload();
  EXPECT_TRUE(r.restart.empty()) << r.restart.front().key;
  EXPECT_EQ(reloader.in_effect().loop.time_scale, 8);
}

// The binary: start, change the log level (info -> debug), the recovery margin and
// budget, and the rate; SIGHUP. The line says what was applied and what needs a restart;
// the next recovery (a locked knee injected through the API once the reload is done, so
// the order does not depend on the machine's speed) runs with the new margin; the debug
// level shows the evolution child's stderr. Then a bad file: refused, the loop ticks on.
TEST(DaemonBinary, SighupReloadsWhatItCanAndRefusesABadFile) {
  const fs::path dir = daemon_test::scratch_dir("reload-binary");
  const fs::path config = daemon_test::write_test_config(dir, R"(, "log_level": "info")");
  daemon_test::DaemonProcess daemon(dir / "daemon.log", {"--config", config.string()});
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("event=summary "); }, 60s)) << daemon.log();
  int port = 0;
  std::string token;
  {
    std::smatch m;
    const std::string log = daemon.log();
    ASSERT_TRUE(std::regex_search(log, m, std::regex("event=api\\.listening address=\\S+ port=([0-9]+)"))) << log;
    port = std::stoi(m[1]);
    ASSERT_TRUE(std::regex_search(log, m, std::regex("token_file=(\\S+)"))) << log;
    std::ifstream(m[1].str()) >> token;
  }

  daemon_test::write_test_config(dir, R"(, "log_level": "debug", "rate_hz": 100)");
  {  // margin and budget in the recovery section
    nlohmann::json j = nlohmann::json::parse(std::ifstream(config));
    j["recovery"]["margin"] = 0.5;
    j["recovery"]["budget_minutes"] = 0.25;
    std::ofstream(config) << j.dump();
  }
  daemon.signal(SIGHUP);
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("event=config.reloaded"); }, 20s)) << daemon.log();
  const std::string log = daemon.log();
  const std::string line = log.substr(log.find("event=config.reloaded"), log.find('\n', log.find("event=config.reloaded")) - log.find("event=config.reloaded"));
  EXPECT_NE(line.find("applied=\"log_level info -> debug, "), std::string::npos) << line;
  EXPECT_NE(line.find("recovery.margin 0.02 -> 0.5"), std::string::npos) << line;
  EXPECT_NE(line.find("recovery.budget_minutes 10.0 -> 0.25"), std::string::npos) << line;
  EXPECT_NE(line.find("restart_needed=\"rate_hz 125.0 -> 100.0\""), std::string::npos) << line;

  // the next recovery takes the reloaded settings; the debug level shows the child's stderr
  ASSERT_FALSE(daemon.log_has("recovery.start")) << daemon.log();
  const auto injected = api_test::request(port, api_test::http::verb::post, "/api/faults",
                                          R"({"joint": "knee_l", "kind": "locked"})", token);
  ASSERT_EQ(injected.status, 201) << injected.body;
  // diagnosed from frames: within robot seconds of the daemon's ticks, however loaded the machine
  ASSERT_TRUE(daemon.wait_for_log("event=diagnosis fault=knee_l:locked", 60)) << daemon.log();
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("recovery.child_started"); }, 60s)) << daemon.log();
  EXPECT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("event=recovery.child_stderr"); }, 60s))
      << "debug level in effect\n" << daemon.log();

  // a bad file: refused with the field named; the daemon keeps its configuration and ticks on
  std::ofstream(config) << R"({"recovery": {"margin": -1}})";
  const int summaries = daemon.count("event=summary ");
  daemon.signal(SIGHUP);
  ASSERT_TRUE(daemon_test::wait_until([&] { return daemon.log_has("event=config.reload_refused"); }, 20s)) << daemon.log();
  EXPECT_TRUE(daemon.log_has("recovery.margin: expected a number in 0..1e+06, got -1")) << daemon.log();
  EXPECT_TRUE(daemon_test::wait_until([&] { return daemon.count("event=summary ") >= summaries + 2; }, 60s))
      << "the loop ticks on after a refused reload\n" << daemon.log();
  EXPECT_FALSE(daemon.log_has("event=daemon.stopping")) << daemon.log();

  daemon.signal(SIGTERM);
  const auto status = daemon.wait(40s);  // the supervisor gives its child 8 s to stop
  ASSERT_TRUE(status) << daemon.log();
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << daemon.log();

  // the recovery run recorded the reloaded margin and budget
  storage::Archive::Options read_only;
  read_only.mode = storage::Archive::Mode::read_only;
  storage::Archive archive((dir / "archive.db").string(), read_only);
  bool recover_run = false;
  for (const auto& r : archive.runs()) {
    if (r.kind != storage::RunKind::recover) continue;
    recover_run = true;
    const auto c = nlohmann::json::parse(r.config_json);
    EXPECT_EQ(c.at("margin"), 0.5) << r.config_json;
    EXPECT_EQ(c.at("budget_minutes"), 0.25) << r.config_json;
  }
  EXPECT_TRUE(recover_run) << daemon.log();
}

}  // namespace
