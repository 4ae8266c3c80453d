// The API server's settings: the "api" section of the daemon configuration
// (docs/api.md, "Configuration"). Parsed and checked with the rest of the daemon's
// configuration (daemon/daemon_config.cpp), so a bad value is refused at start with
// its field named.
#pragma once

#include <cstddef>
#include <string>

namespace regait::web {

struct ApiConfig {
  bool enabled = true;
  std::string bind_address = "127.0.0.1";  // an IPv4 or IPv6 address
  int port = 8080;                         // 0: any free port (logged at start)
  std::string token_file;                  // "" = api.token next to the archive (generated)
  std::size_t body_limit_bytes = 64 * 1024;
  std::size_t header_limit_bytes = 8 * 1024;
  // A connection's next request header must be complete within header_timeout_s of the
  // connection's start or of the previous response (an idle keep-alive connection is
  // closed then too); the whole request, body included, within request_timeout_s; the
  // response must be written within request_timeout_s.
  double header_timeout_s = 5;             // s; at most request_timeout_s counts
  double request_timeout_s = 10;           // s
  int threads = 2;                         // HTTP threads; a deployment by hand blocks one for its check
  // At max_connections, a new connection takes the place of the one that has waited
  // longest for its request (web/connections.hpp); refused only if all are busy. The
  // server raises its RLIMIT_NOFILE soft limit towards the hard one to have the file
  // descriptors, and serves fewer if the hard limit is lower (logged at start).
  int max_connections = 1024;
  // The push channel, GET /api/stream (server-sent events; docs/api.md, "Push channel"):
  // frames per second, clients at once (more are answered 503), and the frames a slow
  // reader may have waiting before its oldest are dropped.
  double stream_rate_hz = 30;
  int stream_max_clients = 8;
  int stream_queue_frames = 8;
};

// True if `text` is a numeric IPv4 or IPv6 address.
bool is_ip_address(const std::string& text);

}  // namespace regait::web
