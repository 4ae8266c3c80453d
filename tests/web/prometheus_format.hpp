// A checker of the Prometheus text exposition format 0.0.4, strict enough for tests:
// every sample belongs to a family announced by HELP and TYPE lines before it; counter
// names end in _total; a histogram has cumulative _bucket{le=...} samples in ascending
// le order ending with +Inf, and _sum and _count, with _count equal to the +Inf bucket.
#pragma once

#include <cmath>
#include <map>
// GCC 12 warns of maybe-uninitialized state inside libstdc++'s <regex> under the
// sanitizers (a false positive in the library's own code).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <regex>
#pragma GCC diagnostic pop
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace api_test {

struct Exposition {
  std::map<std::string, std::string> types;    // family -> counter, gauge, histogram, ...
  std::map<std::string, double> samples;       // "name{labels}" as written -> value
  std::vector<std::string> problems;           // empty: the text follows the rules
  double value(const std::string& series) const {
    const auto it = samples.find(series);
    return it == samples.end() ? std::nan("") : it->second;
  }
};

inline double parse_sample_value(const std::string& text) {
  if (text == "+Inf") return INFINITY;
  if (text == "-Inf") return -INFINITY;
  if (text == "NaN") return NAN;
  std::size_t used = 0;
  const double v = std::stod(text, &used);
  if (used != text.size()) throw std::invalid_argument(text);
  return v;
}

inline Exposition parse_exposition(const std::string& text) {
  Exposition e;
  std::set<std::string> helped;
  const std::regex help(R"(# HELP ([a-zA-Z_:][a-zA-Z0-9_:]*) .+)");
  const std::regex type(R"(# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|histogram|summary|untyped))");
  const std::regex sample(R"(([a-zA-Z_:][a-zA-Z0-9_:]*)(\{((?:[a-zA-Z_][a-zA-Z0-9_]*="(?:[^"\\]|\\.)*",?)*)\})? (\S+))");
  struct Histogram {
    std::vector<std::pair<double, double>> buckets;  // (le, cumulative count)
    bool sum = false;
    double count = NAN;
  };
  std::map<std::string, Histogram> histograms;
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  if (text.empty() || text.back() != '\n') e.problems.push_back("the text does not end with a newline");
  while (std::getline(lines, line)) {
    ++number;
    const std::string where = "line " + std::to_string(number) + " '" + line + "': ";
    std::smatch m;
    if (line.empty()) continue;
    if (std::regex_match(line, m, help)) {
      helped.insert(m[1]);
      continue;
    }
    if (std::regex_match(line, m, type)) {
      if (!helped.count(m[1])) e.problems.push_back(where + "TYPE before HELP");
      if (e.types.count(m[1])) e.problems.push_back(where + "second TYPE line");
      e.types[m[1]] = m[2];
      if (m[2] == "counter" && !std::string(m[1]).ends_with("_total"))
        e.problems.push_back(where + "a counter's name must end in _total");
      continue;
    }
    if (line[0] == '#') {
      e.problems.push_back(where + "unknown comment line");
      continue;
    }
    if (!std::regex_match(line, m, sample)) {
      e.problems.push_back(where + "not a sample line");
      continue;
    }
    const std::string name = m[1];
    double value = 0;
    try {
      value = parse_sample_value(m[4]);
    } catch (const std::exception&) {
      e.problems.push_back(where + "bad value");
      continue;
    }
    const std::string series = name + (m[2].matched ? std::string(m[2]) : "");
    if (e.samples.count(series)) e.problems.push_back(where + "duplicate series");
    e.samples[series] = value;
    std::string family = name;
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string s = suffix;
      if (name.ends_with(s) && e.types.count(name.substr(0, name.size() - s.size())) &&
          e.types[name.substr(0, name.size() - s.size())] == "histogram") {
        family = name.substr(0, name.size() - s.size());
        Histogram& h = histograms[family];
        if (s == "_bucket") {
          std::smatch le;
          const std::string labels = m[3];
          if (!std::regex_search(labels, le, std::regex(R"(le="([^"]*)\")"))) {
            e.problems.push_back(where + "a bucket without le");
          } else {
            h.buckets.emplace_back(parse_sample_value(le[1]), value);
          }
        } else if (s == "_sum") {
          h.sum = true;
        } else {
          h.count = value;
        }
      }
    }
    if (!e.types.count(family)) e.problems.push_back(where + "sample before its TYPE line");
    if (e.types.count(family) && e.types[family] == "counter" && value < 0) e.problems.push_back(where + "negative counter");
  }
  for (const auto& [family, h] : histograms) {
    if (h.buckets.empty() || !std::isinf(h.buckets.back().first)) e.problems.push_back(family + ": no +Inf bucket last");
    for (std::size_t i = 1; i < h.buckets.size(); ++i) {
      if (!(h.buckets[i].first > h.buckets[i - 1].first)) e.problems.push_back(family + ": le not ascending");
      if (h.buckets[i].second < h.buckets[i - 1].second) e.problems.push_back(family + ": buckets not cumulative");
    }
    if (!h.sum) e.problems.push_back(family + ": no _sum");
    if (h.buckets.empty() || h.count != h.buckets.back().second) e.problems.push_back(family + ": _count differs from the +Inf bucket");
  }
  return e;
}

}  // namespace api_test
