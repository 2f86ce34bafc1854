// The health check at the end of each step (the per-body pass flags each
// body; the first flagged, lowest slot, stops the run), and the message a
// failing step gives, naming the particle and what it overlaps most.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/dem/state/world_state.h"
#include "core/parallel/executor.h"

namespace ustir::core {

// Health flags, by priority.
enum class Fault : std::uint8_t { kNone, kNotFinite, kSpeed, kOverlap };

// What the per-body pass found in one of its ranges: counts, the deepest
// overlap (m) and the first faulting body.
struct RangeSummary {
  std::size_t wall_contacts = 0;
  double worst = 0.0;
  Fault fault = Fault::kNone;
  std::size_t fault_body = 0;
  double fault_overlap = 0.0;
};

// The faulting body's message, after the contacts of this step are placed
// per body: pair range r (pairs from pair_split[r]) wrote its contacts
// from index pair_split[r] to range_end[r] (WorldState::contacts).
std::string describeFault(Executor& ex, WorldState& w, const std::vector<std::size_t>& pair_split,
                          const std::vector<std::size_t>& range_end, std::size_t body, Fault f,
                          double overlap);

}  // namespace ustir::core
