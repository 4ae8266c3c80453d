#include "web/listener.hpp"

#include <fcntl.h>
#include <sys/resource.h>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core/bind_handler.hpp>
#include <boost/beast/core/error.hpp>
#include <filesystem>

#include "base/log.hpp"
#include "web/http_session.hpp"

namespace regait::web {

namespace net = boost::asio;
namespace beast = boost::beast;
using tcp = net::ip::tcp;

namespace {

// Asio opens sockets without close-on-exec: without it a recovery child (fork + exec)
// would inherit the listening socket and every open connection, and keep a connection
// the server closed open on the wire for as long as the child runs. (A fork between
// accept and this call still inherits one socket: the child runs minutes, so rarely.)
void close_on_exec(int fd) { ::fcntl(fd, F_SETFD, ::fcntl(fd, F_GETFD) | FD_CLOEXEC); }

}  // namespace

Listener::Listener(net::io_context& io, const tcp::endpoint& endpoint, Router& router,
                   std::function<std::shared_ptr<const ApiConfig>()> limits, std::shared_ptr<Connections> connections,
                   int connection_cap, StreamHub* hub)
    : io_(io),
      acceptor_(net::make_strand(io)),
      retry_(acceptor_.get_executor()),
      router_(router),
      limits_(std::move(limits)),
      connections_(std::move(connections)),
      connection_cap_(connection_cap),
      hub_(hub) {
  acceptor_.open(endpoint.protocol());
  close_on_exec(acceptor_.native_handle());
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
    self->retry_.cancel();
  });
}

void Listener::accept() {
  acceptor_.async_accept(net::make_strand(io_), beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
}

void Listener::on_accept(beast::error_code ec, tcp::socket socket) {
  if (ec == net::error::operation_aborted || !acceptor_.is_open()) return;
  if (ec == net::error::no_descriptors || ec == beast::error_code(ENFILE, boost::system::system_category()) ||
      ec == net::error::no_buffer_space || ec == net::error::no_memory) {
    // The connection stays in the backlog; accepting again at once would fail again at
    // once. Make room, then retry shortly.
    const bool dropped = connections_->evict_one();
    log::warn("api.accept_failed", {{"what", ec.message()}, {"dropped_one", dropped ? "yes" : "no"},
                                    {"note", "retrying in 50 ms"}});
    retry_.expires_after(std::chrono::milliseconds(50));
    retry_.async_wait([self = shared_from_this()](beast::error_code wait_ec) {
      if (!wait_ec) self->accept();
    });
    return;
  }
  if (ec) {
    log::warn("api.accept_failed", {{"what", ec.message()}});
  } else {
    close_on_exec(socket.native_handle());
    std::shared_ptr<const ApiConfig> limits = limits_();
    const int limit = std::min(limits->max_connections, connection_cap_.load());
    if (auto slot = connections_->admit(limit)) {
      std::make_shared<HttpSession>(std::move(socket), router_, std::move(limits), std::move(slot), hub_)->run();
    } else {
      beast::error_code ignored;
      socket.close(ignored);
    }
    report_full(limit);
  }
  accept();
}

void Listener::report_full(int limit) {
  const auto now = std::chrono::steady_clock::now();
  if (now - last_report_ < std::chrono::seconds(10)) return;
  const ConnectionStats s = connections_->stats();
  if (s.evicted == reported_.evicted && s.refused == reported_.refused) return;
  log::warn("api.connections_full",
            {{"limit", std::to_string(limit)},
             {"dropped", std::to_string(s.evicted - reported_.evicted)},
             {"refused", std::to_string(s.refused - reported_.refused)},
             {"note", "dropped: the longest waiting connections, for new ones; refused: all were busy"}});
  reported_ = s;
  last_report_ = now;
}

int fit_file_descriptor_limit(int max_connections) {
  // What the process holds already (archive, log, pipes, the listener to come) and a
  // margin for what it opens later (a recovery child's pipes, model and genome files).
  std::error_code ec;
  int open_now = 0;
  for (auto it = std::filesystem::directory_iterator("/proc/self/fd", ec); !ec && it != std::filesystem::directory_iterator();
       it.increment(ec))
    ++open_now;
  const rlim_t reserve = static_cast<rlim_t>(open_now) + 64;
  const rlim_t needed = static_cast<rlim_t>(max_connections) + reserve;
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0) return max_connections;
  if (limit.rlim_cur != RLIM_INFINITY && limit.rlim_cur < needed) {
    rlimit raised = limit;
    raised.rlim_cur = limit.rlim_max;
    if (::setrlimit(RLIMIT_NOFILE, &raised) == 0) {
      log::info("api.fd_limit_raised", {{"from", std::to_string(limit.rlim_cur)},
                                         {"to", raised.rlim_cur == RLIM_INFINITY ? "unlimited" : std::to_string(raised.rlim_cur)},
                                         {"max_connections", std::to_string(max_connections)},
                                         {"note", "RLIMIT_NOFILE soft limit raised to the hard limit"}});
      limit = raised;
    }
  }
  if (limit.rlim_cur == RLIM_INFINITY || limit.rlim_cur >= needed) return max_connections;
  const int allowed = limit.rlim_cur > reserve ? static_cast<int>(limit.rlim_cur - reserve) : 1;
  log::warn("api.fd_limit", {{"limit", std::to_string(limit.rlim_cur)},
                             {"max_connections", std::to_string(max_connections)},
                             {"serving", std::to_string(allowed)},
                             {"note", "RLIMIT_NOFILE (hard limit) too low for api.max_connections: fewer served"}});
  return allowed;
}

}  // namespace regait::web
