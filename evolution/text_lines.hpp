// Line handling shared by the genome and gait text parsers (internal to evolution/).
#pragma once

#include <cstddef>
#include <string_view>

namespace regait::evolution {

inline std::string_view trim(std::string_view text) noexcept {
  constexpr std::string_view kSpace = " \t\r\n\f\v";
  const std::size_t first = text.find_first_not_of(kSpace);
  if (first == std::string_view::npos) return {};
  const std::size_t last = text.find_last_not_of(kSpace);
  return text.substr(first, last - first + 1);
}

// Calls visit(content, line_number) for every line that is not blank once its '#'
// comment is removed; line numbers are 1-based, content is trimmed.
template <typename Visit>
void for_each_content_line(std::string_view text, Visit&& visit) {
  std::size_t line_number = 0;
  while (!text.empty()) {
    ++line_number;
    const std::size_t newline = text.find('\n');
    std::string_view line = text.substr(0, newline);
    text = newline == std::string_view::npos ? std::string_view{} : text.substr(newline + 1);
    line = trim(line.substr(0, line.find('#')));
    if (!line.empty()) visit(line, line_number);
  }
}

}  // namespace regait::evolution
