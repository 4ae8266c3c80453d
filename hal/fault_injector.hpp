// Faults put on the robot by hand, for trials and demonstrations: the simulated twin
// takes them into its body (SimHal); a bus emulator can too. The runtime (supervisor,
// API) reaches injection only through this interface: a backend without it (real
// servos) has none, and the daemon refuses injections with a clear message.
#pragma once

#include "models/fault_set.hpp"

namespace regait::hal {

class FaultInjector {
 public:
  virtual ~FaultInjector() = default;
  // Any thread. Validated against the body and the faults already injected (throws
  // models::FaultError, nothing changes); takes effect between two ticks.
  virtual void inject(const models::FaultSet& faults) = 0;
  virtual void clear(const models::FaultSet& faults) = 0;
  // The faults injected and not cleared.
  virtual models::FaultSet injected() const = 0;
};

}  // namespace regait::hal
