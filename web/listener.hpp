// Accepts connections and starts an HttpSession on its own strand for each. At
// api.max_connections (or fewer, if the file descriptor limit allows fewer) a new
// connection takes the place of the one that has waited longest for its request
// (web/connections.hpp); it is closed at once only if every open one is busy.
#pragma once

#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core/error.hpp>
#include <chrono>
#include <functional>
#include <memory>

#include "web/api_config.hpp"
#include "web/connections.hpp"
#include "web/router.hpp"

namespace regait::web {

class StreamHub;

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  // Binds and listens now (throws boost::system::system_error naming the address).
  // `connection_cap` bounds max_connections (the file descriptors the process may open).
  Listener(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& endpoint, Router& router,
           std::function<std::shared_ptr<const ApiConfig>()> limits, std::shared_ptr<Connections> connections,
           int connection_cap, StreamHub* hub = nullptr);
  void run();
  void stop();  // closes the acceptor (on its strand)
  boost::asio::ip::tcp::endpoint local_endpoint() const { return endpoint_; }
  void set_connection_cap(int cap) { connection_cap_.store(cap); }

 private:
  void accept();
  void on_accept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket);
  // A warning at most every 10 s while connections are dropped or refused at the limit.
  void report_full(int limit);

  boost::asio::io_context& io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  boost::asio::steady_timer retry_;  // after accept failed for want of file descriptors
  boost::asio::ip::tcp::endpoint endpoint_;
  Router& router_;
  std::function<std::shared_ptr<const ApiConfig>()> limits_;
  std::shared_ptr<Connections> connections_;
  std::atomic<int> connection_cap_;
  StreamHub* hub_;  // GET /api/stream's connections go there (null: no push channel)
  // On the acceptor's strand only.
  std::chrono::steady_clock::time_point last_report_{};
  ConnectionStats reported_{};
};

// The file descriptors for `max_connections`: raises the RLIMIT_NOFILE soft limit to the
// hard one if the soft one is too low (logged: api.fd_limit_raised), and returns how many
// connections the limit then allows (max_connections, or fewer with a warning).
int fit_file_descriptor_limit(int max_connections);

}  // namespace regait::web
