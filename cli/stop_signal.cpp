#include "cli/stop_signal.hpp"

#include <atomic>

namespace regait::cli {
namespace {

std::atomic<int> g_stop_signal{0};

extern "C" void on_stop_signal(int signal) { g_stop_signal.store(signal); }

}  // namespace

int stop_signal() noexcept { return g_stop_signal.load(); }
void clear_stop_signal() noexcept { g_stop_signal.store(0); }

CatchStopSignals::CatchStopSignals(bool second_ends_process) {
  clear_stop_signal();
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  action.sa_flags = second_ends_process ? SA_RESETHAND : 0;  // SA_RESETHAND: a second signal is the default action
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, &old_int_);
  sigaction(SIGTERM, &action, &old_term_);
}

CatchStopSignals::~CatchStopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

}  // namespace regait::cli
