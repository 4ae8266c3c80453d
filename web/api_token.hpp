// The bearer token mutating API calls need: the first line of a file. A missing default
// token file is generated: 32 random bytes from /dev/urandom as 64 hex characters,
// mode 0600.
#pragma once

#include <stdexcept>
#include <string>

namespace regait::web {

class TokenError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The token in `path` (surrounding white space dropped). If the file is missing and
// `create_if_missing`, writes a new one first. Throws TokenError naming the file.
std::string load_token(const std::string& path, bool create_if_missing);

}  // namespace regait::web
