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
  double request_timeout_s = 10;           // s, per request, from its first byte (and idle keep-alive)
  int threads = 2;                         // HTTP threads; a deployment by hand blocks one for its check
  int max_connections = 64;                // connections beyond are closed at once
};

// True if `text` is a numeric IPv4 or IPv6 address.
bool is_ip_address(const std::string& text);

}  // namespace regait::web
