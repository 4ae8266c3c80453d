// The dashboard in a real browser (issue 15): Debian's chromium, headless, WebGL through
// SwiftShader, driven by playwright-core (web/package-lock.json) over CDP, against the
// real `regait daemon` on a free port. Each test owns its daemon(s) and its chromium as
// ChildGuards (tests/common/child_guard.hpp: killed with their process groups on every
// exit path, and with the test process if ctest kills it), and runs one check of
// tests/dashboard/dashboard_check.js, itself a guarded child with a deadline.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <fstream>
#include <regex>

#include "tests/web/api_test_util.hpp"

namespace {

using namespace api_test;

constexpr const char* kChromium = "/usr/bin/chromium";

// Headless chromium with its DevTools on a free loopback port, as a guarded child. WebGL
// in SwiftShader; the page composited on the CPU (--disable-gpu-compositing): composited
// through SwiftShader as well, a 1280 x 1000 page showed 5 to 8 pictures a second of the
// robot on the shared machine, on the CPU 29 (one per frame of the stream) at load
// average 5.6 and 11 to 17 at load average 6.5 to 8.6.
class Chromium {
 public:
  explicit Chromium(const fs::path& dir)
      : log_(dir / "chromium.log"),
        child_(test_support::Spawn{{kChromium, "--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader",
                                    "--use-angle=swiftshader", "--disable-gpu-compositing",
                                    "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                                    "--disable-backgrounding-occluded-windows", "--remote-debugging-address=127.0.0.1",
                                    "--remote-debugging-port=0", "--user-data-dir=" + (dir / "chromium").string(),
                                    "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                                    "--disable-dev-shm-usage", "--mute-audio", "about:blank"},
                                   {},
                                   test_support::Output::null(),
                                   test_support::Output::file(dir / "chromium.log")}) {}

  // "ws://127.0.0.1:N/devtools/browser/…", or "" if it did not come up in time.
  std::string endpoint() {
    std::string found;
    wait_for([&] {
      std::smatch m;
      const std::string text = read_file(log_);
      if (std::regex_search(text, m, std::regex("DevTools listening on (ws://\\S+)"))) found = m[1];
      return !found.empty() || !child_.running();
    }, 30s);
    return found;
  }
  std::string log() const { return read_file(log_); }

 private:
  fs::path log_;
  test_support::ChildGuard child_;
};

test_support::Spawn check_spawn(const std::string& check, const std::string& endpoint, int port,
                                const std::vector<std::string>& args) {
  test_support::Spawn s{{REGAIT_NODE, REGAIT_SOURCE_DIR "/tests/dashboard/dashboard_check.js", check, endpoint,
                         "http://127.0.0.1:" + std::to_string(port)},
                        {{"NODE_PATH", REGAIT_NODE_MODULES}},
                        test_support::Output::pipe(),
                        test_support::Output::pipe()};
  s.argv.insert(s.argv.end(), args.begin(), args.end());
  return s;
}

// The RESULT line's JSON; null (and the output in `why`) if the check failed.
json parse_result(const std::string& out, const std::string& err, std::string& why) {
  const auto at = out.rfind("RESULT ");
  if (at == std::string::npos) {
    why = "stdout:\n" + out + "\nstderr:\n" + err;
    return nullptr;
  }
  return json::parse(out.substr(at + 7, out.find('\n', at) - at - 7));
}

// Runs one check to its end, at most `timeout`.
json run_check(const std::string& check, const std::string& endpoint, int port, const std::vector<std::string>& args,
               std::chrono::seconds timeout, std::string& why) {
  const auto r = test_support::run(check_spawn(check, endpoint, port, args), timeout);
  return parse_result(r.out, r.err, why);
}

// A free loopback port (bound, then released for the daemon).
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t n = sizeof a;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) == 0)
    port = ntohs(a.sin_port);
  ::close(fd);
  return port;
}

// The daemon on the evolved walker it starts with (models/genomes/start.genome), with
// its own evaluation settings: a robot that walks.
json walking_config(const fs::path& dir, double time_scale) {
  json c = test_config(dir, time_scale);
  c.erase("genome");
  c.erase("evaluation");
  return c;
}

class Dashboard : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kChromium)) GTEST_SKIP() << kChromium << " is missing: packaging/install-deps.sh installs it";
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = scratch(std::string("dashboard-") + info->name());
  }
  void TearDown() override {
    if (!HasFailure() && !dir_.empty()) fs::remove_all(dir_);
  }
  fs::path dir_;
};

TEST_F(Dashboard, LoadsWithoutConsoleErrors) {
  Daemon daemon(dir_, walking_config(dir_, 1));
  const int port = daemon.wait_for_port();
  ASSERT_GT(port, 0) << daemon.log();
  // 5 s walked before the page opens: the history it starts its distance plot from
  ASSERT_TRUE(wait_for([&] { return get(port, "/api/status").as_json()["ticks"].get<int>() > 125 * 5; }, 60s));
  Chromium chromium(dir_);
  const std::string endpoint = chromium.endpoint();
  ASSERT_FALSE(endpoint.empty()) << chromium.log();
  std::string why;
  const json r = run_check("load", endpoint, port, {}, 120s, why);
  ASSERT_FALSE(r.is_null()) << why << "\n" << daemon.log();
  EXPECT_EQ(r["console_errors"], json::array()) << r.dump(1);
  // everything from the daemon: no CDN
  EXPECT_EQ(r["foreign_requests"], json::array()) << r.dump(1);
  EXPECT_EQ(r["title"], "regait");
  // the daemon walked 5 s before the page opened: its walked-distance plot starts from then
  // (a sample every 0.25 s)
  EXPECT_GE(r["history_points"].get<int>(), 10) << r.dump(1);
  // live at 25 frames a second or more (the issue's figure): the push channel publishes 30;
  // the page counts what it receives against the frames' publication stamps, over three
  // seconds (docs/api.md, "Push channel")
  EXPECT_GE(r["published_span_s"].get<double>(), 2.0) << r.dump(1);
  EXPECT_GE(r["fps"].get<double>(), 25.0) << r.dump(1);
  std::cout << "[dashboard] frames per second received: " << r["fps"] << " (" << r["fps_page_clock"]
            << " by the page's clock)\n";
}

TEST_F(Dashboard, CanvasShowsTheRobotWalking) {
  Daemon daemon(dir_, walking_config(dir_, 1));
  const int port = daemon.wait_for_port();
  ASSERT_GT(port, 0) << daemon.log();
  // walking: a few seconds of robot time first
  ASSERT_TRUE(wait_for([&] { return get(port, "/api/status").as_json()["ticks"].get<int>() > 125 * 3; }, 60s));
  Chromium chromium(dir_);
  const std::string endpoint = chromium.endpoint();
  ASSERT_FALSE(endpoint.empty()) << chromium.log();
  std::string why;
  const json r = run_check("canvas", endpoint, port, {}, 120s, why);
  ASSERT_FALSE(r.is_null()) << why << "\n" << daemon.log();
  const json& a = r["first"];
  const json& b = r["second"];
  ASSERT_TRUE(a.is_object() && b.is_object()) << r.dump(1);
  const double pixels = a["width"].get<double>() * a["height"].get<double>();
  // the robot, floor grid, path and target: not a blank canvas
  EXPECT_GT(a["differing"].get<double>(), pixels * 0.01) << r.dump(1);
  EXPECT_GT(b["differing"].get<double>(), pixels * 0.01) << r.dump(1);
  // two seconds or more later the picture has changed (the robot moved); it is drawn at
  // most once per frame of the stream (30 a second): in SwiftShader on the shared 2-core
  // machine 11 to 29 times a second, depending on the load (Chromium above), 4.4 and 0.8
  // with the suite and a sanitizer build beside it. The check waits for three more
  // pictures, so a view that stopped drawing, or drew once, fails; the rate is measured,
  // not asserted (docs/api.md)
  EXPECT_NE(a["sum"], b["sum"]) << r.dump(1);
  EXPECT_GE(b["rendered"].get<double>() - a["rendered"].get<double>(), 3.0) << r.dump(1);
  const double per_second = (b["rendered"].get<double>() - a["rendered"].get<double>()) / r["seconds"].get<double>();
  std::cout << "[dashboard] pictures drawn per second: " << per_second << "\n";
  EXPECT_NE(r["odometry_before"], r["odometry_after"]) << r.dump(1);
  EXPECT_EQ(r["console_errors"], json::array()) << r.dump(1);
}

TEST_F(Dashboard, FitnessPlotHasAPointPerStatsRow) {
  // a finished run in the archive: a short evolution
  std::ofstream(dir_ / "evolve.json")
      << R"({"evolution": {"population_size": 16}, "evaluation": {"ticks": 250}})";
  const auto evolve = test_support::run(
      {{REGAIT_BINARY, "evolve", "--config", (dir_ / "evolve.json").string(), "--seed", "3", "--tournaments", "60",
        "--threads", "1", "--out", (dir_ / "evo").string(), "--archive", (dir_ / "archive.db").string()}},
      120s);
  ASSERT_EQ(evolve.status, 0) << evolve.out << evolve.err;
  std::ifstream csv(dir_ / "evo" / "stats.csv");
  int rows = -1;  // the header
  for (std::string line; std::getline(csv, line);)
    if (!line.empty()) ++rows;
  ASSERT_GT(rows, 10);

  Daemon daemon(dir_, test_config(dir_, 1));
  const int port = daemon.wait_for_port();
  ASSERT_GT(port, 0) << daemon.log();
  const json stats = get(port, "/api/runs/1/stats").as_json();
  ASSERT_EQ(stats["run"]["status"], "finished") << stats.dump(1);
  ASSERT_EQ(static_cast<int>(stats["stats"].size()), rows);
  Chromium chromium(dir_);
  const std::string endpoint = chromium.endpoint();
  ASSERT_FALSE(endpoint.empty()) << chromium.log();
  std::string why;
  const json r = run_check("fitness", endpoint, port, {"1"}, 120s, why);
  ASSERT_FALSE(r.is_null()) << why << "\n" << daemon.log();
  EXPECT_EQ(r["points"].get<int>(), rows) << r.dump(1);
  EXPECT_EQ(r["console_errors"], json::array()) << r.dump(1);
}

TEST_F(Dashboard, InjectingAFaultShowsItsDiagnosis) {
  // 8x robot time: the knee swinger's locked knee is diagnosed within seconds
  Daemon daemon(dir_, test_config(dir_, 8));
  const int port = daemon.wait_for_port();
  ASSERT_GT(port, 0) << daemon.log();
  const std::string token = daemon.token();
  ASSERT_FALSE(token.empty()) << daemon.log();
  Chromium chromium(dir_);
  const std::string endpoint = chromium.endpoint();
  ASSERT_FALSE(endpoint.empty()) << chromium.log();
  std::vector<std::string> args = {token, "knee_l"};
  // REGAIT_DASHBOARD_SCREENSHOT=path.png: the page during the recovery (docs/dashboard.png)
  if (const char* shot = std::getenv("REGAIT_DASHBOARD_SCREENSHOT")) args.emplace_back(shot);
  std::string why;
  const json r = run_check("inject", endpoint, port, args, 240s, why);
  ASSERT_FALSE(r.is_null()) << why << "\n" << daemon.log();
  EXPECT_NE(r["injected_listed"].get<std::string>().find("knee_l:locked"), std::string::npos) << r.dump(1);
  EXPECT_NE(r["diagnosis"].get<std::string>().find("diagnosed knee_l:locked"), std::string::npos) << r.dump(1);
  EXPECT_TRUE(r["evidence"].get<bool>()) << r.dump(1);
  std::cout << "[dashboard] the diagnosis on the timeline " << r["diagnosis_after_s"] << " s after the injection\n";
  EXPECT_EQ(r["console_errors"], json::array()) << r.dump(1);
  // and the daemon agrees: an injected and a detected knee_l
  const json faults = get(port, "/api/faults").as_json();
  int injected = 0, detected = 0;
  for (const json& f : faults["faults"]) {
    if (f["target"] != "knee_l") continue;
    injected += f["source"] == "injected";
    detected += f["source"] == "detected";
  }
  EXPECT_EQ(injected, 1) << faults.dump(1);
  EXPECT_GE(detected, 1) << faults.dump(1);
}

TEST_F(Dashboard, RecoversAfterTheDaemonRestarts) {
  const int port = free_port();
  ASSERT_GT(port, 0);
  json config = walking_config(dir_, 1);
  config["api"]["port"] = port;
  std::optional<Daemon> daemon(std::in_place, dir_, config);
  ASSERT_EQ(daemon->wait_for_port(), port) << daemon->log();
  Chromium chromium(dir_);
  const std::string endpoint = chromium.endpoint();
  ASSERT_FALSE(endpoint.empty()) << chromium.log();
  test_support::ChildGuard check(check_spawn("restart", endpoint, port, {}));
  std::optional<std::string> line;
  while ((line = check.read_line(90s)) && *line != "LIVE") {
  }
  ASSERT_TRUE(line) << "the page did not go live\n" << check.out() << check.err();
  // the daemon goes away, and a new one comes on the same port
  EXPECT_EQ(daemon->stop(), 0) << daemon->log();
  std::ofstream(dir_ / "first-daemon.log") << daemon->log();
  daemon.reset();
  std::this_thread::sleep_for(2s);  // the page notices (EventSource retries every second)
  daemon.emplace(dir_, config);
  ASSERT_EQ(daemon->wait_for_port(), port) << daemon->log();
  const auto status = check.wait(120s);
  ASSERT_TRUE(status) << "the check did not end\n" << check.out() << check.err();
  std::string why;
  const json r = parse_result(check.out(), check.err(), why);
  ASSERT_FALSE(r.is_null()) << why;
  EXPECT_LT(r["reconnected_after_s"].get<double>(), 30.0) << r.dump(1);
  std::cout << "[dashboard] live again " << r["reconnected_after_s"] << " s after the link was lost\n";
  // (console errors are expected here: the browser reports the refused connections)
}

}  // namespace
