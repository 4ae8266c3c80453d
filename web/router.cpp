#include "web/router.hpp"

#include <boost/beast/http/field.hpp>
#include <boost/beast/http/status.hpp>
#include <boost/beast/http/verb.hpp>
#include <charconv>
#include <optional>
#include <vector>

#include "web/dashboard_assets.hpp"
#include "web/metrics.hpp"

namespace regait::web {

namespace http = boost::beast::http;
using json = nlohmann::json;

void TokenStore::set(std::string token) {
  std::lock_guard lock(mutex_);
  token_ = std::move(token);
}

bool TokenStore::matches(std::string_view candidate) const {
  std::lock_guard lock(mutex_);
  if (token_.empty()) return false;
  unsigned char differ = candidate.size() == token_.size() ? 0 : 1;
  for (std::size_t i = 0; i < candidate.size(); ++i)
    differ |= static_cast<unsigned char>(candidate[i] ^ token_[i % token_.size()]);
  return differ == 0;
}

namespace {

// A response body. Messages and values may carry bytes of the request that are not UTF-8
// (a path "/\xe7api", a decoded "%ff", a fault string the facade quotes back): they are
// sent as U+FFFD. nlohmann's default is to throw type_error 316, which from inside
// Router::handle's catch escaped the HTTP thread and terminated the daemon on one
// unauthenticated GET (found by fuzz/router_fuzz.cpp; tests/web/router_test.cpp).
std::string json_text(const json& value) { return value.dump(-1, ' ', false, json::error_handler_t::replace); }

}  // namespace

Response error_response(int status, const std::string& code, const std::string& message, unsigned version,
                        bool keep_alive) {
  Response r{static_cast<http::status>(status), version};
  r.set(http::field::content_type, "application/json");
  r.keep_alive(keep_alive);
  r.body() = json_text(json{{"error", code}, {"message", message}}) + "\n";
  r.prepare_payload();
  return r;
}

namespace {

// Beast of Boost 1.74 speaks boost::string_view.
std::string_view std_view(boost::beast::string_view s) { return {s.data(), s.size()}; }

struct Target {
  std::vector<std::string> segments;      // of the path, percent-decoded
  std::map<std::string, std::string> query;  // percent-decoded, '+' as space
};

std::optional<std::string> percent_decode(std::string_view text, bool plus_is_space) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '%') {
      if (i + 2 >= text.size()) return std::nullopt;
      int value = 0;
      const auto [end, ec] = std::from_chars(text.data() + i + 1, text.data() + i + 3, value, 16);
      if (ec != std::errc{} || end != text.data() + i + 3) return std::nullopt;
      out += static_cast<char>(value);
      i += 2;
    } else {
      out += plus_is_space && c == '+' ? ' ' : c;
    }
  }
  return out;
}

std::vector<std::string_view> split(std::string_view text, char separator) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t at = text.find(separator, start);
    parts.push_back(text.substr(start, at == std::string_view::npos ? std::string_view::npos : at - start));
    if (at == std::string_view::npos) return parts;
    start = at + 1;
  }
}

Target parse_target(std::string_view target) {
  const std::size_t question = target.find('?');
  const std::string_view path = target.substr(0, question);
  Target t;
  for (std::string_view segment : split(path, '/')) {
    if (segment.empty()) continue;
    const auto decoded = percent_decode(segment, false);
    if (!decoded) throw ApiError(400, "bad_request", "malformed percent-encoding in the path");
    t.segments.push_back(*decoded);
  }
  if (question == std::string_view::npos) return t;
  for (std::string_view pair : split(target.substr(question + 1), '&')) {
    if (pair.empty()) continue;
    const std::size_t equals = pair.find('=');
    const auto key = percent_decode(pair.substr(0, equals), true);
    const auto value = percent_decode(equals == std::string_view::npos ? "" : pair.substr(equals + 1), true);
    if (!key || !value) throw ApiError(400, "bad_request", "malformed percent-encoding in the query");
    t.query[*key] = *value;
  }
  return t;
}

std::int64_t parse_id(const std::string& text, const char* what) {
  std::int64_t id = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), id);
  if (ec != std::errc{} || end != text.data() + text.size() || id < 1)
    throw ApiError(400, "bad_request", std::string(what) + " id must be a positive integer, got '" + text + "'");
  return id;
}

int query_int(const Target& t, const std::string& name, int fallback, int minimum, int maximum) {
  const auto it = t.query.find(name);
  if (it == t.query.end()) return fallback;
  int value = 0;
  const auto [end, ec] = std::from_chars(it->second.data(), it->second.data() + it->second.size(), value);
  if (ec != std::errc{} || end != it->second.data() + it->second.size() || value < minimum || value > maximum)
    throw ApiError(400, "bad_request",
                   "query parameter " + name + ": expected an integer " + std::to_string(minimum) + ".." +
                       std::to_string(maximum) + ", got '" + it->second + "'");
  return value;
}

int query_limit(const Target& t, int fallback, int maximum) { return query_int(t, "limit", fallback, 1, maximum); }

json parse_body(const Request& request) {
  if (request.body().empty()) throw ApiError(400, "malformed_json", "the request needs a JSON body");
  try {
    return json::parse(request.body());
  } catch (const json::exception& e) {
    // e.g. "[json.exception.parse_error.101] parse error at line 1, column 9: ...", or a
    // number no double holds ("[json.exception.out_of_range.406] number overflow parsing
    // '1e999'"): the client's JSON either way (found by fuzz/router_fuzz.cpp: it was a 500)
    throw ApiError(400, "malformed_json", std::string("request body: ") + e.what());
  }
}

void only_keys(const json& body, std::initializer_list<const char*> keys) {
  if (!body.is_object()) throw ApiError(400, "bad_request", "request body: expected a JSON object, got " + body.dump());
  for (const auto& [key, value] : body.items()) {
    bool known = false;
    for (const char* k : keys) known |= key == k;
    if (!known) throw ApiError(400, "bad_request", "request body: unknown key '" + key + "'");
  }
}

std::string string_field(const json& body, const char* key) {
  const auto it = body.find(key);
  if (it == body.end()) throw ApiError(400, "bad_request", std::string("request body: missing \"") + key + "\"");
  if (!it->is_string())
    throw ApiError(400, "bad_request", std::string("request body: \"") + key + "\": expected a string, got " + it->dump());
  return it->get<std::string>();
}

// The routes: a path pattern ("{}" matches one segment) and the methods it takes.
struct Route {
  std::vector<std::string> pattern;
  std::vector<http::verb> methods;
};

const std::vector<Route>& routes() {
  static const std::vector<Route> table = {
      {{}, {http::verb::get}},
      {{"dashboard.js"}, {http::verb::get}},
      {{"dashboard.css"}, {http::verb::get}},
      {{"api", "stream"}, {http::verb::get}},
      {{"api", "model"}, {http::verb::get}},
      {{"api", "deployments"}, {http::verb::get}},
      {{"api", "odometry"}, {http::verb::get}},
      {{"api", "status"}, {http::verb::get}},
      {{"api", "frame"}, {http::verb::get}},
      {{"api", "controller"}, {http::verb::get, http::verb::put}},
      {{"api", "faults"}, {http::verb::get, http::verb::post}},
      {{"api", "faults", "{}"}, {http::verb::delete_}},
      {{"api", "genomes"}, {http::verb::get}},
      {{"api", "genomes", "{}"}, {http::verb::get}},
      {{"api", "runs"}, {http::verb::get}},
      {{"api", "runs", "{}", "stats"}, {http::verb::get}},
      {{"metrics"}, {http::verb::get}},
  };
  return table;
}

const Route* match(const std::vector<std::string>& segments) {
  for (const Route& route : routes()) {
    if (route.pattern.size() != segments.size()) continue;
    bool same = true;
    for (std::size_t i = 0; i < segments.size() && same; ++i) same = route.pattern[i] == "{}" || route.pattern[i] == segments[i];
    if (same) return &route;
  }
  return nullptr;
}

bool is_mutating(http::verb method) {
  return method == http::verb::put || method == http::verb::post || method == http::verb::delete_;
}

std::string bearer_token(const Request& request) {
  const auto it = request.find(http::field::authorization);
  if (it == request.end()) return "";
  const std::string_view value = std_view(it->value());
  constexpr std::string_view kScheme = "Bearer ";
  if (value.size() <= kScheme.size() || value.substr(0, kScheme.size()) != kScheme) return "";
  return std::string(value.substr(kScheme.size()));
}

}  // namespace

void Router::count(int status) {
  std::lock_guard lock(responses_mutex_);
  ++responses_[status];
}

std::map<int, std::uint64_t> Router::responses() const {
  std::lock_guard lock(responses_mutex_);
  return responses_;
}

Response Router::handle(const Request& request) {
  Response response;
  try {
    response = dispatch(request);
  } catch (const ApiError& e) {
    response = error_response(e.status(), e.code(), e.what(), request.version(), request.keep_alive());
  } catch (const std::exception& e) {
    response = error_response(500, "internal", e.what(), request.version(), request.keep_alive());
  }
  count(response.result_int());
  return response;
}

Response Router::dispatch(const Request& request) {
  const std::string_view request_target = std_view(request.target());
  const Target target = parse_target(request_target);
  const Route* route = match(target.segments);
  if (!route) throw ApiError(404, "not_found", "no route " + std::string(request_target.substr(0, request_target.find('?'))));
  const http::verb method = request.method();
  bool allowed = false;
  std::string allow;
  for (http::verb m : route->methods) {
    allowed |= m == method;
    allow += (allow.empty() ? "" : ", ") + std::string(std_view(http::to_string(m)));
  }
  if (!allowed) {
    Response r = error_response(405, "method_not_allowed",
                                std::string(std_view(request.method_string())) + " is not allowed on " +
                                    std::string(request_target.substr(0, request_target.find('?'))) + " (allowed: " + allow + ")",
                                request.version(), request.keep_alive());
    r.set(http::field::allow, allow);
    return r;
  }
  if (is_mutating(method) && !token_.matches(bearer_token(request))) {
    Response r = error_response(401, "unauthorized",
                                request.find(http::field::authorization) == request.end()
                                    ? "this call needs an Authorization: Bearer <token> header"
                                    : "wrong bearer token",
                                request.version(), request.keep_alive());
    r.set(http::field::www_authenticate, "Bearer realm=\"regait\"");
    return r;
  }

  const auto& s = target.segments;
  Response r{http::status::ok, request.version()};
  r.keep_alive(request.keep_alive());
  r.set(http::field::content_type, "application/json");
  r.set(http::field::cache_control, "no-store");
  json body;
  if (s.empty() || s[0] == "dashboard.js" || s[0] == "dashboard.css") {
    // The dashboard (web/dashboard/), compiled in. Revalidated by its build's tag, so a
    // phone on a slow link fetches the bundle once per build.
    const std::string tag = "\"" + std::string(dashboard_tag()) + "\"";
    r.set(http::field::cache_control, "no-cache");
    r.set(http::field::etag, tag);
    const auto match = request.find(http::field::if_none_match);
    if (match != request.end() && std_view(match->value()) == tag) {
      r.result(http::status::not_modified);
      r.prepare_payload();
      return r;
    }
    if (s.empty()) {
      r.set(http::field::content_type, "text/html; charset=utf-8");
      r.body() = std::string(dashboard_html());
    } else if (s[0] == "dashboard.js") {
      r.set(http::field::content_type, "text/javascript; charset=utf-8");
      r.body() = std::string(dashboard_js());
    } else {
      r.set(http::field::content_type, "text/css; charset=utf-8");
      r.body() = std::string(dashboard_css());
    }
    r.prepare_payload();
    return r;
  } else if (s[0] == "metrics") {
    r.set(http::field::content_type, kMetricsContentType);
    r.body() = render_metrics(daemon_.metrics(), responses(), connection_stats_ ? connection_stats_() : ConnectionStats{},
                              stream_stats_ ? stream_stats_() : StreamStats{});
    r.prepare_payload();
    return r;
  } else if (s[1] == "stream") {
    // The server's HTTP sessions hand this request's connection to the push channel
    // before it gets here (web/http_session.cpp); a router alone cannot stream.
    throw ApiError(400, "bad_request", "/api/stream is a server-sent event stream: open it with an EventSource");
  } else if (s[1] == "model") {
    body = daemon_.model();
  } else if (s[1] == "deployments") {
    body = daemon_.deployments(query_limit(target, 50, 1000));
  } else if (s[1] == "odometry") {
    body = daemon_.odometry_history(query_int(target, "seconds", 300, 1, 400));
  } else if (s[1] == "status") {
    body = daemon_.status();
  } else if (s[1] == "frame") {
    body = daemon_.frame();
  } else if (s[1] == "controller") {
    if (method == http::verb::get) {
      body = daemon_.controller();
    } else {
      const json request_body = parse_body(request);
      only_keys(request_body, {"genome"});
      body = daemon_.deploy(string_field(request_body, "genome"));
    }
  } else if (s[1] == "faults" && s.size() == 2) {
    if (method == http::verb::get) {
      body = daemon_.faults(query_limit(target, 100, 10000));
    } else {
      const json request_body = parse_body(request);
      only_keys(request_body, {"joint", "target", "kind", "params"});
      if (request_body.contains("joint") == request_body.contains("target"))
        throw ApiError(400, "bad_request", "request body: give \"joint\" (or \"target\" for a sensor channel), once");
      const std::string where = request_body.contains("joint") ? "joint" : "target";
      std::vector<double> params;
      if (const auto it = request_body.find("params"); it != request_body.end()) {
        if (!it->is_array()) throw ApiError(400, "bad_request", "request body: \"params\": expected an array of numbers, got " + it->dump());
        for (const json& p : *it) {
          if (!p.is_number()) throw ApiError(400, "bad_request", "request body: \"params\": expected numbers, got " + p.dump());
          params.push_back(p.get<double>());
        }
      }
      body = daemon_.inject(string_field(request_body, where.c_str()), string_field(request_body, "kind"), params);
      r.result(http::status::created);
    }
  } else if (s[1] == "faults") {
    body = daemon_.clear_fault(parse_id(s[2], "fault event"));
  } else if (s[1] == "genomes" && s.size() == 2) {
    const auto faults = target.query.find("faults");
    body = daemon_.genomes(faults == target.query.end() ? "" : faults->second, query_limit(target, 10, 1000));
  } else if (s[1] == "genomes") {
    body = daemon_.genome(s[2]);
  } else if (s[1] == "runs" && s.size() == 2) {
    body = daemon_.runs(query_limit(target, 100, 10000));
  } else {
    body = daemon_.run_stats(parse_id(s[2], "run"));
  }
  r.body() = json_text(body) + "\n";
  r.prepare_payload();
  return r;
}

}  // namespace regait::web
