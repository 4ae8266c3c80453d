// The REST API tests' tools: a `regait daemon` child with its API on a free port, and a
// small HTTP client (Boost.Beast) on loopback, each request within a timeout.
#pragma once

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

// GCC 12 under the sanitizers also warns of maybe-uninitialized boost::optional state
// inside Beast's parser (a false positive in the library's code).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http.hpp>
#pragma GCC diagnostic pop
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
// GCC 12 warns of maybe-uninitialized state inside libstdc++'s <regex> under the
// sanitizers (a false positive in the library's own code).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <regex>
#pragma GCC diagnostic pop
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/common/child_guard.hpp"

namespace api_test {

namespace fs = std::filesystem;
namespace http = boost::beast::http;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

inline fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-web-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

inline std::string read_file(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// every wait with a deadline (tests/common/deadline.hpp)
template <typename F>
bool wait_for(F&& condition, std::chrono::milliseconds timeout) {
  return test_support::wait_until(std::forward<F>(condition), timeout, 50ms);
}

// Knee_l swings 16 units to and fro every transition (tests/daemon/recovery_test.cpp):
// a genome whose locked knee the detector can see.
inline const char* kKneeSwinger = "10, 10, 4, 22,\n22, 2, 2, 14,\n";

struct Reply {
  int status = 0;
  std::map<std::string, std::string> headers;  // field names in lower case
  std::string body;
  json as_json() const { return json::parse(body); }
  // A copy of one member: safe as a range-for's range (as_json()["x"] would refer into a
  // temporary that dies before the loop body runs).
  json field(const std::string& key) const { return as_json().at(key); }
};

// One request on a fresh connection, all of it (connect, write, read) within `timeout`:
// a daemon that stops answering fails the test rather than blocking it. Throws
// boost::system::system_error on an error or the timeout.
inline Reply request(int port, http::verb method, const std::string& target, const std::string& body = "",
                     const std::string& token = "", const std::map<std::string, std::string>& headers = {},
                     std::chrono::seconds timeout = 30s) {
  boost::asio::io_context io;
  boost::beast::tcp_stream stream(io);
  http::request<http::string_body> req{method, target, 11};
  req.set(http::field::host, "127.0.0.1");
  if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
  for (const auto& [k, v] : headers) req.set(k, v);
  if (!body.empty()) {
    req.set(http::field::content_type, "application/json");
    req.body() = body;
  }
  req.prepare_payload();
  boost::beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(64 << 20);
  boost::system::error_code failure;
  // the stream's timer covers the whole exchange (Beast's timeouts work on asynchronous
  // operations only)
  stream.expires_after(timeout);
  stream.async_connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)},
                       [&](boost::system::error_code ec) {
                         if (ec) {
                           failure = ec;
                           return;
                         }
                         http::async_write(stream, req, [&](boost::system::error_code ec, std::size_t) {
                           if (ec) {
                             failure = ec;
                             return;
                           }
                           http::async_read(stream, buffer, parser,
                                            [&](boost::system::error_code ec, std::size_t) { failure = ec; });
                         });
                       });
  io.run();
  if (failure) throw boost::system::system_error(failure, "request " + target);
  Reply r;
  r.status = parser.get().result_int();
  for (const auto& field : parser.get()) {
    std::string name(field.name_string());
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    r.headers[name] = std::string(field.value());
  }
  r.body = parser.get().body();
  boost::system::error_code ignored;
  stream.socket().shutdown(boost::asio::ip::tcp::socket::shutdown_both, ignored);
  return r;
}

inline Reply get(int port, const std::string& target) { return request(port, http::verb::get, target); }

// A `regait daemon` child, owned by a ChildGuard (tests/common/child_guard.hpp): its
// stderr in a log file, its API port read from the api.listening line. SIGTERM on
// destruction, then SIGKILL to its process group; a --run-for backstop unless given one.
class Daemon {
 public:
  static constexpr int kRunForBackstopS = 200;

  // `in_child` runs in the child before exec (e.g. to lower a resource limit).
  Daemon(const fs::path& dir, const json& config, const std::vector<std::string>& extra_args = {},
         const std::function<void()>& in_child = {})
      : dir_(dir), config_path_(dir / "daemon.json"), log_path_(dir / "daemon.log") {
    std::ofstream(config_path_) << config.dump(2);
    test_support::Spawn spawn{{REGAIT_BINARY, "daemon", "--config", config_path_.string()},
                              {},
                              test_support::Output::null(),
                              test_support::Output::file(log_path_)};
    spawn.before_exec = in_child;
    spawn.argv.insert(spawn.argv.end(), extra_args.begin(), extra_args.end());
    if (std::find(extra_args.begin(), extra_args.end(), "--run-for") == extra_args.end())
      spawn.argv.insert(spawn.argv.end(), {"--run-for", std::to_string(kRunForBackstopS)});
    child_.emplace(spawn);
  }
  ~Daemon() { stop(); }
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  std::string log() const { return read_file(log_path_); }
  const fs::path& dir() const { return dir_; }

  // The port from "event=api.listening address=127.0.0.1 port=N"; 0 if the daemon
  // exited or did not listen in time.
  int wait_for_port(std::chrono::seconds timeout = 60s) {
    const std::regex listening("event=api\\.listening address=\\S+ port=([0-9]+)");
    wait_for([&] {
      std::smatch m;
      const std::string text = log();
      if (std::regex_search(text, m, listening)) port_ = std::stoi(m[1]);
      return port_ != 0 || exited();
    }, timeout);
    return port_;
  }

  // The token from the api.listening line's token_file.
  std::string token() const {
    std::smatch m;
    const std::string text = log();
    if (!std::regex_search(text, m, std::regex("token_file=(\\S+)"))) return "";
    std::string token = read_file(m[1].str());
    while (!token.empty() && (token.back() == '\n' || token.back() == ' ')) token.pop_back();
    return token;
  }

  bool exited() { return child_->try_reap().has_value(); }
  // Waits for the daemon to exit by itself; its exit status (-1: a signal, -2: still running).
  int wait_exit(std::chrono::seconds timeout = 30s) {
    const auto status = child_->wait(timeout);
    return status ? test_support::exit_code(*status) : -2;
  }
  // SIGTERM, at most 40 s to stop (the supervisor gives its child 8), then SIGKILL to its
  // group; the exit status as wait_exit's.
  int stop() {
    if (!exited()) {
      child_->signal(SIGTERM);
      if (wait_exit(40s) == -2) child_->kill();
    }
    return test_support::exit_code(*child_->try_reap());
  }

 private:
  fs::path dir_, config_path_, log_path_;
  std::optional<test_support::ChildGuard> child_;
  int port_ = 0;
};

// This process's nice value (0..19).
inline int own_nice() {
  errno = 0;
  const int n = ::getpriority(PRIO_PROCESS, 0);
  return errno == 0 ? std::clamp(n, 0, 19) : 19;
}

// A daemon configuration for tests: SimHal at `time_scale`, an archive in `dir`, the
// API on a free port, short evaluations for the supervisor's checks and children.
inline json test_config(const fs::path& dir, double time_scale) {
  std::ofstream(dir / "swing.genome") << kKneeSwinger;
  // The knee swinger moves one knee: no mirror (it would swing both), no flat feet (the
  // ankle would follow), its registers in 24-unit steps (a 24-unit swing).
  std::ofstream(dir / "evaluation.json")
      << R"({"evolution": {"population_size": 16}, "evaluation": {"ticks": 250, "mirror": false, "flat_feet": false,)"
         R"( "units_per_register": 24}})";
  return {{"time_scale", time_scale},
          {"realtime", false},
          {"archive", (dir / "archive.db").string()},
          {"genome", (dir / "swing.genome").string()},
          {"evaluation", (dir / "evaluation.json").string()},
          {"summary_interval_s", 1},
          // the children at this process's nice, not 19: on a loaded machine a nice-19 child
          // may not run for minutes, and the recovery test waits for what it finds
          {"recovery", {{"budget_minutes", 0.5}, {"population", 16}, {"margin", 0.0}, {"nice", own_nice()},
                        {"work_dir", (dir / "recovery").string()}}},
          {"api", {{"port", 0}}}};
}

}  // namespace api_test
