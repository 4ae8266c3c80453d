// The REST/JSON API and /metrics server (docs/api.md): an Asio io_context of its own on
// `threads` threads (the supervisor has none), a Listener, an HttpSession per
// connection, the Router over the daemon's facade. The control loop never waits for it:
// handlers read snapshots and call thread-safe supervisor methods, and the push channel's
// publisher (web/stream_hub.hpp) reads the same snapshots on the server's own threads.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "web/api_config.hpp"
#include "web/connections.hpp"
#include "web/daemon_facade.hpp"
#include "web/router.hpp"

namespace regait::web {

class Listener;
class StreamHub;

// The api.* keys reload() applies at run time (the SIGHUP listener's keys, daemon/reload.hpp).
inline const std::vector<std::string> kReloadableApiKeys = {"api.token_file", "api.body_limit_bytes",
                                                            "api.header_limit_bytes", "api.header_timeout_s",
                                                            "api.request_timeout_s", "api.max_connections",
                                                            "api.stream_max_clients", "api.stream_queue_frames"};

class ApiServer {
 public:
  // `config.token_file` must be set (the daemon resolves the default); it is read now
  // (throws TokenError). `create_token` generates it if missing.
  ApiServer(DaemonFacade& daemon, ApiConfig config, bool create_token);
  ~ApiServer();  // stops
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  // Binds (throws std::runtime_error naming the address) and starts serving; logs
  // api.listening with the address and the port actually bound (port 0: a free one).
  // Raises the RLIMIT_NOFILE soft limit first if max_connections needs it (logged).
  void start();
  // Closes the listener, cuts open connections, joins the threads. Idempotent.
  void stop();
  // SIGHUP: re-reads the token file (config.token_file; empty: the one in use) and takes
  // the new limits (body, header, timeouts, connections, stream clients and queue) for
  // new connections; the address, port, threads and stream rate need a restart, and a
  // change there is logged as such.
  // Any thread. Throws TokenError (the old token stays).
  void reload(const ApiConfig& config);

  boost::asio::ip::tcp::endpoint endpoint() const;

 private:
  std::shared_ptr<const ApiConfig> limits() const;

  ApiConfig config_;  // as started
  mutable std::mutex limits_mutex_;
  std::shared_ptr<const ApiConfig> limits_;  // what new connections use
  TokenStore token_;
  Router router_;
  std::shared_ptr<Connections> connections_ = std::make_shared<Connections>();
  boost::asio::io_context io_;
  std::shared_ptr<StreamHub> stream_;  // the push channel, GET /api/stream
  std::shared_ptr<Listener> listener_;
  std::vector<std::thread> threads_;
};

}  // namespace regait::web
