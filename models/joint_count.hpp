// How many joints a robot model has: one per VRM I/O register r0..r11. Defined once
// here; evolution::kJointCount and hal::kJointCount are this number.
#pragma once

namespace regait::models {

inline constexpr int kJointCount = 12;

}  // namespace regait::models
