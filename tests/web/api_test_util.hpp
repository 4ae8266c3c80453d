// The REST API tests' tools: a `regait daemon` child with its API on a free port, and a
// small synchronous HTTP client (Boost.Beast) on loopback.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

// GCC 12 under the sanitizers also warns of maybe-uninitialized boost::optional state
// inside Beast's parser (a false positive in the library's code).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>
#pragma GCC diagnostic pop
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

template <typename F>
bool wait_for(F&& condition, std::chrono::seconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return condition();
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

// One request on a fresh connection.
inline Reply request(int port, http::verb method, const std::string& target, const std::string& body = "",
                     const std::string& token = "", const std::map<std::string, std::string>& headers = {}) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  socket.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)});
  http::request<http::string_body> req{method, target, 11};
  req.set(http::field::host, "127.0.0.1");
  if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
  for (const auto& [k, v] : headers) req.set(k, v);
  if (!body.empty()) {
    req.set(http::field::content_type, "application/json");
    req.body() = body;
  }
  req.prepare_payload();
  http::write(socket, req);
  boost::beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(64 << 20);
  http::read(socket, buffer, parser);
  Reply r;
  r.status = parser.get().result_int();
  for (const auto& field : parser.get()) {
    std::string name(field.name_string());
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    r.headers[name] = std::string(field.value());
  }
  r.body = parser.get().body();
  boost::system::error_code ignored;
  socket.shutdown(boost::asio::ip::tcp::socket::shutdown_both, ignored);
  return r;
}

inline Reply get(int port, const std::string& target) { return request(port, http::verb::get, target); }

// A `regait daemon` child: its stderr in a log file, its API port read from the
// api.listening line. SIGTERM on destruction (SIGKILL if it has not exited 30 s later),
// and SIGKILL from the kernel if the test process dies first. `in_child` runs in the
// child before exec (e.g. to lower a resource limit).
class Daemon {
 public:
  Daemon(const fs::path& dir, const json& config, const std::vector<std::string>& extra_args = {},
         const std::function<void()>& in_child = {})
      : dir_(dir) {
    config_path_ = dir / "daemon.json";
    std::ofstream(config_path_) << config.dump(2);
    log_path_ = dir / "daemon.log";
    std::vector<std::string> args = {REGAIT_BINARY, "daemon", "--config", config_path_.string()};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(127);
      if (in_child) in_child();
      const int fd = ::open(log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(REGAIT_BINARY, argv.data());
      ::_exit(127);
    }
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

  bool exited() {
    if (pid_ <= 0) return true;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      pid_ = 0;
      return true;
    }
    return false;
  }
  // Waits for the daemon to exit by itself; its exit status (-1: a signal, -2: still running).
  int wait_exit(std::chrono::seconds timeout = 30s) {
    wait_for([&] { return exited(); }, timeout);
    return pid_ == 0 ? exit_status_ : -2;
  }
  int stop() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      if (wait_exit(30s) == -2) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
        pid_ = 0;
      }
    }
    return exit_status_;
  }

 private:
  fs::path dir_, config_path_, log_path_;
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_status_ = -1;
};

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
          {"recovery", {{"budget_minutes", 0.5}, {"population", 16}, {"margin", 0.0}, {"work_dir", (dir / "recovery").string()}}},
          {"api", {{"port", 0}}}};
}

}  // namespace api_test
