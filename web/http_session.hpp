// One HTTP/1.1 connection (Boost.Beast, one strand): reads a request with the header and
// body limits and deadlines (the header within api.header_timeout_s of the connection's
// start or the previous response, the whole request within api.request_timeout_s), hands
// it to the Router, writes the response, and keeps the connection alive if the client
// wants. Tells the connection table (web/connections.hpp) what it is doing, and closes
// when the table drops it for a newer connection. A GET /api/stream leaves the table:
// the connection goes to the push channel's hub (web/stream_hub.hpp), which has its own
// limit. Lives exactly as long as its pending
// async work (enable_shared_from_this).
#pragma once

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http/parser.hpp>
#include <boost/beast/http/string_body.hpp>
#include <array>
#include <chrono>
#include <memory>
#include <optional>

#include "web/api_config.hpp"
#include "web/connections.hpp"
#include "web/router.hpp"

namespace regait::web {

class StreamHub;

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  // `slot` is the connection's place in the table, given back when the session ends.
  // `hub` (may be null: no push channel) takes the connection of a GET /api/stream.
  HttpSession(boost::asio::ip::tcp::socket&& socket, Router& router, std::shared_ptr<const ApiConfig> limits,
              std::unique_ptr<Connections::Slot> slot, StreamHub* hub = nullptr);
  // Starts reading; call once, right after construction (it registers with the table).
  void run();

 private:
  void read_request();
  void on_header(boost::beast::error_code ec, std::size_t bytes);
  void on_read(boost::beast::error_code ec, std::size_t bytes);
  // Answers a request the router never saw (over a limit, not HTTP) and closes.
  void refuse(int status, const std::string& code, const std::string& message);
  void send(Response response, bool close_after);
  void on_write(bool close_after, boost::beast::error_code ec, std::size_t bytes);
  // Stops sending, then reads and drops what the client still sends until it closes
  // (or the timeout), so a refused client sees the response rather than a reset.
  void close_gracefully();
  void drain();
  // Dropped for a newer connection (on the strand): closes the socket, which ends
  // whatever is pending.
  void evict();

  boost::beast::tcp_stream stream_;
  boost::beast::flat_buffer buffer_;
  std::optional<boost::beast::http::request_parser<boost::beast::http::string_body>> parser_;
  Router& router_;
  StreamHub* hub_;
  std::shared_ptr<const ApiConfig> limits_;
  std::unique_ptr<Connections::Slot> slot_;
  std::chrono::steady_clock::time_point request_start_;  // the connection's start or the previous response's end
  Response response_;
  std::array<char, 4096> discard_{};
};

}  // namespace regait::web
