#include "evolution/text_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace regait::evolution {
namespace {

std::string errno_text(int error) { return std::strerror(error); }

// Writes all of `text` to a new file and flushes it to the disk; "" or what failed.
std::string write_durably(const std::string& path, std::string_view text) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return "cannot create '" + path + "': " + errno_text(errno);
  std::size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      return "cannot write '" + path + "': " + errno_text(error);
    }
    written += static_cast<std::size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_error = errno;
  if (::close(fd) != 0 || !synced) return "cannot write '" + path + "': " + errno_text(synced ? errno : sync_error);
  return "";
}

// A name no other writer (thread or process) uses at the same time, in the same folder
// as `path` so that rename() is atomic.
std::string temporary_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  return path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
}

}  // namespace

std::string replace_file_durably(const std::string& path, std::string_view text) {
  const std::string temporary = temporary_name(path);
  if (std::string error = write_durably(temporary, text); !error.empty()) {
    ::unlink(temporary.c_str());
    return error;
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    return "cannot rename '" + temporary + "' to '" + path + "': " + errno_text(error);
  }
  return "";
}

}  // namespace regait::evolution
