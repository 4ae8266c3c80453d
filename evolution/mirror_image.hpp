// The mirror image of a genome (docs/decisions.md, "Mirror images"): the genome that,
// on the mirrored body, walks the mirror image of the genome's gait.
//
// With the mirror on, the controller runs the program twice per transition: on the state
// at clock phase p for the primary (left) joints, and on the mirrored state at p + pi,
// each other joint taking what that run computes for its partner. The same program with
// its clock half a cycle ahead (r24 = -sin p, r25 = -cos p) therefore computes, at every
// transition, the mirror image of what the genome computes: started from a symmetric
// pose on the mirrored body (every fault moved to the other side), it does what the
// genome does on its own body, left and right exchanged. A walker evolved for a left
// knee is a walker for the right knee, without evolving.
//
// The genome form has no constants and the clock registers are read-only, so each read
// of r24 or r25 becomes a read of a work register that holds the negated clock, made just
// before it ("w = r24 - r24; w = w - r24"), in a register whose value there is never
// read again (it is written first, or it is a mirrored joint's, whose result the
// controller ignores).
#pragma once

#include <optional>

#include "evolution/controller.hpp"
#include "evolution/genome.hpp"

namespace regait::evolution {

// The mirror image of `genome` for a controller with `layout`'s pairing (its primary
// joints' work registers are outputs, the others' are not). Empty when no register is
// free where a clock register is read, or when the image would exceed kMaxGenomeLength.
// A genome that never reads the clock is its own mirror image (returned unchanged); the
// image of an image is the genome it was made from (its negations taken out again).
std::optional<Genome> mirror_image(const Genome& genome, const JointLayout& layout);

}  // namespace regait::evolution
