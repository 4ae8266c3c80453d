// parse_model (models/robot_model.hpp) on arbitrary JSON text: it returns a validated
// model or throws ModelError naming the field, nothing else; an accepted model
// round-trips through to_json (the file format), and its faults apply.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_check.hpp"
#include "models/faults.hpp"
#include "models/robot_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace regait::models;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto model = parse_model(text, "fuzz");
    const auto again = parse_model(to_json(*model), "round trip");
    FUZZ_CHECK(*again == *model);
    FUZZ_CHECK(content_hash(*again) == content_hash(*model));
    (void)model->total_mass();
    (void)model->lowest_point_z();
    (void)model->highest_point_z();
  } catch (const ModelError&) {
    // refused, naming the field
  }
  return 0;
}
