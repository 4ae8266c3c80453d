#include "web/stream_session.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core/bind_handler.hpp>

#include "base/log.hpp"

namespace regait::web {

namespace beast = boost::beast;
namespace net = boost::asio;

StreamSession::StreamSession(beast::tcp_stream&& stream, std::size_t queue_limit, std::chrono::milliseconds write_timeout,
                             std::shared_ptr<StreamCounters> counters)
    : stream_(std::move(stream)),
      queue_limit_(queue_limit == 0 ? 1 : queue_limit),
      write_timeout_(write_timeout),
      counters_(std::move(counters)) {}

void StreamSession::start(std::string head) {
  auto first = std::make_shared<const std::string>(std::move(head));
  net::dispatch(stream_.get_executor(), [self = shared_from_this(), first = std::move(first)]() mutable {
    self->read_and_drop();
    self->enqueue(std::move(first));
  });
}

void StreamSession::push(std::shared_ptr<const std::string> event) {
  if (!open()) return;
  net::post(stream_.get_executor(),
            [self = shared_from_this(), event = std::move(event)]() mutable { self->enqueue(std::move(event)); });
}

void StreamSession::close() {
  net::post(stream_.get_executor(), [self = shared_from_this()] { self->end(); });
}

void StreamSession::enqueue(std::shared_ptr<const std::string> event) {
  if (!open()) return;
  if (waiting_.size() >= queue_limit_) {
    // a slow reader: its oldest waiting frame goes, the newest is what it wants to see
    waiting_.pop_front();
    counters_->dropped.fetch_add(1, std::memory_order_relaxed);
  }
  waiting_.push_back(std::move(event));
  if (!writing_) write_next();
}

void StreamSession::write_next() {
  if (waiting_.empty() || !open()) return;
  writing_ = std::move(waiting_.front());
  waiting_.pop_front();
  stream_.expires_after(write_timeout_);
  net::async_write(stream_, net::buffer(*writing_), beast::bind_front_handler(&StreamSession::on_write, shared_from_this()));
}

void StreamSession::on_write(beast::error_code ec, std::size_t) {
  writing_.reset();
  if (ec) {
    if (ec == beast::error::timeout) {
      counters_->timeouts.fetch_add(1, std::memory_order_relaxed);
      log::debug("stream.timeout", {{"note", "a frame not written within the timeout: client closed"}});
    }
    return end();
  }
  counters_->sent.fetch_add(1, std::memory_order_relaxed);
  write_next();
}

void StreamSession::read_and_drop() {
  // No deadline here: a reader that sends nothing is the normal case; the writes have one.
  stream_.socket().async_read_some(net::buffer(discard_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
    if (ec) return self->end();
    self->read_and_drop();
  });
}

void StreamSession::end() {
  if (!open_.exchange(false)) return;
  waiting_.clear();
  beast::error_code ignored;
  stream_.socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
  stream_.close();  // pending operations complete with operation_aborted
}

}  // namespace regait::web
