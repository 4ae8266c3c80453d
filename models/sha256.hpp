// SHA-256 (FIPS 180-4), used to name model contents and genomes by their bytes.
#pragma once

#include <string>
#include <string_view>

namespace regait::models {

// Lowercase hex digest (64 characters) of `data`.
std::string sha256_hex(std::string_view data);

}  // namespace regait::models
