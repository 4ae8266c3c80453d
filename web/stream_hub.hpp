// The push channel's shared state (docs/api.md, "Push channel"): the clients of
// GET /api/stream and the publisher that feeds them. A timer on the API server's
// io_context fires api.stream_rate_hz times a second; while there are clients it reads
// DaemonFacade::live() (the loop's lock-free snapshots and the supervisor's counters, as
// /api/status does: never the tick, which neither waits for nor knows about the stream),
// renders it once as a server-sent event and hands the same bytes to every client. Each
// client writes on its own strand with a bounded queue (web/stream_session.hpp), so a
// slow browser loses frames and delays nobody.
//
// At most api.stream_max_clients clients; one more is answered 503 `too_many_clients`
// and closed. The limits are read for each new client (a reload applies to those).
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "web/api_config.hpp"
#include "web/daemon_facade.hpp"
#include "web/metrics.hpp"
#include "web/stream_session.hpp"

namespace regait::web {

class StreamHub : public std::enable_shared_from_this<StreamHub> {
 public:
  StreamHub(boost::asio::io_context& io, DaemonFacade& daemon, std::function<std::shared_ptr<const ApiConfig>()> limits);
  // The publisher's timer, at the rate of the limits now.
  void start();
  // Stops the timer and closes every client. Idempotent.
  void stop();
  // GET /api/stream, from an HttpSession on its strand, which gives up the connection.
  // Answers the stream's header, or 503 at the client limit, itself.
  void attach(boost::beast::tcp_stream&& stream, unsigned http_version);
  StreamStats stats() const;

 private:
  void schedule();
  void publish();

  boost::asio::io_context& io_;
  DaemonFacade& daemon_;
  std::function<std::shared_ptr<const ApiConfig>()> limits_;
  std::shared_ptr<StreamCounters> counters_ = std::make_shared<StreamCounters>();
  boost::asio::steady_timer timer_;
  std::chrono::steady_clock::time_point next_{};
  std::chrono::nanoseconds period_{};
  std::uint64_t published_ = 0;   // guarded by mutex_
  bool stopped_ = false;          // guarded by mutex_
  mutable std::mutex mutex_;      // the API's threads only, never the tick
  std::vector<std::weak_ptr<StreamSession>> clients_;  // guarded
};

}  // namespace regait::web
