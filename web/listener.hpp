// Accepts connections and starts an HttpSession on its own strand for each; closes at
// once the ones beyond max_connections.
#pragma once

#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/error.hpp>
#include <functional>
#include <memory>

#include "web/api_config.hpp"
#include "web/router.hpp"

namespace regait::web {

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  // Binds and listens now (throws boost::system::system_error naming the address).
  Listener(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& endpoint, Router& router,
           std::function<std::shared_ptr<const ApiConfig>()> limits);
  void run();
  void stop();  // closes the acceptor (on its strand)
  boost::asio::ip::tcp::endpoint local_endpoint() const { return endpoint_; }

 private:
  void accept();
  void on_accept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket);

  boost::asio::io_context& io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  boost::asio::ip::tcp::endpoint endpoint_;
  Router& router_;
  std::function<std::shared_ptr<const ApiConfig>()> limits_;
  std::shared_ptr<std::atomic<int>> open_connections_ = std::make_shared<std::atomic<int>>(0);
};

}  // namespace regait::web
