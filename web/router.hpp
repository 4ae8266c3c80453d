// The REST handlers (docs/api.md): one request in, one response out, no I/O of its own.
// Routes are matched on the path first (404 if none), then the method (405 with an
// Allow header), then mutating methods need the bearer token (401), then the body is
// parsed (400 naming the problem). Every error body is {"error": code, "message": text}.
#pragma once

#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "web/daemon_facade.hpp"
#include "web/metrics.hpp"

namespace regait::web {

using Request = boost::beast::http::request<boost::beast::http::string_body>;
using Response = boost::beast::http::response<boost::beast::http::string_body>;

// The bearer token mutating calls need; replaced by ApiServer::reload from any thread.
class TokenStore {
 public:
  explicit TokenStore(std::string token) : token_(std::move(token)) {}
  void set(std::string token);
  // Compares in time independent of where the strings first differ.
  bool matches(std::string_view candidate) const;

 private:
  mutable std::mutex mutex_;
  std::string token_;
};

// A response carrying {"error": code, "message": message} with `status`.
Response error_response(int status, const std::string& code, const std::string& message, unsigned version,
                        bool keep_alive);

class Router {
 public:
  Router(DaemonFacade& daemon, const TokenStore& token) : daemon_(daemon), token_(token) {}

  Response handle(const Request& request);
  // Counts a response sent (also those the session makes itself: 413, 431).
  void count(int status);
  std::map<int, std::uint64_t> responses() const;
  // Where /metrics reads the server's connection counters (web/connections.hpp); set
  // once before serving. Without it they are 0.
  void set_connection_stats(std::function<ConnectionStats()> source) { connection_stats_ = std::move(source); }
  // The same for the push channel's counters (web/stream_hub.hpp).
  void set_stream_stats(std::function<StreamStats()> source) { stream_stats_ = std::move(source); }

 private:
  Response dispatch(const Request& request);

  DaemonFacade& daemon_;
  const TokenStore& token_;
  mutable std::mutex responses_mutex_;
  std::map<int, std::uint64_t> responses_;
  std::function<ConnectionStats()> connection_stats_;
  std::function<StreamStats()> stream_stats_;
};

}  // namespace regait::web
