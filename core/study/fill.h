// Filling the tank: pour grains without overlaps from a column above the
// bed and the blades, let them settle under gravity, and label the two
// layers (docs/design.md, Fill). The settled bed is a blob that can be
// saved and reused, so runs at 10, 20 and 30 rpm start from the same bed.
//
// The pour: a jittered lattice of spacing kLatticeSpacingFactor x 2 b (b the
// grain's bounding radius, grainBoundRadius) over the tank cross-section,
// filled from the bottom up (the top row at random sites), each grain at a
// uniformly random orientation (Shoemake 1992), at rest. Centres are more
// than 2 b apart, so no two grains overlap in any orientation. The column
// starts kPourClearanceM above the blade tips (blades parked at their rest
// angles, shaft still) or above the bed already there. While pouring, the
// flat side walls and the domain box are raised above the column (a
// separate fill scene with the same wall list; see fillScene).
//
// Settled: the mean kinetic energy per grain (translational + rotational)
// falls below kSettledKineticEnergyPerGrainJ = 1e-9 J (a grain of 4.4e-5 kg
// moving at ~7 mm/s, against ~1e-6 J at 0.2 m/s in a flowing bed), checked
// every kSettleCheckIntervalS of simulated time, and not before the top of
// the column could have fallen to the bottom (sqrt(2 h / g) + 0.05 s). A pour
// that has not settled after kMaxSettleTimeS of simulated time fails with a
// kPhysics error saying so.
//
// Layers: FillMode::kLayered pours layer 0 (particle_count / 2 grains, tag
// 0), settles, pours layer 1 (the rest, tag 1) on top, settles.
// FillMode::kAllAtOnce pours every grain, settles, then tags the lower half
// by centre height (y) 0 and the upper half 1.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"

namespace ustir::core {

inline constexpr double kSettledKineticEnergyPerGrainJ = 1e-9;  // J per grain
inline constexpr double kSettleCheckIntervalS = 0.005;          // s of simulated time
inline constexpr double kMaxSettleTimeS = 5.0;                  // s of simulated time per pour
inline constexpr double kLatticeSpacingFactor = 1.1;            // lattice spacing / (2 b), [-]
inline constexpr double kPourClearanceM = 0.001;                // m above blades or bed

using FillProgressCallback = std::function<void(const FillProgress&)>;

// The pour scene: the stirring scene's materials and wall list, blades and
// shaft parked, the flat walls (and the lid, if any) raised to the top of
// the tallest column the fill can need, the domain box above that.
SceneDef fillScene(const MixingSpec& spec);

// Lattice sites for `count` grains, tagged `tag`, whose bounding spheres lie
// above y = y_base_m; random jitter and orientations from rng.
std::vector<ParticleState> pourColumn(const MixingSpec& spec, int count, int tag, double y_base_m,
                                      std::mt19937_64& rng);
// Height (m) of the column pourColumn fills with `count` grains.
double columnHeight(const MixingSpec& spec, int count);

// A fill in progress: resumable after a cancel, and savable (checkpoints).
class BedFill {
 public:
  // Builds the fill scene and pours the first batch (cheap: no steps).
  static Result<BedFill> start(const MixingSpec& spec);
  // Restores save() bytes.
  static Result<BedFill> load(const MixingSpec& spec, const std::vector<std::uint8_t>& bytes);

  // Steps until the bed is settled (done()), *cancel turns true (kCancelled;
  // call again to go on) or the physics fails (kPhysics). progress is called
  // after every check.
  Status run(Executor& executor, const std::atomic<bool>* cancel,
             const FillProgressCallback& progress);
  bool done() const { return stage_ == kDone; }
  FillProgress progress() const;
  const World& world() const { return *world_; }

  // The settled bed (only once done()): "USTIRBD1", version, particle count,
  // then the World bytes; deserialize with stirScene(spec).
  std::vector<std::uint8_t> bed() const;
  std::vector<std::uint8_t> save() const;

 private:
  enum Stage : std::int32_t { kFirstPour = 1, kSecondPour = 2, kDone = 3 };
  BedFill(const MixingSpec& spec, World world);
  void beginStage(Stage stage);

  MixingSpec spec_;
  std::optional<World> world_;
  Stage stage_ = kFirstPour;
  std::int64_t stage_start_step_ = 0;  // World step when the current pour began
  double stage_min_s_ = 0.0;           // earliest settle time after that (free fall of the column)
};

// Pours and settles a bed for `spec` (only its tank, grains, materials,
// time step, fill mode and seed matter) and returns BedFill::bed() bytes.
Result<std::vector<std::uint8_t>> settleBed(const MixingSpec& spec, Executor& executor,
                                            const FillProgressCallback& progress = {},
                                            const std::atomic<bool>* cancel = nullptr);

// The identity of the bed settleBed(spec) pours: a canonical text of
// everything the pour depends on (the tank and its blades at rest, the
// grains, both materials and contact laws, the effective time step in s,
// the fill mode and the seed; doubles as C99 hex floats, so equal keys mean
// bit-equal inputs). Specs that differ only in what happens after the pour
// (rpm, revolutions, analysis, health limits, guard) share a key, which is
// what lets the runs of a study at several speeds start from one bed. The
// key ends with this build's pourPhysicsFingerprint, so a bed stored by a
// build that moves grains differently is not reused.
std::string bedKey(const MixingSpec& spec);
std::uint64_t pourPhysicsFingerprint(const MixingSpec& spec);

// A run that starts stirring from a settled bed (settleBed bytes) instead of
// filling: its first advance() returns Sample 0 of that bed. The spec must
// describe the same tank, grains and time step as the one the bed was made
// with; rpm, revolutions and analysis may differ.
Result<std::unique_ptr<MixingRun>> createMixingRunFromBed(const MixingSpec& spec,
                                                          const std::vector<std::uint8_t>& bed);

// Parses bed() bytes into a stirring World (shaft and blades turning at rpm).
Result<World> worldFromBed(const MixingSpec& spec, const std::vector<std::uint8_t>& bed);

}  // namespace ustir::core
