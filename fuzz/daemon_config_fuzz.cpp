// The daemon configuration (daemon/daemon_config.hpp) from arbitrary text, as
// load_daemon_config reads a file: JSON that does not parse is json::parse_error (which
// load_daemon_config turns into a DaemonConfigError naming the file), a bad value
// DaemonConfigError naming the field; nothing else escapes. An accepted configuration
// round-trips through to_json.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string_view>

#include "base/log.hpp"
#include "daemon/daemon_config.hpp"
#include "fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace regait::daemon;
  using json = nlohmann::json;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  json document;
  try {
    document = json::parse(text);
  } catch (const json::parse_error&) {
    return 0;
  }
  try {
    const DaemonConfig config = daemon_config_from_json(document);
    const json written = to_json(config);
    FUZZ_CHECK(to_json(daemon_config_from_json(written)) == written);
  } catch (const DaemonConfigError&) {
    // refused, naming the field
  }
  return 0;
}
