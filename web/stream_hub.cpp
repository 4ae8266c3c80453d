#include "web/stream_hub.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/write.hpp>
#include <algorithm>

#include "base/log.hpp"

namespace regait::web {

namespace beast = boost::beast;
namespace net = boost::asio;
using json = nlohmann::json;

namespace {

std::chrono::milliseconds ms(double seconds) { return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1000)); }

// A refusal as the rest of the API words them, written by hand: the connection is the
// hub's now, and closes after it.
std::string refusal(unsigned version, const std::string& message) {
  const std::string body = json{{"error", "too_many_clients"}, {"message", message}}.dump() + "\n";
  return std::string(version == 10 ? "HTTP/1.0" : "HTTP/1.1") +
         " 503 Service Unavailable\r\nContent-Type: application/json\r\nCache-Control: no-store\r\nRetry-After: 5\r\n"
         "Connection: close\r\nContent-Length: " +
         std::to_string(body.size()) + "\r\n\r\n" + body;
}

}  // namespace

StreamHub::StreamHub(net::io_context& io, DaemonFacade& daemon, std::function<std::shared_ptr<const ApiConfig>()> limits)
    : io_(io), daemon_(daemon), limits_(std::move(limits)), timer_(net::make_strand(io)) {}

void StreamHub::start() {
  const double hz = std::clamp(limits_()->stream_rate_hz, 1.0, 1000.0);
  period_ = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / hz));
  net::post(timer_.get_executor(), [self = shared_from_this()] {
    self->next_ = std::chrono::steady_clock::now();
    self->schedule();
  });
}

void StreamHub::stop() {
  std::vector<std::weak_ptr<StreamSession>> clients;
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return;
    stopped_ = true;
    clients.swap(clients_);
  }
  net::post(timer_.get_executor(), [self = shared_from_this()] { self->timer_.cancel(); });
  for (const auto& weak : clients)
    if (const auto client = weak.lock()) client->close();
}

void StreamHub::schedule() {
  // On the timer's strand. Absolute deadlines keep the rate; after a stall it catches up
  // by skipping, not by bursting.
  const auto now = std::chrono::steady_clock::now();
  next_ += period_;
  if (next_ < now) next_ = now;
  timer_.expires_at(next_);
  timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (ec) return;
    self->publish();
    self->schedule();
  });
}

void StreamHub::publish() {
  std::vector<std::shared_ptr<StreamSession>> clients;
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return;
    std::erase_if(clients_, [](const std::weak_ptr<StreamSession>& w) {
      const auto s = w.lock();
      return !s || !s->open();
    });
    if (clients_.empty()) return;
    for (const auto& weak : clients_)
      if (auto client = weak.lock()) clients.push_back(std::move(client));
  }
  std::string text;
  try {
    text = "event: frame\ndata: " + daemon_.live().dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n";
  } catch (const ApiError& e) {
    text = "event: wait\ndata: " + json{{"error", e.code()}, {"message", e.what()}}.dump() + "\n\n";
  } catch (const std::exception& e) {
    text = "event: wait\ndata: " +
           json{{"error", "internal"}, {"message", e.what()}}.dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n";
  }
  const auto event = std::make_shared<const std::string>(std::move(text));
  {
    std::lock_guard lock(mutex_);
    ++published_;
  }
  for (const auto& client : clients) client->push(event);
}

void StreamHub::attach(beast::tcp_stream&& stream, unsigned http_version) {
  const std::shared_ptr<const ApiConfig> limits = limits_();
  std::shared_ptr<StreamSession> session;
  std::size_t clients = 0;
  {
    std::lock_guard lock(mutex_);
    std::erase_if(clients_, [](const std::weak_ptr<StreamSession>& w) {
      const auto s = w.lock();
      return !s || !s->open();
    });
    clients = clients_.size();
    if (!stopped_ && clients < static_cast<std::size_t>(limits->stream_max_clients)) {
      session = std::make_shared<StreamSession>(std::move(stream), static_cast<std::size_t>(limits->stream_queue_frames),
                                                ms(limits->request_timeout_s), counters_);
      clients_.push_back(session);
    }
  }
  if (!session) {
    counters_->refused.fetch_add(1, std::memory_order_relaxed);
    log::debug("stream.refused", {{"clients", std::to_string(clients)},
                                  {"limit", std::to_string(limits->stream_max_clients)}});
    // A one-shot writer that owns the connection until its answer is out.
    auto refused = std::make_shared<beast::tcp_stream>(std::move(stream));
    auto text = std::make_shared<const std::string>(
        refusal(http_version, "the push channel has its " + std::to_string(limits->stream_max_clients) +
                                  " clients (api.stream_max_clients); try again later"));
    refused->expires_after(ms(limits->request_timeout_s));
    net::async_write(*refused, net::buffer(*text), [refused, text](beast::error_code, std::size_t) {
      beast::error_code ignored;
      refused->socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
      refused->close();
    });
    return;
  }
  counters_->accepted.fetch_add(1, std::memory_order_relaxed);
  // No length: the body is the stream, to the connection's end. "retry" is how long the
  // browser's EventSource waits before it connects again (a daemon restart).
  std::string head = std::string(http_version == 10 ? "HTTP/1.0" : "HTTP/1.1") +
                     " 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n"
                     "Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 1000\n\n";
  session->start(std::move(head));
}

StreamStats StreamHub::stats() const {
  StreamStats s;
  {
    std::lock_guard lock(mutex_);
    for (const auto& weak : clients_)
      if (const auto c = weak.lock(); c && c->open()) ++s.clients;
    s.published = published_;
  }
  s.accepted = counters_->accepted.load(std::memory_order_relaxed);
  s.refused = counters_->refused.load(std::memory_order_relaxed);
  s.sent = counters_->sent.load(std::memory_order_relaxed);
  s.dropped = counters_->dropped.load(std::memory_order_relaxed);
  s.timeouts = counters_->timeouts.load(std::memory_order_relaxed);
  return s;
}

}  // namespace regait::web
