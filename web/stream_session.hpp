// One client of the push channel, GET /api/stream (docs/api.md, "Push channel"): a
// server-sent event stream on a connection an HttpSession handed over. Writes the frames
// the StreamHub pushes, in order, on its own strand; at most `queue_limit` frames wait
// behind the one being written, and a new frame beyond that drops the oldest waiting one
// (counted), so a slow reader sees fewer frames, never older ones, and never holds up
// the publisher or another client. A write that does not complete within
// `write_timeout` closes the connection. Read-only: whatever the client sends after its
// request is read and dropped; its end (or any error) ends the session. Lives as long as
// its pending async work (enable_shared_from_this).
#pragma once

#include <boost/beast/core/tcp_stream.hpp>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

namespace regait::web {

// The channel's counters, shared by the hub and its sessions (any thread).
struct StreamCounters {
  std::atomic<std::uint64_t> accepted{0};  // clients admitted since start
  std::atomic<std::uint64_t> refused{0};   // answered 503: api.stream_max_clients reached
  std::atomic<std::uint64_t> sent{0};      // frames written, all clients
  std::atomic<std::uint64_t> dropped{0};   // frames a slow reader never got (queue full)
  std::atomic<std::uint64_t> timeouts{0};  // clients closed for a write not done in time
};

class StreamSession : public std::enable_shared_from_this<StreamSession> {
 public:
  StreamSession(boost::beast::tcp_stream&& stream, std::size_t queue_limit, std::chrono::milliseconds write_timeout,
                std::shared_ptr<StreamCounters> counters);
  // Writes `head` (the HTTP response header and the first event), then the frames pushed.
  void start(std::string head);
  // Any thread: queues `event` (a complete "event: ...\ndata: ...\n\n" text) on the strand.
  void push(std::shared_ptr<const std::string> event);
  // Any thread: closes the connection (the daemon is stopping).
  void close();
  bool open() const noexcept { return open_.load(std::memory_order_relaxed); }

 private:
  void enqueue(std::shared_ptr<const std::string> event);
  void write_next();
  void on_write(boost::beast::error_code ec, std::size_t bytes);
  void read_and_drop();
  void end();

  boost::beast::tcp_stream stream_;
  std::size_t queue_limit_;
  std::chrono::milliseconds write_timeout_;
  std::shared_ptr<StreamCounters> counters_;
  // on the strand only
  std::shared_ptr<const std::string> writing_;       // the frame being written (null: none)
  std::deque<std::shared_ptr<const std::string>> waiting_;
  std::array<char, 512> discard_{};
  std::atomic<bool> open_{true};
};

}  // namespace regait::web
