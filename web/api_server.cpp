#include "web/api_server.hpp"

#include <boost/asio/ip/address.hpp>
#include <sstream>

#include "base/log.hpp"
#include "web/api_token.hpp"
#include "web/listener.hpp"
#include "web/stream_hub.hpp"

namespace regait::web {

namespace net = boost::asio;

namespace {

std::string seconds_text(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

}  // namespace

ApiServer::ApiServer(DaemonFacade& daemon, ApiConfig config, bool create_token)
    : config_(std::move(config)),
      limits_(std::make_shared<const ApiConfig>(config_)),
      token_(load_token(config_.token_file, create_token)),
      router_(daemon, token_),
      io_(config_.threads),
      stream_(std::make_shared<StreamHub>(io_, daemon, [this] { return limits(); })) {
  router_.set_connection_stats([connections = connections_] { return connections->stats(); });
  // weak: the router outlives io_ (members go in reverse order), and the hub's timer must
  // not (a hub the router kept alive was destroyed after its io_context: ASan, session 5)
  router_.set_stream_stats([stream = std::weak_ptr<StreamHub>(stream_)] {
    const auto hub = stream.lock();
    return hub ? hub->stats() : StreamStats{};
  });
}

ApiServer::~ApiServer() { stop(); }

std::shared_ptr<const ApiConfig> ApiServer::limits() const {
  std::lock_guard lock(limits_mutex_);
  return limits_;
}

void ApiServer::start() {
  const net::ip::tcp::endpoint wanted(net::ip::make_address(config_.bind_address), static_cast<unsigned short>(config_.port));
  try {
    listener_ = std::make_shared<Listener>(io_, wanted, router_, [this] { return limits(); }, connections_,
                                           fit_file_descriptor_limit(config_.max_connections), stream_.get());
  } catch (const boost::system::system_error& e) {
    throw std::runtime_error("api: cannot listen on " + config_.bind_address + ":" + std::to_string(config_.port) +
                             ": " + e.code().message());
  }
  listener_->run();
  stream_->start();
  for (int i = 0; i < config_.threads; ++i) threads_.emplace_back([this] { io_.run(); });
  const auto bound = listener_->local_endpoint();
  log::info("api.listening", {{"address", bound.address().to_string()}, {"port", std::to_string(bound.port())},
                              {"token_file", config_.token_file},
                              {"max_connections", std::to_string(config_.max_connections)},
                              {"header_timeout_s", seconds_text(config_.header_timeout_s)},
                              {"request_timeout_s", seconds_text(config_.request_timeout_s)},
                              {"stream_rate_hz", seconds_text(config_.stream_rate_hz)},
                              {"stream_max_clients", std::to_string(config_.stream_max_clients)}});
}

void ApiServer::stop() {
  if (threads_.empty()) return;
  if (listener_) listener_->stop();
  stream_->stop();
  // Sessions in flight are cut: the daemon is going down, and a client retries.
  io_.stop();
  for (auto& t : threads_) t.join();
  threads_.clear();
  listener_.reset();
  log::info("api.stopped");
}

void ApiServer::reload(const ApiConfig& config) {
  // An empty token_file is the default the daemon resolved at start.
  const std::string token_file = config.token_file.empty() ? limits()->token_file : config.token_file;
  token_.set(load_token(token_file, false));
  std::string restart_needed;
  if (config.bind_address != config_.bind_address) restart_needed += " bind_address";
  if (config.port != config_.port) restart_needed += " port";
  if (config.threads != config_.threads) restart_needed += " threads";
  if (config.enabled != config_.enabled) restart_needed += " enabled";
  if (config.stream_rate_hz != config_.stream_rate_hz) restart_needed += " stream_rate_hz";
  {
    std::lock_guard lock(limits_mutex_);
    auto next = std::make_shared<ApiConfig>(*limits_);
    next->token_file = token_file;
    next->body_limit_bytes = config.body_limit_bytes;
    next->header_limit_bytes = config.header_limit_bytes;
    next->header_timeout_s = config.header_timeout_s;
    next->request_timeout_s = config.request_timeout_s;
    next->max_connections = config.max_connections;
    next->stream_max_clients = config.stream_max_clients;
    next->stream_queue_frames = config.stream_queue_frames;
    limits_ = std::move(next);
  }
  if (listener_) listener_->set_connection_cap(fit_file_descriptor_limit(config.max_connections));
  log::info("api.reloaded", {{"token_file", token_file},
                             {"limits", "body_limit_bytes header_limit_bytes header_timeout_s request_timeout_s max_connections "
                                        "stream_max_clients stream_queue_frames"},
                             {"needs_restart", restart_needed.empty() ? "-" : restart_needed.substr(1)}});
}

net::ip::tcp::endpoint ApiServer::endpoint() const { return listener_ ? listener_->local_endpoint() : net::ip::tcp::endpoint{}; }

}  // namespace regait::web
