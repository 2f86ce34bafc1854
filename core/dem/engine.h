// EngineBase: the state a World holds, in structure-of-arrays form, and the
// virtual step() that each compiled combination of shape model and contact
// terms implements (engine.cc). Private to core/dem: include world.h instead.
//
// The step in detail (all in engine.cc):
//   1. kickDrift    v += a dt/2, L += T dt/2; x += v dt; free rotation in
//                   closed form for a symmetric top (I_y = I_z), else by the
//                   symmetric splitting of Dullweber, Leimkuhler & McLachlan
//                   (J. Chem. Phys. 107, 5840, 1997); particles leaving the
//                   domain are parked and counted lost
//      reorder      at the first step and every scene.reorder_steps steps:
//                   bodies sorted along a Morton curve through their
//                   centres (id_of / slot_of map particle ids to slots),
//                   which forces a rebuild
//   2. neighbours   rebuild cell + Verlet lists when a pair or a wall the
//                   lists lack may touch (listsStale: searched for around
//                   the spheres that moved more than half the skin), or
//                   a sphere moved four skins; history carried over by
//                   (i, j) key
//   3. pairForces   parallel over pair ranges, range r the pairs listed
//                   under body range r's spheres: geometry kernel ->
//                   ContactGeometry -> ContactLaw; each pair updates its own
//                   history and adds its force and torques to its two
//                   bodies in pair order (a body that an earlier range's
//                   pairs reach too: kept for stage 4, in pair order)
//   4. bodyKick     parallel over body ranges of about equal work: the
//                   kept sums of the shared bodies, range by range; wall
//                   contacts and rolling torque,
//                   v += a dt/2, L += T dt/2; health flags
//   5. health       the first flagged body (lowest slot) stops the run,
//                   named by its particle id
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/contact_law.h"
#include "core/dem/scene.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"

namespace ustir::core {

// Verlet pair list over "spheres" (a body's bounding sphere, or one sphere
// of a clump), sorted by (a, b) with a < b, plus per-pair history.
struct PairList {
  std::vector<std::int32_t> a, b;
  std::vector<std::int32_t> first_offset;  // CSR by a: pairs of a are [off[a], off[a+1])
  std::vector<Vec3> delta_t;               // tangential history (m), if the law keeps one
  std::vector<Vec3> warm_n;                // ellipsoid: last normal
  std::vector<std::uint8_t> warm_ok;       // ellipsoid: warm_n is valid
  std::vector<double> R_used;              // ellipsoid: R* in use (m), 0 = not touching
  // 1 while the pair touches (its history and R* may be non-zero); a pair
  // apart and already cleared is not written again.
  std::vector<std::uint8_t> touching;
  // Ellipsoid: the pair is proven apart while travel[a] + travel[b] stays
  // below this (m); see EngineBase::travel.
  std::vector<double> apart_until;
};

// Per sphere, the candidate walls found at the last rebuild (CSR), and
// the history of those in contact.
struct WallCandidates {
  std::vector<std::int32_t> offset;
  std::vector<std::int16_t> wall;
  // 1 while the candidate may have a history or R* (it touched at the last
  // step, or a checkpoint's restore does not know).
  std::vector<std::uint8_t> touching;
  // Those candidates in order, each with its tangential history and, for
  // an ellipsoid, the R* in use. A few in a hundred candidates touch: the
  // per-body pass reads and writes these in order, where a per-candidate
  // array of histories (8 MB at 50,000 multisphere:5 grains) was read a
  // cache line from memory per touching candidate.
  struct History {
    Vec3 delta_t = Vec3::Zero();  // m
    double R_used = 0.0;          // m; ellipsoids only
    std::int32_t candidate = 0;
  };
  std::vector<History> touched;
  // Blades: the candidate is proven apart while the blade's wall_turned
  // stays below this (rad); 0 = test it (see bladeMayTouch in engine.cc).
  std::vector<double> wake;
};

class EngineBase {
 public:
  explicit EngineBase(const SceneDef& scene);
  virtual ~EngineBase() = default;

  virtual Status step(Executor& ex, std::int64_t steps, const std::atomic<bool>* cancel) = 0;
  // The compiled combination, e.g. "ellipsoid + hertz + mindlin + rolling".
  virtual std::string description() const = 0;

  void addBodies(std::span<const ParticleState> particles);
  void serialize(std::vector<std::uint8_t>& out) const;
  Status deserialize(const std::vector<std::uint8_t>& in);

  int bodies() const { return static_cast<int>(x.size()); }
  // The slot (index into the arrays below) of particle `id` (its index in
  // the World: the order it was added in).
  std::size_t slotOf(int id) const {
    return static_cast<std::size_t>(slot_of[static_cast<std::size_t>(id)]);
  }
  // Memory held (capacity, bytes), the compiled engine's scratch included:
  std::size_t bodyBytes() const;                     // per-body and per-sphere arrays
  std::size_t pairBytes() const;                     // pair lists, contact lists, wall candidates
  virtual std::size_t bodyScratchBytes() const = 0;  // per body or sphere, kept between steps
  virtual std::size_t pairScratchBytes() const = 0;  // growing with the pairs

  SceneDef scene;
  // Per grain type.
  double mass = 0;                 // kg
  Vec3 inertia = Vec3::Zero();     // principal, body frame (kg m^2)
  double minor_semi_axis = 0;      // m
  double bound_radius = 0;         // m, largest semi-axis (ellipsoid) or sphere radius
  std::vector<Vec3> sub_offset;    // body frame offsets of the spheres (one for sphere/ellipsoid)
  std::vector<double> sub_radius;  // their radii (m); the bounding radius for an ellipsoid
  int n_sub = 1;
  bool symmetric_top = false;  // I_y = I_z: free rotation in closed form (engine.cc)
  double dt = 0;
  double skin = 0;
  PairParams pp, pw;

  // Bodies (hot). omega (rad/s) is L's angular velocity as of the last
  // drift (stage 1), which is when the pair pass and walls read it.
  std::vector<Vec3> x, v, L, omega;
  // Per body, what the contacts add up to: the force F (N) and torque T
  // (N m) on it, and for the pair pass the unit spin direction (the rolling
  // torque's) and the deepest overlap (m). One record, not four arrays: a
  // contact's b body lies anywhere within a few thousand bodies of its a
  // body, and at 50,000 grains each array was a cache line (or two) more
  // to fetch for it (engine.cc: computeForces).
  struct BodySums {
    Vec3 F = Vec3::Zero(), T = Vec3::Zero(), spin = Vec3::Zero();
    double overlap = 0.0;
  };
  static constexpr std::size_t kSumsStride = sizeof(BodySums) / sizeof(double);
  std::vector<BodySums> sums;
  std::vector<Quat> q;
  std::vector<Mat3> M;  // ellipsoids: shape matrix R diag(a^2) R^T (m^2); empty otherwise
  std::vector<Mat3> R;  // ellipsoids: body -> world rotation; empty otherwise
  // Ellipsoid: per body, a running upper bound (m) on how far any point of
  // it has moved since the start: sum over steps of |v| dt + a_max theta,
  // theta the bound on the step's rotation angle. A pair proven apart with
  // gap g (a separating plane) stays apart while the two bodies' travel
  // grows by less than g, so its exact test can wait.
  std::vector<double> travel;
  // Bodies are kept in slots along a space-filling curve through their
  // centres, so that bodies near in space are near in memory (reordered
  // at the first step and every scene.reorder_steps steps, engine.cc):
  // id_of[k] is the particle in slot k, slot_of its inverse.
  std::vector<std::int32_t> id_of, slot_of;
  // Since a reorder and until the rebuild that follows it: the slot each
  // sphere had before (the current lists are in those slots); empty when
  // nothing moved.
  std::vector<std::int32_t> sphere_was;
  // Bodies (cold).
  std::vector<int> tag;
  std::vector<std::uint8_t> lost;
  int lost_count = 0;

  // Spheres.
  std::vector<Vec3> sx;                   // centres (m)
  std::vector<std::int32_t> sphere_body;  // clumps: the body of each sphere (s / n_sub)
  std::vector<double> sphere_radius;      // clumps: its radius (m)
  std::vector<Vec3> sx_built;             // centres at the last rebuild

  PairList pairs;
  // The contacts of this step's pair pass, in pair order (each pair
  // range's from the index of its first pair on; engine.cc): the pair
  // (touching_slots) and its overlap.
  std::vector<std::int32_t> touching_slots;
  std::vector<double> contact_overlap;  // delta_n (m), > 0
  // CSR by body: its contacts in pair order; the contact c, or -c-1 when
  // the body is the pair's b.
  std::vector<std::int32_t> contact_offset, contact_slot;
  // Scratch of the CSR build: per range and body, counts then cursors.
  std::vector<std::int32_t> contact_fill;
  WallCandidates cands;
  // The lists before last, whose storage the next rebuild writes into (the
  // fields a rebuild's history carry reads; the rest moves over).
  PairList spare_pairs;
  WallCandidates spare_cands;

  std::vector<double> wall_angle, wall_omega;
  // Per wall: the angle it has turned through, sum of |omega| dt (rad), since
  // the start or the restore; blades: whether it is one.
  std::vector<double> wall_turned;
  std::vector<std::uint8_t> wall_is_blade;
  std::vector<WallFrame> wall_frame;

  double t = 0;
  std::int64_t step_count = 0;
  bool primed = false;  // F, T hold the forces of the current state
  bool need_rebuild = true;
  bool restored = false;  // deserialized: derived state to recompute
  WorldStats stats;
};

std::unique_ptr<EngineBase> makeEngine(const SceneDef& scene);

}  // namespace ustir::core
