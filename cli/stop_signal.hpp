// Ctrl-C (SIGINT) and SIGTERM during a long command: the first asks its loop to stop
// cleanly and keep what it has; a second one ends the process the usual way (where the
// command wants it so).
#pragma once

#include <csignal>

namespace regait::cli {

// The signal that asked to stop (SIGINT or SIGTERM), 0 if none since the last clear.
int stop_signal() noexcept;
void clear_stop_signal() noexcept;

// While alive: SIGINT and SIGTERM set stop_signal(); with `second_ends_process` only
// the first of each does (SA_RESETHAND), else every one. The previous handlers come
// back at destruction. Clears stop_signal() when made.
class CatchStopSignals {
 public:
  explicit CatchStopSignals(bool second_ends_process = true);
  ~CatchStopSignals();
  CatchStopSignals(const CatchStopSignals&) = delete;
  CatchStopSignals& operator=(const CatchStopSignals&) = delete;

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

}  // namespace regait::cli
