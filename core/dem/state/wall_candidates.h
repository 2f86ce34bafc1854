// Per sphere, the walls found near it at the last rebuild of the lists
// (walls/wall_candidates.h), and the history of those in contact.
#pragma once

#include <cstdint>
#include <vector>

#include "core/dem/state/pair_list.h"
#include "core/dem/types.h"

namespace ustir::core {

struct WallCandidates {
  std::vector<std::int32_t> offset;  // CSR by sphere
  std::vector<std::int16_t> wall;
  // 1 while the candidate may have a history or R* (it touched at the last
  // step, or a checkpoint's restore does not know).
  std::vector<std::uint8_t> touching;
  // Those candidates in order, each with its tangential history and, for
  // an ellipsoid, the R* in use. A few in a hundred candidates touch: the
  // per-body pass reads and writes these in order, where a per-candidate
  // array of histories would cost a cache line from memory per touching
  // candidate.
  struct History {
    Vec3 delta_t = Vec3::Zero();  // m
    double h_n = kNewContact;     // normal history (m/s), state/pair_list.h
    double d_n = 0.0;             // signed overlap at the last step (m)
    double R_used = 0.0;          // m; ellipsoids only
    std::int32_t candidate = 0;
  };
  std::vector<History> touched;
  // Blades: the candidate is proven apart while the blade's turned angle
  // stays below this (rad); 0 = test it (walls/wall_forces.h).
  std::vector<double> wake;
};

}  // namespace ustir::core
