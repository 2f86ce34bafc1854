// Bodies sorted along a Morton (Z-order) curve through their centres, so
// that a body's neighbours sit near it in memory: the pair pass and the
// per-body pass then read a few nearby stretches of the arrays rather than
// all of them (a stirred bed loses the pour's order within a few
// revolutions, and at 50,000 grains the arrays outgrow the caches).
#pragma once

#include <cstddef>

#include "core/dem/state/bodies.h"
#include "core/dem/state/pair_list.h"
#include "core/dem/state/spheres.h"
#include "core/dem/state/wall_candidates.h"

namespace ustir::core {

// Reorders the slots of every per-body array of `b` and per-sphere array
// of `sp` (per spheres a body). Ties and lost bodies (last) keep slot
// order: a function of the state alone. The lists stay in the old slots
// until the rebuild this forces (b.sphere_was maps them). Returns whether
// any body moved (then the lists must be rebuilt).
bool reorderBodies(Bodies& b, Spheres& sp, std::size_t per, const PairList& pairs,
                   const WallCandidates& cands);

}  // namespace ustir::core
