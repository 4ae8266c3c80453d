// /metrics: the Prometheus text exposition format 0.0.4. Every family has HELP and TYPE
// lines; counters end in _total; durations are in seconds (the Prometheus convention),
// temperatures in °C; the tick histogram's buckets are cumulative and end with +Inf.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "web/daemon_facade.hpp"

namespace regait::web {

inline constexpr const char* kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

// The API server's own connections (web/connections.hpp).
struct ConnectionStats {
  std::uint64_t open = 0;      // now
  std::uint64_t accepted = 0;  // since start
  std::uint64_t evicted = 0;   // dropped to make room for a newer connection
  std::uint64_t refused = 0;   // closed at once: every open connection was busy
  std::uint64_t timeouts = 0;  // closed because the header or the request was not complete in time
};

// The push channel, GET /api/stream (web/stream_hub.hpp).
struct StreamStats {
  std::uint64_t clients = 0;    // now
  std::uint64_t accepted = 0;   // since start
  std::uint64_t refused = 0;    // answered 503: api.stream_max_clients reached
  std::uint64_t sent = 0;       // frames written, all clients
  std::uint64_t dropped = 0;    // frames a slow reader's full queue dropped
  std::uint64_t timeouts = 0;   // clients closed for a write not done within api.request_timeout_s
  std::uint64_t published = 0;  // frames rendered
};

// `api_responses`: responses the API has sent, by HTTP status.
std::string render_metrics(const MetricsSnapshot& daemon, const std::map<int, std::uint64_t>& api_responses,
                           const ConnectionStats& connections = {}, const StreamStats& stream = {});

}  // namespace regait::web
