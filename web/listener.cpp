#include "web/listener.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core/bind_handler.hpp>
#include <boost/beast/core/error.hpp>

#include "base/log.hpp"
#include "web/http_session.hpp"

namespace regait::web {

namespace net = boost::asio;
namespace beast = boost::beast;
using tcp = net::ip::tcp;

Listener::Listener(net::io_context& io, const tcp::endpoint& endpoint, Router& router,
                   std::function<std::shared_ptr<const ApiConfig>()> limits)
    : io_(io), acceptor_(net::make_strand(io)), router_(router), limits_(std::move(limits)) {
  acceptor_.open(endpoint.protocol());
  acceptor_.set_option(net::socket_base::reuse_address(true));
  acceptor_.bind(endpoint);
  acceptor_.listen(net::socket_base::max_listen_connections);
  endpoint_ = acceptor_.local_endpoint();
}

void Listener::run() { accept(); }

void Listener::stop() {
  net::dispatch(acceptor_.get_executor(), [self = shared_from_this()] {
    beast::error_code ec;
    self->acceptor_.close(ec);
  });
}

void Listener::accept() {
  acceptor_.async_accept(net::make_strand(io_), beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
}

void Listener::on_accept(beast::error_code ec, tcp::socket socket) {
  if (ec == net::error::operation_aborted || !acceptor_.is_open()) return;
  if (ec) {
    log::warn("api.accept_failed", {{"what", ec.message()}});
  } else {
    std::shared_ptr<const ApiConfig> limits = limits_();
    if (open_connections_->fetch_add(1) >= limits->max_connections) {
      open_connections_->fetch_sub(1);
      log::warn("api.too_many_connections", {{"limit", std::to_string(limits->max_connections)}});
      beast::error_code ignored;
      socket.close(ignored);
    } else {
      // The slot gives the connection back when the session ends.
      std::shared_ptr<void> slot(nullptr, [count = open_connections_](void*) { count->fetch_sub(1); });
      std::make_shared<HttpSession>(std::move(socket), router_, std::move(limits), std::move(slot))->run();
    }
  }
  accept();
}

}  // namespace regait::web
