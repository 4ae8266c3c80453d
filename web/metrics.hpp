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

// `api_responses`: responses the API has sent, by HTTP status.
std::string render_metrics(const MetricsSnapshot& daemon, const std::map<int, std::uint64_t>& api_responses);

}  // namespace regait::web
