// Process identity for runs: a pid alone is reused after a reboot or wrap-around, so a
// run also stores a marker "<boot id>/<start time>" that names one process of one boot.
#pragma once

#include <optional>
#include <string>
#include <sys/types.h>

namespace regait::storage {

// "<boot_id>/<start ticks>": /proc/sys/kernel/random/boot_id and field 22 of
// /proc/<pid>/stat (clock ticks since boot). nullopt if /proc cannot tell (no
// such process, or no /proc).
std::optional<std::string> process_start_marker(pid_t pid);

// Whether the process that recorded (pid, marker) may still be running. Dead:
// kill(pid, 0) fails with ESRCH, the process is a zombie, or /proc shows another
// start time or another boot. When /proc cannot be read and the pid exists, the
// answer is "alive" (a live run must never be marked crashed).
bool process_may_be_alive(pid_t pid, const std::optional<std::string>& marker);

}  // namespace regait::storage
