// Slow clients (issue 13) through the real binary on loopback: 500 connections that send
// their request a byte now and then, or nothing, do not keep /api/status from answering
// within a second, and the server closes them when their header deadline
// (api.header_timeout_s) runs out; at api.max_connections a new connection takes the
// place of the longest waiting one. Every socket the test opens is owned by a Socket and
// closed on every exit path; the daemon child is killed on every exit path (Daemon).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "tests/web/api_test_util.hpp"
#include "tests/web/prometheus_format.hpp"

namespace {

using namespace api_test;

// A socket of the test's: closed when it goes out of scope, however the test ends.
class Socket {
 public:
  Socket() = default;
  explicit Socket(int fd) : fd_(fd) {}
  Socket(Socket&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
  Socket& operator=(Socket&& other) noexcept {
    if (this != &other) {
      reset();
      fd_ = std::exchange(other.fd_, -1);
    }
    return *this;
  }
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;
  ~Socket() { reset(); }
  void reset() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd() const { return fd_; }
  bool valid() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// A non-blocking connection to 127.0.0.1:port (invalid if connect failed). Connecting on
// loopback completes in the kernel, whether or not the server has accepted yet.
Socket connect_to(int port) {
  Socket s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s.valid()) return s;
  const timeval bound{5, 0};  // connect() waits at most this long
  ::setsockopt(s.fd(), SOL_SOCKET, SO_SNDTIMEO, &bound, sizeof bound);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(s.fd(), reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    s.reset();
    return s;
  }
  ::fcntl(s.fd(), F_SETFL, ::fcntl(s.fd(), F_GETFL) | O_NONBLOCK);
  return s;
}

bool send_text(const Socket& s, const std::string& text) {
  return ::send(s.fd(), text.data(), text.size(), MSG_NOSIGNAL | MSG_DONTWAIT) == static_cast<ssize_t>(text.size());
}

// True once the server has closed the connection (end of stream or reset); reads and
// drops whatever it sent before.
bool closed_by_server(const Socket& s) {
  char buffer[512];
  for (int i = 0; i < 64; ++i) {
    const ssize_t n = ::recv(s.fd(), buffer, sizeof buffer, MSG_DONTWAIT);
    if (n == 0) return true;
    if (n < 0) return errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR;
  }
  return false;
}

struct Timed {
  int status = 0;  // 0: no complete answer within the bound
  double seconds = 0;
  std::string body;
};

// GET `target` on a fresh connection (Connection: close), reading until the server
// closes; gives up after `bound`.
Timed timed_get(int port, const std::string& target, std::chrono::milliseconds bound = 3000ms) {
  Timed t;
  const auto start = Clock::now();
  const auto deadline = start + bound;
  Socket s = connect_to(port);
  if (!s.valid()) return t;
  if (!send_text(s, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")) return t;
  std::string reply;
  char buffer[4096];
  while (Clock::now() < deadline) {
    pollfd p{s.fd(), POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (::poll(&p, 1, static_cast<int>(std::max<long long>(left, 1))) <= 0) continue;
    const ssize_t n = ::recv(s.fd(), buffer, sizeof buffer, MSG_DONTWAIT);
    if (n > 0) {
      reply.append(buffer, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) continue;
    break;  // closed: the whole answer is in
  }
  t.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const auto header_end = reply.find("\r\n\r\n");
  if (Clock::now() >= deadline || header_end == std::string::npos || !reply.starts_with("HTTP/1.1 ")) return t;
  t.status = std::stoi(reply.substr(9, 3));
  t.body = reply.substr(header_end + 4);
  return t;
}

double metric(int port, const std::string& series) {
  const Timed r = timed_get(port, "/metrics", 10000ms);
  if (r.status != 200) return -1;
  return parse_exposition(r.body).value(series);
}

// The test itself needs a file descriptor per connection: the soft limit up to the hard
// one. False if even the hard limit is too low.
bool enough_file_descriptors(rlim_t needed) {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0) return false;
  if (limit.rlim_cur != RLIM_INFINITY && limit.rlim_cur < needed) {
    limit.rlim_cur = limit.rlim_max;
    ::setrlimit(RLIMIT_NOFILE, &limit);
    ::getrlimit(RLIMIT_NOFILE, &limit);
  }
  return limit.rlim_cur == RLIM_INFINITY || limit.rlim_cur >= needed;
}

constexpr int kSlow = 500;

TEST(SlowClients, FiveHundredDoNotKeepStatusFromAnsweringAndAreClosedAtTheirHeaderDeadline) {
  if (!enough_file_descriptors(kSlow + 200)) GTEST_SKIP() << "RLIMIT_NOFILE hard limit below " << kSlow + 200;
  const fs::path dir = scratch("slow");
  json config = test_config(dir, 1.0);
  config["api"]["header_timeout_s"] = 4.0;  // the default max_connections (1024) and request_timeout_s (10)
  // The daemon starts with a soft limit of 256 file descriptors, too few for 500
  // connections: it must raise it to the hard limit itself (and say so).
  rlimit hard{};
  ::getrlimit(RLIMIT_NOFILE, &hard);
  const bool lower_soft = hard.rlim_max == RLIM_INFINITY || hard.rlim_max >= 2048;
  Daemon daemon(dir, config, {"--run-for", "240"}, [lower_soft] {
    if (!lower_soft) return;
    rlimit l{};
    ::getrlimit(RLIMIT_NOFILE, &l);
    l.rlim_cur = 256;
    ::setrlimit(RLIMIT_NOFILE, &l);
  });
  const int port = daemon.wait_for_port();
  ASSERT_NE(port, 0) << daemon.log();
  if (lower_soft) {
    EXPECT_NE(daemon.log().find("event=api.fd_limit_raised from=256"), std::string::npos) << daemon.log();
  }
  ASSERT_EQ(timed_get(port, "/api/status", 10000ms).status, 200) << daemon.log();

  // Half send the start of a request and then a byte now and then; half send nothing.
  std::vector<Socket> slow;
  for (int i = 0; i < kSlow; ++i) {
    Socket s = connect_to(port);
    ASSERT_TRUE(s.valid()) << "connection " << i << ": " << std::strerror(errno);
    if (i % 2 == 0) {
      ASSERT_TRUE(send_text(s, "GET /api/status HTTP/1.1\r\nX-Slow: "));
    }
    slow.push_back(std::move(s));
  }
  const auto opened = Clock::now();
  const auto trickle = [&slow] {
    for (std::size_t i = 0; i < slow.size(); i += 2) send_text(slow[i], "a");  // fails once closed: ignored
  };

  // /api/status answers within a second, again and again, while they are all open.
  for (int round = 0; round < 4; ++round) {
    trickle();
    const Timed status = timed_get(port, "/api/status");
    EXPECT_EQ(status.status, 200) << "round " << round;
    EXPECT_LT(status.seconds, 1.0) << "round " << round;
    std::this_thread::sleep_for(200ms);
  }
  int still_open = 0;
  for (const Socket& s : slow) still_open += !closed_by_server(s);
  const double elapsed = std::chrono::duration<double>(Clock::now() - opened).count();
  if (elapsed < 3.5) {
    EXPECT_EQ(still_open, kSlow) << "closed before their header deadline (4 s; " << elapsed << " s since opened)";
  } else {
    std::cerr << "note: the machine is slow: " << elapsed << " s since the slow connections opened, " << still_open
              << " still open\n";
  }

  // Each is closed when its header deadline (4 s from its connection) runs out, the
  // tricklers too: a byte now and then does not extend it. Bounded: 4 s + 16 s.
  std::vector<bool> closed(slow.size(), false);
  int closed_count = 0;
  const auto give_up = opened + 20s;
  while (closed_count < kSlow && Clock::now() < give_up) {
    trickle();
    for (std::size_t i = 0; i < slow.size(); ++i)
      if (!closed[i] && closed_by_server(slow[i])) closed[i] = true, ++closed_count;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(closed_count, kSlow) << "slow connections the server had not closed 20 s after they opened";
  // the server closes the socket before it counts the timeout: wait for the count
  EXPECT_TRUE(wait_for([&] { return metric(port, "regait_api_timeouts_total") >= kSlow; }, 10s))
      << metric(port, "regait_api_timeouts_total");
  EXPECT_EQ(metric(port, "regait_api_connections_evicted_total"), 0) << "below max_connections nothing is dropped";
  EXPECT_EQ(timed_get(port, "/api/status").status, 200);
  slow.clear();
  EXPECT_EQ(daemon.stop(), 0) << daemon.log();
}

TEST(SlowClients, AtMaxConnectionsANewConnectionTakesThePlaceOfTheLongestWaiting) {
  constexpr int kMax = 100, kOpened = 300;
  if (!enough_file_descriptors(kOpened + 200)) GTEST_SKIP() << "RLIMIT_NOFILE hard limit below " << kOpened + 200;
  const fs::path dir = scratch("slow-full");
  json config = test_config(dir, 1.0);
  // Deadlines far beyond the test: only the connection limit closes anything here.
  config["api"]["max_connections"] = kMax;
  config["api"]["header_timeout_s"] = 120.0;
  config["api"]["request_timeout_s"] = 120.0;
  Daemon daemon(dir, config, {"--run-for", "240"});
  const int port = daemon.wait_for_port();
  ASSERT_NE(port, 0) << daemon.log();
  ASSERT_EQ(timed_get(port, "/api/status", 10000ms).status, 200) << daemon.log();

  std::vector<Socket> idle;
  for (int i = 0; i < kOpened; ++i) {
    Socket s = connect_to(port);
    ASSERT_TRUE(s.valid()) << "connection " << i << ": " << std::strerror(errno);
    idle.push_back(std::move(s));
    if (i % 50 == 49) std::this_thread::sleep_for(50ms);  // the server accepts them in this order
  }
  // The newcomer is served at once, not refused.
  const Timed status = timed_get(port, "/api/status");
  EXPECT_EQ(status.status, 200);
  EXPECT_LT(status.seconds, 1.0);

  // The oldest were dropped for the newer ones; the newest are still open.
  std::vector<bool> closed(idle.size(), false);
  const auto count_closed = [&] {
    int n = 0;
    for (std::size_t i = 0; i < idle.size(); ++i) {
      if (!closed[i]) closed[i] = closed_by_server(idle[i]);
      n += closed[i];
    }
    return n;
  };
  EXPECT_TRUE(wait_for([&] { return count_closed() >= kOpened - kMax; }, 10s)) << count_closed() << " closed";
  for (int i = 0; i < 150; ++i) EXPECT_TRUE(closed[static_cast<std::size_t>(i)]) << "old connection " << i << " still open";
  for (int i = kOpened - 50; i < kOpened; ++i)
    EXPECT_FALSE(closed[static_cast<std::size_t>(i)]) << "new connection " << i << " was dropped";
  EXPECT_GE(metric(port, "regait_api_connections_evicted_total"), kOpened - kMax);
  EXPECT_EQ(metric(port, "regait_api_connections_refused_total"), 0);
  EXPECT_LE(metric(port, "regait_api_connections_open"), kMax);
  idle.clear();
  EXPECT_EQ(daemon.stop(), 0) << daemon.log();
}

}  // namespace
