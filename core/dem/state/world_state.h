// WorldState: everything a World holds, as plain state that the stages of
// the step read and write (integrate/, neighbor/, contact/, walls/), and
// the virtual step() that each compiled combination of shape model and
// contact terms implements (step/engine.h). Private to core/dem: include
// world.h instead.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/scene.h"
#include "core/dem/state/bodies.h"
#include "core/dem/state/grain_model.h"
#include "core/dem/state/pair_list.h"
#include "core/dem/state/pair_params.h"
#include "core/dem/state/spheres.h"
#include "core/dem/state/wall_candidates.h"
#include "core/dem/state/wall_state.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"

namespace ustir::core {

class WorldState {
 public:
  explicit WorldState(const SceneDef& scene);
  virtual ~WorldState() = default;

  virtual Status step(Executor& ex, std::int64_t steps, const std::atomic<bool>* cancel) = 0;
  // The compiled combination, e.g. "ellipsoid + hertz + mindlin + rolling".
  virtual std::string description() const = 0;

  void addBodies(std::span<const ParticleState> particles);
  // The checkpoint format (step/checkpoint.cc).
  void serialize(std::vector<std::uint8_t>& out) const;
  Status deserialize(const std::vector<std::uint8_t>& in);

  int bodyCount() const { return static_cast<int>(bodies.size()); }
  // The slot (index into the body arrays) of particle `id` (its index in
  // the World: the order it was added in).
  std::size_t slotOf(int id) const {
    return static_cast<std::size_t>(bodies.slot_of[static_cast<std::size_t>(id)]);
  }
  // Memory held (capacity, bytes), the compiled engine's scratch included:
  std::size_t bodyBytes() const;                     // per-body and per-sphere arrays
  std::size_t pairBytes() const;                     // pair lists, contact lists, wall candidates
  virtual std::size_t bodyScratchBytes() const = 0;  // per body or sphere, kept between steps
  virtual std::size_t pairScratchBytes() const = 0;  // growing with the pairs

  SceneDef scene;
  GrainModel grain;
  double dt = 0;    // s
  double skin = 0;  // m
  // The overlap a step may reach, over the minor semi-axis: the scene's
  // health.max_overlap_fraction unless raised (World::setOverlapLimit).
  double overlap_limit_fraction = 0;
  // The contact law's gate (contact/contact_law.h): a new contact acts from
  // a gap below gate_margin (m) on, (1/2) kGateSpeed dt, which covers the
  // window's reach |w| dt/2 for approach speeds up to kGateSpeed (m/s); a
  // faster contact's window is counted from the margin on. The lists are
  // built for a margin list_margin >= gate_margin (m), beyond the skin.
  static constexpr double kGateSpeed = 10.0;
  double gate_margin = 0;
  double list_margin = 0;
  PairParams pp, pw;

  Bodies bodies;
  Spheres spheres;
  PairList pairs;
  ContactList contacts;
  WallCandidates cands;
  // The lists before last, whose storage the next rebuild writes into (the
  // fields a rebuild's history carry reads; the rest moves over).
  PairList spare_pairs;
  WallCandidates spare_cands;
  WallState walls;

  double t = 0;
  std::int64_t step_count = 0;
  bool primed = false;  // the sums hold the forces of the current state
  bool need_rebuild = true;
  bool restored = false;  // deserialized: derived state to recompute
  WorldStats stats;
};

std::unique_ptr<WorldState> makeEngine(const SceneDef& scene);

}  // namespace ustir::core
