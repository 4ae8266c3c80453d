#include "web/http_session.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core/bind_handler.hpp>
#include <boost/beast/http/error.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/write.hpp>
#include <algorithm>

#include "base/log.hpp"
#include "web/stream_hub.hpp"

namespace regait::web {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;

namespace {

std::chrono::milliseconds ms(double seconds) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1000));
}

// GET /api/stream (any query): the push channel.
bool is_stream_request(const Request& request) {
  if (request.method() != http::verb::get) return false;
  const auto target = request.target();
  const std::string_view path(target.data(), std::min(target.size(), target.find('?')));
  return path == "/api/stream";
}

}  // namespace

HttpSession::HttpSession(net::ip::tcp::socket&& socket, Router& router, std::shared_ptr<const ApiConfig> limits,
                         std::unique_ptr<Connections::Slot> slot, StreamHub* hub)
    : stream_(std::move(socket)), router_(router), hub_(hub), limits_(std::move(limits)), slot_(std::move(slot)) {}

void HttpSession::run() {
  // Before the listener admits the next connection, so the table can always close this
  // one. A weak pointer: the table must not keep the session alive.
  slot_->on_evict([weak = weak_from_this()] {
    if (const auto self = weak.lock()) net::post(self->stream_.get_executor(), [self] { self->evict(); });
  });
  // On the session's strand from here on.
  net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::read_request, shared_from_this()));
}

void HttpSession::read_request() {
  parser_.emplace();
  parser_->header_limit(static_cast<std::uint32_t>(limits_->header_limit_bytes));
  parser_->body_limit(limits_->body_limit_bytes);
  slot_->set(Connections::State::waiting);
  request_start_ = std::chrono::steady_clock::now();
  // The header first, on the shorter deadline: a client that sends its header a byte now
  // and then, or nothing (an idle keep-alive connection), is cut when it runs out.
  stream_.expires_after(std::min(ms(limits_->header_timeout_s), ms(limits_->request_timeout_s)));
  http::async_read_header(stream_, buffer_, *parser_,
                          beast::bind_front_handler(&HttpSession::on_header, shared_from_this()));
}

void HttpSession::on_header(beast::error_code ec, std::size_t bytes) {
  if (ec || parser_->is_done()) return on_read(ec, bytes);
  // The body within what is left of the request timeout.
  stream_.expires_at(request_start_ + ms(limits_->request_timeout_s));
  http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
}

void HttpSession::on_read(beast::error_code ec, std::size_t) {
  if (ec == http::error::end_of_stream) return close_gracefully();
  if (ec == beast::error::timeout) {
    slot_->count_timeout();
    log::debug("api.timeout", {{"note", parser_->is_header_done() ? "request body not complete within the timeout"
                                                                  : "request header not complete within the timeout"}});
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
  if (ec) return;  // connection reset, dropped for a newer one, and the like: nobody to answer
  slot_->set(Connections::State::busy);
  if (hub_ && is_stream_request(parser_->get())) {
    // The connection is the hub's from here on; this session ends, and its slot in the
    // table with it.
    stream_.expires_never();
    return hub_->attach(std::move(stream_), parser_->get().version());
  }
  Response response = router_.handle(parser_->get());
  const bool close_after = response.need_eof();
  send(std::move(response), close_after);
}

void HttpSession::refuse(int status, const std::string& code, const std::string& message) {
  slot_->set(Connections::State::busy);
  const unsigned version = parser_->get().version() ? parser_->get().version() : 11;
  router_.count(status);
  send(error_response(status, code, message, version, false), true);
}

void HttpSession::send(Response response, bool close_after) {
  if (close_after) response.keep_alive(false);
  response_ = std::move(response);
  stream_.expires_after(ms(limits_->request_timeout_s));
  http::async_write(stream_, response_,
                    beast::bind_front_handler(&HttpSession::on_write, shared_from_this(), close_after));
}

void HttpSession::on_write(bool close_after, beast::error_code ec, std::size_t) {
  if (ec) return;
  if (close_after) return close_gracefully();
  read_request();
}

void HttpSession::close_gracefully() {
  slot_->set(Connections::State::closing);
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

void HttpSession::evict() {
  log::debug("api.connection_dropped", {{"note", "the longest waiting connection, for a new one (api.max_connections)"}});
  stream_.close();  // pending reads complete with operation_aborted; the session ends with them
}

}  // namespace regait::web
