#include "base/log.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

namespace regait::log {

std::string fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

namespace {
std::atomic<Level> g_level{Level::info};
std::mutex g_write_mutex;

constexpr const char* kNames[] = {"debug", "info", "warn", "error"};
constexpr int kSyslogPriority[] = {7, 6, 4, 3};

// Quotes values that logfmt readers would otherwise split.
std::string quoted(const std::string& value) {
  if (!value.empty() && value.find_first_of(" \"=\t\n") == std::string::npos) return value;
  std::string out = "\"";
  for (char c : value) {
    if (c == '"' || c == '\\') out += '\\';
    out += c == '\n' ? ' ' : c;
  }
  return out + "\"";
}
}  // namespace

void set_level(Level level) { g_level = level; }
Level level() { return g_level; }

Level level_from_string(std::string_view name) {
  for (int i = 0; i < 4; ++i)
    if (name == kNames[i]) return static_cast<Level>(i);
  throw std::invalid_argument("unknown log level '" + std::string(name) +
                              "' (expected debug, info, warn or error)");
}

void write(Level level, std::string_view event, std::initializer_list<Field> fields) {
  if (level < g_level.load(std::memory_order_relaxed)) return;
  static const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
  const int index = static_cast<int>(level);
  std::string line;
  if (journal) line += "<" + std::to_string(kSyslogPriority[index]) + ">";
  line += "level=";
  line += kNames[index];
  line += " event=";
  line += event;
  for (const auto& [key, value] : fields) {
    line += ' ';
    line += key;
    line += '=';
    line += quoted(value);
  }
  line += '\n';
  std::lock_guard lock(g_write_mutex);
  std::fputs(line.c_str(), stderr);
}

}  // namespace regait::log
