// FaultSet::parse (models/fault_set.hpp), the --faults and API body-condition string
// ("knee_l:locked@120;ankle_pitch_r:weak@0.4"), on arbitrary text: it returns a set or
// throws FaultError, nothing else. An accepted set is canonical: parse(to_string())
// and from_json(to_json()) give it back; applied to elvina it fits or FaultError says why.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string_view>

#include "fuzz/fuzz_check.hpp"
#include "models/fault_set.hpp"
#include "models/faults.hpp"
#include "models/robot_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace regait::models;
  static const std::shared_ptr<const RobotModel> elvina = load_model_file(REGAIT_MODEL_FILE);
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  FaultSet set;
  try {
    set = FaultSet::parse(text);
  } catch (const FaultError&) {
    return 0;  // refused, naming the entry
  }
  const std::string canonical = set.to_string();
  FUZZ_CHECK(FaultSet::parse(canonical) == set);
  FUZZ_CHECK(FaultSet::parse(canonical).to_string() == canonical);
  FUZZ_CHECK(FaultSet::from_json(set.to_json()) == set);
  try {
    const RobotModel damaged = apply(*elvina, set);
    FUZZ_CHECK(damaged.faults == set);
  } catch (const FaultError&) {
    // a target elvina does not have, or a parameter out of its range there
  }
  return 0;
}
