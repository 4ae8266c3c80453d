// The daemon configuration (daemon/daemon_config.hpp) from arbitrary text, through
// load_daemon_config itself (the input is a memory file, /proc/self/fd/N): a file that
// does not parse or has a bad value is refused with DaemonConfigError naming the file
// (and the field), nothing else escapes. An accepted configuration round-trips through
// to_json.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "daemon/daemon_config.hpp"
#include "fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace regait::daemon;
  using json = nlohmann::json;
  static const int fd = ::memfd_create("daemon_config_fuzz", 0);
  static const std::string path = "/proc/self/fd/" + std::to_string(fd);
  FUZZ_CHECK(fd >= 0);
  FUZZ_CHECK(::ftruncate(fd, 0) == 0);
  FUZZ_CHECK(::pwrite(fd, data, size, 0) == static_cast<ssize_t>(size));
  try {
    const DaemonConfig config = load_daemon_config(path);
    const json written = to_json(config);
    FUZZ_CHECK(to_json(daemon_config_from_json(written)) == written);
  } catch (const DaemonConfigError& e) {
    FUZZ_CHECK(std::string(e.what()).rfind(path + ": ", 0) == 0);  // names the file
  }
  return 0;
}
