// Structured, leveled logging to stderr, one line per event, logfmt style:
//   level=info event=evolve.start seed=1 threads=2
// Under systemd (JOURNAL_STREAM set) each line starts with its syslog priority <N>
// so journald files it at the right level. Not for the control tick's hot path.
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace regait::log {

enum class Level { debug = 0, info = 1, warn = 2, error = 3 };

void set_level(Level level);
Level level();
Level level_from_string(std::string_view name);  // throws std::invalid_argument

using Field = std::pair<std::string_view, std::string>;
void write(Level level, std::string_view event, std::initializer_list<Field> fields = {});

inline void debug(std::string_view e, std::initializer_list<Field> f = {}) { write(Level::debug, e, f); }
inline void info(std::string_view e, std::initializer_list<Field> f = {}) { write(Level::info, e, f); }
inline void warn(std::string_view e, std::initializer_list<Field> f = {}) { write(Level::warn, e, f); }
inline void error(std::string_view e, std::initializer_list<Field> f = {}) { write(Level::error, e, f); }

// `value` with `digits` digits after the point ("%.*f"): a field's number, a progress line's.
std::string fixed(double value, int digits);

}  // namespace regait::log
