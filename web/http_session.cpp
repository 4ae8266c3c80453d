#include "web/http_session.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/beast/core/bind_handler.hpp>
#include <boost/beast/http/error.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/write.hpp>
#include <chrono>

#include "base/log.hpp"

namespace regait::web {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;

namespace {

std::chrono::milliseconds timeout_of(const ApiConfig& c) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(c.request_timeout_s * 1000));
}

}  // namespace

HttpSession::HttpSession(net::ip::tcp::socket&& socket, Router& router, std::shared_ptr<const ApiConfig> limits,
                         std::shared_ptr<void> connection_slot)
    : stream_(std::move(socket)),
      router_(router),
      limits_(std::move(limits)),
      connection_slot_(std::move(connection_slot)) {}

void HttpSession::run() {
  // On the session's strand from here on.
  net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::read_request, shared_from_this()));
}

void HttpSession::read_request() {
  parser_.emplace();
  parser_->header_limit(static_cast<std::uint32_t>(limits_->header_limit_bytes));
  parser_->body_limit(limits_->body_limit_bytes);
  // The timeout covers the whole request from now: a client that sends slowly (or an
  // idle keep-alive connection) is cut when it runs out.
  stream_.expires_after(timeout_of(*limits_));
  http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
}

void HttpSession::on_read(beast::error_code ec, std::size_t) {
  if (ec == http::error::end_of_stream) return close_gracefully();
  if (ec == beast::error::timeout) {
    log::debug("api.timeout", {{"note", "request not complete within the timeout: connection closed"}});
    return;  // the stream has closed the socket
  }
  if (ec == http::error::partial_message) return;  // the client went away mid-request
  if (ec == http::error::body_limit)
    return refuse(413, "payload_too_large",
                  "request body over the limit of " + std::to_string(limits_->body_limit_bytes) + " bytes");
  if (ec == http::error::header_limit)
    return refuse(431, "header_too_large",
                  "request header over the limit of " + std::to_string(limits_->header_limit_bytes) + " bytes");
  if (ec && ec.category() == beast::http::make_error_code(http::error::bad_target).category())
    return refuse(400, "bad_request", "malformed HTTP request: " + ec.message());
  if (ec) return;  // connection reset and the like: nobody to answer
  Response response = router_.handle(parser_->get());
  const bool close_after = response.need_eof();
  send(std::move(response), close_after);
}

void HttpSession::refuse(int status, const std::string& code, const std::string& message) {
  const unsigned version = parser_->get().version() ? parser_->get().version() : 11;
  router_.count(status);
  send(error_response(status, code, message, version, false), true);
}

void HttpSession::send(Response response, bool close_after) {
  if (close_after) response.keep_alive(false);
  response_ = std::move(response);
  stream_.expires_after(timeout_of(*limits_));
  http::async_write(stream_, response_,
                    beast::bind_front_handler(&HttpSession::on_write, shared_from_this(), close_after));
}

void HttpSession::on_write(bool close_after, beast::error_code ec, std::size_t) {
  if (ec) return;
  if (close_after) return close_gracefully();
  read_request();
}

void HttpSession::close_gracefully() {
  beast::error_code ec;
  stream_.socket().shutdown(net::ip::tcp::socket::shutdown_send, ec);
  stream_.expires_after(std::chrono::seconds(2));
  drain();
}

void HttpSession::drain() {
  stream_.async_read_some(net::buffer(discard_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
    if (!ec) self->drain();
  });
}

}  // namespace regait::web
