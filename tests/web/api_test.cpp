// Every route of the REST API through the real binary on loopback: `regait daemon` as a
// child (SimHal at robot time, port 0, a temporary archive holding a small evolve run),
// requests from a Beast client; the refusals, and that after them the daemon still
// serves and its loop missed no tick; bad API configurations refused at start.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <cstdio>

#include "tests/web/api_test_util.hpp"
#include "tests/web/prometheus_format.hpp"

namespace {

using namespace api_test;

class Api : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("api"));
    // An archive with a run, its statistics and its genomes, from the real evolve command.
    std::ofstream(*dir_ / "small.json") << R"({"evolution": {"population_size": 16}, "evaluation": {"ticks": 250}})";
    const auto evolve = test_support::run({{REGAIT_BINARY, "evolve", "--quiet", "--config", (*dir_ / "small.json").string(),
                                            "--seed", "3", "--tournaments", "20", "--out", (*dir_ / "evolve").string(),
                                            "--archive", (*dir_ / "archive.db").string()}},
                                          120s);
    ASSERT_EQ(evolve.status, 0) << evolve.err;
    json config = test_config(*dir_, 1.0);
    config["api"]["body_limit_bytes"] = 1024;
    config["api"]["request_timeout_s"] = 1.0;
    // SCHED_FIFO where permitted, as on the robot: then no other load on this shared
    // machine can make the loop miss a tick, and a miss during the refusals is theirs.
    config["realtime"] = true;
    daemon_ = new Daemon(*dir_, config);
    port_ = daemon_->wait_for_port();
    ASSERT_NE(port_, 0) << daemon_->log();
    token_ = new std::string(daemon_->token());
    ASSERT_EQ(token_->size(), 64u);
    // the loop runs and the start genome is deployed
    ASSERT_TRUE(wait_for([] { return get(port_, "/api/status").as_json()["ticks"].get<int>() > 50; }, 60s))
        << daemon_->log();
  }
  static void TearDownTestSuite() {
    if (daemon_) {
      EXPECT_EQ(daemon_->stop(), 0) << daemon_->log();
    }
    delete daemon_;
    delete token_;
    delete dir_;
  }
  static Reply mutate(http::verb method, const std::string& target, const std::string& body = "") {
    return request(port_, method, target, body, *token_);
  }
  static Exposition metrics() {
    const Reply r = get(port_, "/metrics");
    EXPECT_EQ(r.status, 200);
    return parse_exposition(r.body);
  }

  static fs::path* dir_;
  static Daemon* daemon_;
  static int port_;
  static std::string* token_;
};

fs::path* Api::dir_ = nullptr;
Daemon* Api::daemon_ = nullptr;
int Api::port_ = 0;
std::string* Api::token_ = nullptr;

TEST_F(Api, StatusReportsTheLoopAndTheGenome) {
  const Reply r = get(port_, "/api/status");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  const json s = r.as_json();
  EXPECT_EQ(s["state"], "running");
  EXPECT_GT(s["uptime_s"].get<double>(), 0);
  EXPECT_GT(s["ticks"].get<int>(), 0);
  EXPECT_EQ(s["target_tick_rate_hz"], 125.0);
  EXPECT_TRUE(s["tick_rate_hz"].is_number());
  EXPECT_TRUE(s["deadline_misses"].is_number_unsigned());
  ASSERT_TRUE(s["genome"].is_object()) << s.dump();
  EXPECT_EQ(s["genome"]["hash"].get<std::string>().size(), 64u);
  EXPECT_TRUE(s["genome"]["fitness"].is_number());
  EXPECT_EQ(s["condition"], "");
  EXPECT_TRUE(s["active_faults"].is_array());
  EXPECT_TRUE(s["recovery"].is_null());
  // the daemon's own estimate of the distance walked, from the frames
  ASSERT_TRUE(s["odometry"].is_object()) << s.dump();
  for (const char* key : {"forward_m", "lateral_m", "heading_deg", "path_m"})
    EXPECT_TRUE(s["odometry"][key].is_number()) << key << ": " << s.dump();
  // it watches the frames: the robot stands on a foot, and after 10 s of robot time the
  // history has the progress of the last 10 s
  EXPECT_TRUE(wait_for([] {
    const json o = get(port_, "/api/status").as_json()["odometry"];
    return o["tracking"] == true && o["stance_foot"].get<int>() >= 0 && o["last_10s_m"].is_number();
  }, 30s)) << get(port_, "/api/status").body;
}

TEST_F(Api, FrameHasEveryJoint) {
  const Reply r = get(port_, "/api/frame");
  ASSERT_EQ(r.status, 200) << r.body;
  const json f = r.as_json();
  EXPECT_GT(f["sequence"].get<int>(), 0);
  ASSERT_EQ(f["joints"].size(), 12u);
  EXPECT_EQ(f["joints"][0]["name"], "hip_roll_l");
  EXPECT_GT(f["joints"][0]["temperature_c"].get<double>(), 0);
  EXPECT_TRUE(f["joints"][0]["position_units"].is_number());
  EXPECT_TRUE(f["imu"].is_object());
  // a later frame is a newer one
  ASSERT_TRUE(wait_for([&] { return get(port_, "/api/frame").as_json()["sequence"] > f["sequence"]; }, 10s));
}

TEST_F(Api, MetricsFollowThePrometheusTextFormat) {
  const Reply r = get(port_, "/metrics");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.headers.at("content-type"), "text/plain; version=0.0.4; charset=utf-8");
  const Exposition e = parse_exposition(r.body);
  for (const auto& p : e.problems) ADD_FAILURE() << p;
  EXPECT_GT(e.value("regait_ticks_total"), 0);
  EXPECT_GE(e.value("regait_deadline_misses_total"), 0);
  EXPECT_EQ(e.types.at("regait_tick_duration_seconds"), "histogram");
  EXPECT_EQ(e.value("regait_tick_duration_seconds_count"), e.value("regait_tick_duration_seconds_bucket{le=\"+Inf\"}"));
  EXPECT_GT(e.value("regait_tick_duration_seconds_count"), 0);
  EXPECT_GT(e.value("regait_servo_temperature_celsius{joint=\"knee_l\"}"), 0);
  int temperatures = 0;
  for (const auto& [series, value] : e.samples) temperatures += series.starts_with("regait_servo_temperature_celsius{");
  EXPECT_EQ(temperatures, 12);
  EXPECT_GE(e.value("regait_deployments_total"), 1);
  EXPECT_EQ(e.types.at("regait_odometry_forward_meters"), "gauge");
  for (const char* family : {"regait_faults_injected_total", "regait_faults_diagnosed_total", "regait_recoveries_total",
                             "regait_faults_active", "regait_odometry_path_meters", "regait_odometry_heading_radians"})
    EXPECT_TRUE(e.types.count(family)) << family;
}

TEST_F(Api, DashboardIsServedAtTheRoot) {
  const Reply r = get(port_, "/");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.headers.at("content-type"), "text/html; charset=utf-8");
  EXPECT_NE(r.body.find("/dashboard.js"), std::string::npos);
  EXPECT_NE(r.body.find("/dashboard.css"), std::string::npos);
  // the bundle: the page's modules with three.js and uPlot, compiled in
  const Reply js = get(port_, "/dashboard.js");
  ASSERT_EQ(js.status, 200);
  EXPECT_EQ(js.headers.at("content-type"), "text/javascript; charset=utf-8");
  EXPECT_GT(js.body.size(), 100000u);
  for (const char* uses : {"/api/stream", "/api/faults", "/api/model", "/api/deployments", "/api/controller"})
    EXPECT_NE(js.body.find(uses), std::string::npos) << uses;
  const Reply css = get(port_, "/dashboard.css");
  ASSERT_EQ(css.status, 200);
  EXPECT_EQ(css.headers.at("content-type"), "text/css; charset=utf-8");
  // revalidated by the build's tag
  const std::string tag = js.headers.at("etag");
  EXPECT_EQ(r.headers.at("etag"), tag);
  EXPECT_EQ(request(port_, http::verb::get, "/dashboard.js", "", "", {{"If-None-Match", tag}}).status, 304);
}

TEST_F(Api, ModelAndDeploymentsAreServed) {
  const json model = get(port_, "/api/model").as_json();
  EXPECT_EQ(model["name"], "elvina");
  EXPECT_EQ(model["joints"].size(), 12u);
  EXPECT_GT(model["bodies"].size(), 12u);
  EXPECT_EQ(model["hash"].get<std::string>().size(), 64u);
  EXPECT_TRUE(model["joints"][0]["servo"]["rad_per_unit"].is_number());
  // the start's deployment, with its genome's outcome on the intact body
  const json d = get(port_, "/api/deployments?limit=5").as_json();
  ASSERT_FALSE(d["deployments"].empty()) << d.dump(1);
  const json& last = d["deployments"].back();
  EXPECT_EQ(last["faults"], "") << last.dump(1);
  EXPECT_TRUE(last["outcome"]["distance_m"].is_number()) << last.dump(1);
  EXPECT_EQ(get(port_, "/api/deployments?limit=0").status, 400);
}

// The walked distance over time from the odometry's history: what the page's plot starts
// from. The daemon has walked since the suite began, at time scale 1.
TEST_F(Api, TheWalkedDistanceHistoryIsServed) {
  const json h = get(port_, "/api/odometry?seconds=60").as_json();
  ASSERT_EQ(h["columns"], json({"t", "robot_s", "forward_m"})) << h.dump(1);
  const json& samples = h["samples"];
  ASSERT_GE(samples.size(), 2u) << h.dump(1);
  EXPECT_LE(samples.size(), 60 / h["every_s"].get<double>() + 2);
  const double now = h["t"], robot_now = h["robot_s"];
  double previous_t = 0, previous_robot_s = -1;
  for (const json& s : samples) {
    const double t = s[0], robot_s = s[1];
    EXPECT_TRUE(s[2].is_number());
    EXPECT_GT(robot_s, previous_robot_s) << "oldest first";
    EXPECT_GE(robot_s, robot_now - 60.001);
    EXPECT_LE(robot_s, robot_now);
    EXPECT_NEAR(now - t, robot_now - robot_s, 1e-6) << "wall time at time scale 1";
    EXPECT_GE(t, previous_t);
    previous_t = t;
    previous_robot_s = robot_s;
  }
  EXPECT_NEAR(samples.back()[1].get<double>(), robot_now, 0.2) << "up to the newest sample";
  EXPECT_LE(get(port_, "/api/odometry?seconds=2").as_json()["samples"].size(), 10u);
  for (const char* bad : {"/api/odometry?seconds=0", "/api/odometry?seconds=401", "/api/odometry?seconds=x"}) {
    const Reply r = get(port_, bad);
    EXPECT_EQ(r.status, 400) << bad;
    EXPECT_NE(r.body.find("seconds"), std::string::npos) << r.body;
  }
}

// A raw client of the push channel: connects, sends its request, then reads what comes
// for `seconds` (a deadline on every read).
struct StreamRead {
  std::string text;
  bool closed = false;  // the server closed the connection
};
StreamRead read_stream(int port, double seconds, const std::string& request_text = "") {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  socket.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)});
  const timeval step{0, 200000};
  ::setsockopt(socket.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &step, sizeof step);
  boost::asio::write(socket, boost::asio::buffer(request_text.empty()
                                                     ? std::string("GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                                                     : request_text));
  StreamRead r;
  const auto end = Clock::now() + std::chrono::milliseconds(static_cast<int>(seconds * 1000));
  char buffer[4096];
  while (Clock::now() < end) {
    const ssize_t n = ::recv(socket.native_handle(), buffer, sizeof buffer, 0);
    if (n > 0) r.text.append(buffer, static_cast<std::size_t>(n));
    if (n == 0) {
      r.closed = true;
      break;
    }
  }
  return r;
}

int occurrences(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST_F(Api, StreamPushesFramesAsServerSentEvents) {
  const StreamRead r = read_stream(port_, 2.0);
  ASSERT_EQ(r.text.rfind("HTTP/1.1 200 OK\r\n", 0), 0u) << r.text.substr(0, 300);
  EXPECT_NE(r.text.find("Content-Type: text/event-stream\r\n"), std::string::npos);
  EXPECT_NE(r.text.find("\r\n\r\nretry: 1000\n\n"), std::string::npos);
  // 30 a second: at least 40 in two seconds, even on a loaded machine
  const int frames = occurrences(r.text, "event: frame\ndata: ");
  EXPECT_GE(frames, 40) << r.text.substr(0, 600);
  const auto at = r.text.find("event: frame\ndata: ");
  ASSERT_NE(at, std::string::npos);
  const auto start = at + std::string("event: frame\ndata: ").size();
  const json frame = json::parse(r.text.substr(start, r.text.find("\n\n", start) - start));
  EXPECT_EQ(frame["units"].size(), 12u);
  EXPECT_EQ(frame["temperature_c"].size(), 12u);
  EXPECT_EQ(frame["imu_rad"].size(), 3u);
  EXPECT_TRUE(frame["odometry"]["forward_m"].is_number()) << frame.dump(1);
  EXPECT_EQ(frame["state"], "running");
  EXPECT_TRUE(frame["events"].is_number());
  // read-only: only GET
  EXPECT_EQ(mutate(http::verb::post, "/api/stream", "{}").status, 405);
  const Exposition e = metrics();
  EXPECT_GE(e.value("regait_stream_frames_sent_total"), 40);
  EXPECT_GE(e.value("regait_stream_clients_accepted_total"), 1);
}

TEST_F(Api, StreamRefusesClientsBeyondItsLimit) {
  // api.stream_max_clients is 8 by default: eight connected readers, then a ninth
  boost::asio::io_context io;
  std::vector<boost::asio::ip::tcp::socket> readers;
  for (int i = 0; i < 8; ++i) {
    readers.emplace_back(io);
    readers.back().connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port_)});
    boost::asio::write(readers.back(), boost::asio::buffer(std::string("GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n")));
  }
  ASSERT_TRUE(wait_for([] { return metrics().value("regait_stream_clients") >= 8; }, 10s));
  const StreamRead ninth = read_stream(port_, 5.0);
  EXPECT_EQ(ninth.text.rfind("HTTP/1.1 503 Service Unavailable\r\n", 0), 0u) << ninth.text.substr(0, 300);
  EXPECT_NE(ninth.text.find("\"too_many_clients\""), std::string::npos) << ninth.text;
  EXPECT_TRUE(ninth.closed);
  EXPECT_GE(metrics().value("regait_stream_clients_refused_total"), 1);
  // the eight read nothing; nobody waits for them, and the API answers as before
  EXPECT_EQ(get(port_, "/api/status").status, 200);
  readers.clear();
  EXPECT_TRUE(wait_for([] { return metrics().value("regait_stream_clients") == 0; }, 10s));
  // a place is free again
  const StreamRead again = read_stream(port_, 0.5);
  EXPECT_EQ(again.text.rfind("HTTP/1.1 200 OK\r\n", 0), 0u) << again.text.substr(0, 300);
}

TEST_F(Api, ControllerIsReadAndDeployedByHand) {
  const json before = get(port_, "/api/controller").as_json();
  const std::string running = before["genome"];
  EXPECT_NE(before["text"].get<std::string>().find(','), std::string::npos);
  // another archived genome (the start picked the intact body's best), by an 8-character prefix
  std::string best;
  for (const json& g : get(port_, "/api/genomes?limit=50").field("genomes"))
    if (g["hash"] != running && best.empty()) best = g["hash"];
  ASSERT_FALSE(best.empty());
  const Reply put = mutate(http::verb::put, "/api/controller", json{{"genome", best.substr(0, 8)}}.dump());
  ASSERT_EQ(put.status, 200) << put.body;
  EXPECT_EQ(put.as_json()["genome"], best);
  EXPECT_TRUE(put.as_json()["outcome"]["distance_m"].is_number());
  ASSERT_TRUE(wait_for([&] { return get(port_, "/api/controller").as_json()["genome"] == best; }, 10s));
  EXPECT_EQ(get(port_, "/api/status").as_json()["genome"]["hash"], best);
  EXPECT_EQ(get(port_, "/api/controller").as_json()["deployment"]["reason"], "by hand (api)");
  EXPECT_GE(metrics().value("regait_manual_deployments_total"), 1);
  // unknown and malformed ids
  EXPECT_EQ(mutate(http::verb::put, "/api/controller", R"({"genome": "0123456789abcdef"})").status, 404);
  EXPECT_EQ(mutate(http::verb::put, "/api/controller", R"({"genome": 5})").status, 400);
  EXPECT_EQ(mutate(http::verb::put, "/api/controller", json{{"genome", running}}.dump()).status, 200);
}

TEST_F(Api, FaultsAreInjectedListedAndCleared) {
  const Reply posted = mutate(http::verb::post, "/api/faults", R"({"joint": "hip_roll_r", "kind": "weak", "params": [0.5]})");
  ASSERT_EQ(posted.status, 201) << posted.body;
  const std::int64_t id = posted.as_json()["id"];
  EXPECT_EQ(posted.as_json()["fault"], "hip_roll_r:weak@0.5");
  const json listed = get(port_, "/api/faults").as_json();
  EXPECT_EQ(listed["injected"], "hip_roll_r:weak@0.5");
  bool found = false;
  for (const json& f : listed["faults"])
    if (f["id"] == id) {
      found = true;
      EXPECT_EQ(f["target"], "hip_roll_r");
      EXPECT_EQ(f["kind"], "weak");
      EXPECT_EQ(f["source"], "injected");
      EXPECT_EQ(f["params"], json::array({0.5}));
      EXPECT_TRUE(f["active"].get<bool>());
    }
  EXPECT_TRUE(found) << listed.dump();
  bool in_status = false;
  for (const json& f : get(port_, "/api/status").field("active_faults")) in_status |= f["target"] == "hip_roll_r";
  EXPECT_TRUE(in_status);
  EXPECT_EQ(metrics().value("regait_faults_active{source=\"injected\"}"), 1);

  // refused: a contradiction with what is injected, a bad kind, an unknown joint
  EXPECT_EQ(mutate(http::verb::post, "/api/faults", R"({"joint": "hip_roll_r", "kind": "limp"})").status, 409);
  const Reply bad_kind = mutate(http::verb::post, "/api/faults", R"({"joint": "hip_roll_r", "kind": "melted"})");
  EXPECT_EQ(bad_kind.status, 400);
  EXPECT_NE(bad_kind.as_json()["message"].get<std::string>().find("melted"), std::string::npos);
  EXPECT_EQ(mutate(http::verb::post, "/api/faults", R"({"joint": "elbow_x", "kind": "limp"})").status, 400);

  const Reply cleared = mutate(http::verb::delete_, "/api/faults/" + std::to_string(id));
  ASSERT_EQ(cleared.status, 200) << cleared.body;
  EXPECT_EQ(cleared.as_json()["injected"], "");
  for (const json& f : get(port_, "/api/faults").field("faults"))
    if (f["id"] == id) {
      EXPECT_FALSE(f["active"].get<bool>()) << f.dump();
    }
  const Reply again = mutate(http::verb::delete_, "/api/faults/" + std::to_string(id));
  EXPECT_EQ(again.status, 409);
  EXPECT_EQ(again.as_json()["error"], "already_cleared");
  EXPECT_EQ(mutate(http::verb::delete_, "/api/faults/999999").status, 404);
  EXPECT_EQ(mutate(http::verb::delete_, "/api/faults/abc").status, 400);
}

TEST_F(Api, GenomesAreQueriedAndRead) {
  const json intact = get(port_, "/api/genomes?faults=&limit=3").as_json();
  EXPECT_EQ(intact["faults"], "");
  ASSERT_FALSE(intact["genomes"].empty()) << intact.dump();
  EXPECT_LE(intact["genomes"].size(), 3u);
  const json first = intact["genomes"][0];
  EXPECT_EQ(first["hash"].get<std::string>().size(), 64u);
  EXPECT_TRUE(first["evaluation"]["fitness"].is_number());
  EXPECT_EQ(first["evaluation"]["faults"], "");
  // ranked by fitness, best first
  for (std::size_t i = 1; i < intact["genomes"].size(); ++i)
    EXPECT_GE(intact["genomes"][i - 1]["evaluation"]["fitness"].get<double>(),
              intact["genomes"][i]["evaluation"]["fitness"].get<double>());

  const json unknown = get(port_, "/api/genomes?faults=knee_l%3Alocked%40100").as_json();
  EXPECT_EQ(unknown["faults"], "knee_l:locked@100");
  EXPECT_TRUE(unknown["genomes"].empty());
  const Reply bad = get(port_, "/api/genomes?faults=knee_l:broken");
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(bad.as_json()["message"].get<std::string>().find("knee_l:broken"), std::string::npos) << bad.body;
  EXPECT_EQ(get(port_, "/api/genomes?limit=0").status, 400);

  // one genome: its evaluations and lineage (an evolved one has parents)
  std::string child;
  for (const json& g : get(port_, "/api/genomes?limit=50").field("genomes"))
    if (g["parent1"].is_string()) child = g["hash"];
  ASSERT_FALSE(child.empty());
  const Reply detail = get(port_, "/api/genomes/" + child);
  ASSERT_EQ(detail.status, 200) << detail.body;
  const json d = detail.as_json();
  EXPECT_EQ(d["genome"]["hash"], child);
  EXPECT_FALSE(d["evaluations"].empty());
  EXPECT_FALSE(d["lineage"]["ancestors"].empty());
  EXPECT_EQ(d["lineage"]["ancestors"][0]["depth"], 1);
  EXPECT_NE(d["genome"]["listing"].get<std::string>().find("Reg"), std::string::npos);
  EXPECT_EQ(get(port_, "/api/genomes/" + child.substr(0, 10)).as_json()["genome"]["hash"], child);

  const Reply missing = get(port_, "/api/genomes/0123456789abcdef");
  EXPECT_EQ(missing.status, 404);
  EXPECT_EQ(missing.as_json()["error"], "not_found");
}

TEST_F(Api, RunsAndTheirStatistics) {
  const json runs = get(port_, "/api/runs").as_json()["runs"];
  std::int64_t evolve = 0;
  for (const json& r : runs)
    if (r["kind"] == "evolve") evolve = r["id"];
  ASSERT_NE(evolve, 0) << runs.dump();
  const Reply stats = get(port_, "/api/runs/" + std::to_string(evolve) + "/stats");
  ASSERT_EQ(stats.status, 200) << stats.body;
  const json s = stats.as_json();
  EXPECT_EQ(s["run"]["id"], evolve);
  EXPECT_EQ(s["run"]["status"], "finished");
  ASSERT_EQ(s["stats"].size(), 20u);
  EXPECT_EQ(s["stats"][0]["tournament"], 0);
  EXPECT_TRUE(s["stats"][19]["best_fitness"].is_number());
  EXPECT_EQ(get(port_, "/api/runs/999999/stats").status, 404);
  EXPECT_EQ(get(port_, "/api/runs?limit=1").as_json()["runs"].size(), 1u);
}

// A client that sends half a request and waits: the server cuts it when the request
// timeout (1 s here) runs out. Returns true if the server closed the connection.
bool slow_client_is_cut(int port) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  socket.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)});
  const timeval give_up{30, 0};  // the test's own bound, far beyond the server's timeout
  ::setsockopt(socket.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &give_up, sizeof give_up);
  const std::string partial = "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  boost::asio::write(socket, boost::asio::buffer(partial));
  char byte = 0;
  const ssize_t n = ::recv(socket.native_handle(), &byte, 1, 0);
  return n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
}

TEST_F(Api, RefusalsAndAfterThemTheDaemonStillServesWithoutMissedTicks) {
  const double misses_before = metrics().value("regait_deadline_misses_total");
  const double ticks_before = metrics().value("regait_ticks_total");

  // 401: no token, a wrong one; nothing is injected
  const std::string fault = R"({"joint": "knee_r", "kind": "limp"})";
  const Reply none = request(port_, http::verb::post, "/api/faults", fault);
  EXPECT_EQ(none.status, 401);
  EXPECT_EQ(none.as_json()["error"], "unauthorized");
  EXPECT_EQ(none.headers.count("www-authenticate"), 1u);
  EXPECT_EQ(request(port_, http::verb::post, "/api/faults", fault, "not-the-token").status, 401);
  EXPECT_EQ(request(port_, http::verb::delete_, "/api/faults/1").status, 401);
  EXPECT_EQ(request(port_, http::verb::put, "/api/controller", R"({"genome": "x"})", std::string(64, '0')).status, 401);
  EXPECT_EQ(get(port_, "/api/faults").as_json()["injected"], "");

  // 413: a body over the limit (1024 bytes here)
  const Reply big = mutate(http::verb::post, "/api/faults", std::string(4096, ' '));
  EXPECT_EQ(big.status, 413);
  EXPECT_EQ(big.as_json()["error"], "payload_too_large");
  // 431: a header over its limit
  EXPECT_EQ(request(port_, http::verb::get, "/api/status", "", "", {{"X-Padding", std::string(16000, 'x')}}).status, 431);

  // 400: malformed JSON, named
  const Reply malformed = mutate(http::verb::post, "/api/faults", R"({"joint": "knee_r", "kind": })");
  EXPECT_EQ(malformed.status, 400);
  EXPECT_EQ(malformed.as_json()["error"], "malformed_json");
  EXPECT_NE(malformed.as_json()["message"].get<std::string>().find("parse error at line 1, column 29"), std::string::npos)
      << malformed.body;
  const Reply unknown_key = mutate(http::verb::post, "/api/faults", R"({"joint": "knee_r", "kind": "limp", "colour": 1})");
  EXPECT_EQ(unknown_key.status, 400);
  EXPECT_NE(unknown_key.as_json()["message"].get<std::string>().find("colour"), std::string::npos);
  EXPECT_EQ(mutate(http::verb::put, "/api/controller", "").status, 400);

  // 404: unknown routes
  const Reply no_route = get(port_, "/api/nothing");
  EXPECT_EQ(no_route.status, 404);
  EXPECT_EQ(no_route.as_json()["error"], "not_found");
  EXPECT_EQ(get(port_, "/api/runs/1/stats/more").status, 404);
  EXPECT_EQ(get(port_, "/../etc/passwd").status, 404);
  // bytes that are not UTF-8, quoted back in the message (one such GET terminated the
  // daemon: fuzz/router_fuzz.cpp, tests/web/router_test.cpp)
  const Reply not_utf8 = get(port_, "/api/runs/%ff/stats");
  EXPECT_EQ(not_utf8.status, 400);
  EXPECT_EQ(not_utf8.as_json()["error"], "bad_request");
  EXPECT_EQ(get(port_, "/\xe7" "api/status").status, 404);

  // 405: wrong methods, with Allow
  const Reply wrong = mutate(http::verb::delete_, "/api/status");
  EXPECT_EQ(wrong.status, 405);
  EXPECT_EQ(wrong.headers.at("allow"), "GET");
  EXPECT_EQ(wrong.as_json()["error"], "method_not_allowed");
  EXPECT_EQ(request(port_, http::verb::post, "/api/controller").headers.at("allow"), "GET, PUT");
  EXPECT_EQ(request(port_, http::verb::get, "/api/faults/1").headers.at("allow"), "DELETE");

  // a slow client is cut by the request timeout
  EXPECT_TRUE(slow_client_is_cut(port_));

  // the daemon still serves; its loop went on and missed no tick because of all this
  const Reply status = get(port_, "/api/status");
  ASSERT_EQ(status.status, 200);
  EXPECT_EQ(status.as_json()["state"], "running");
  const Exposition after = metrics();
  EXPECT_GT(after.value("regait_ticks_total"), ticks_before);
  if (after.value("regait_realtime") == 1) {
    // a refusal that held the loop up would miss a tick per request, dozens; a shared
    // 2-core machine under a parallel suite misses one now and then on its own
    EXPECT_LE(after.value("regait_deadline_misses_total") - misses_before, 3)
        << "deadline misses during the refusals";
  } else {
    // Without SCHED_FIFO (no CAP_SYS_NICE or rtprio limit) the machine's other load
    // decides misses too; they are reported, not judged.
    std::cerr << "note: the loop is not real-time here; deadline misses during the refusals: "
              << after.value("regait_deadline_misses_total") - misses_before << "\n";
  }
  EXPECT_GE(after.value("regait_api_responses_total{code=\"401\"}"), 4);
  EXPECT_GE(after.value("regait_api_responses_total{code=\"413\"}"), 1);
}

// --- configuration -------------------------------------------------------------------

// Runs the daemon with `api` as its api section; returns (exit status, log).
std::pair<int, std::string> refused(const std::string& name, const json& api) {
  const fs::path dir = scratch("config-" + name);
  json config = test_config(dir, 1.0);
  config["api"] = api;
  Daemon daemon(dir, config, {"--run-for", "20"});
  const int status = daemon.wait_exit(60s);
  return {status, daemon.log()};
}

TEST(ApiConfig, EachKindOfBadValueIsRefusedWithItsFieldNamed) {
  const std::vector<std::pair<json, std::string>> cases = {
      {{{"port", 70000}}, "daemon config: api.port: expected an integer in 0..65535, got 70000"},
      {{{"port", "80"}}, "api.port: expected an integer, got \"80\""},
      {{{"bind_address", "localhost"}}, "api.bind_address: expected a numeric IPv4 or IPv6 address, got \"localhost\""},
      {{{"body_limit_bytes", 0}}, "api.body_limit_bytes: expected an integer in 1.."},
      {{{"request_timeout_s", -1}}, "api.request_timeout_s: expected a number in"},
      {{{"threads", 0}}, "api.threads: expected an integer in 1..64"},
      {{{"enabled", "yes"}}, "api.enabled: expected true or false"},
      {{{"tls", true}}, "api.tls: unknown key"},
      {{{"token_file", "/nonexistent/regait/api.token"}}, "/nonexistent/regait/api.token: cannot read the API token file"},
  };
  int i = 0;
  for (const auto& [api, message] : cases) {
    const auto [status, log] = refused("bad" + std::to_string(i++), api);
    EXPECT_EQ(status, 2) << api.dump() << "\n" << log;
    EXPECT_NE(log.find(message), std::string::npos) << api.dump() << "\n" << log;
  }
}

TEST(ApiConfig, ATooShortTokenAndABusyPortAreRefused) {
  const fs::path dir = scratch("config-token");
  std::ofstream(dir / "short.token") << "abc\n";
  auto [status, log] = refused("short", {{"token_file", (dir / "short.token").string()}});
  EXPECT_EQ(status, 2);
  EXPECT_NE(log.find("the API token must be at least 16 characters"), std::string::npos) << log;

  const fs::path busy_dir = scratch("config-busy");
  Daemon first(busy_dir, test_config(busy_dir, 1.0));
  const int port = first.wait_for_port();
  ASSERT_NE(port, 0) << first.log();
  std::tie(status, log) = refused("busy", {{"port", port}});
  EXPECT_EQ(status, 2);
  EXPECT_NE(log.find("api: cannot listen on 127.0.0.1:" + std::to_string(port)), std::string::npos) << log;
}

TEST(ApiConfig, DefaultTokenIsGeneratedNextToTheArchiveWithMode0600) {
  const fs::path dir = scratch("token");
  Daemon daemon(dir, test_config(dir, 1.0));
  ASSERT_NE(daemon.wait_for_port(), 0) << daemon.log();
  const fs::path token = dir / "api.token";
  ASSERT_TRUE(fs::exists(token)) << daemon.log();
  struct stat st {};
  ASSERT_EQ(::stat(token.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(daemon.token().size(), 64u);
  EXPECT_EQ(daemon.token().find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_EQ(daemon.log().find(daemon.token()), std::string::npos) << "the token itself is never logged";
  EXPECT_NE(daemon.log().find("token_file=" + token.string()), std::string::npos);
  EXPECT_EQ(daemon.stop(), 0);
  // the next start keeps it
  const std::string first = read_file(token);
  Daemon again(dir, test_config(dir, 1.0));
  ASSERT_NE(again.wait_for_port(), 0);
  EXPECT_EQ(read_file(token), first);
}

TEST(ApiConfig, DisabledMeansNoListener) {
  const fs::path dir = scratch("disabled");
  json config = test_config(dir, 1.0);
  config["api"] = {{"enabled", false}};
  Daemon daemon(dir, config, {"--run-for", "2"});
  EXPECT_EQ(daemon.wait_exit(60s), 0) << daemon.log();
  EXPECT_EQ(daemon.log().find("api.listening"), std::string::npos);
}

}  // namespace
