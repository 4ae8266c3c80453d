// Writing a text file so that readers see the old contents or the new, never a part:
// shared by the genome and gait writers (internal to evolution/).
#pragma once

#include <string>
#include <string_view>

namespace regait::evolution {

// Writes `text` to a temporary file beside `path`, flushes it to the disk and renames it
// over `path`. Returns "" on success, else what failed, naming the file (the temporary
// is removed).
std::string replace_file_durably(const std::string& path, std::string_view text);

}  // namespace regait::evolution
