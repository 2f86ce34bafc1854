// World: a running DEM scene. Create it from a SceneDef (validated once),
// step it with an Executor, read its state. The shape model and the active
// contact terms are chosen once in create(): the stepping code is a template
// instantiated per combination (core/dem/step/engine.h), so no branch on the model runs
// inside the pair loop.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/scene.h"
#include "core/parallel/executor.h"

namespace ustir::core {

class WorldState;

struct WorldStats {
  std::size_t pairs = 0;            // pairs in the Verlet list
  std::size_t contacts = 0;         // particle-particle pairs touching now
  std::size_t wall_contacts = 0;    // particle-wall contacts now
  std::size_t wall_candidates = 0;  // (sphere, wall) pairs in the candidate list
  std::uint64_t rebuilds = 0;       // neighbour list rebuilds so far
  double max_overlap_ratio = 0.0;   // largest overlap / minor semi-axis this step
  // A step that failed: whether on an overlap beyond the limit (rather
  // than a runaway speed or a non-finite value).
  bool overlap_fault = false;
};

class World {
 public:
  static Result<World> create(const SceneDef& scene);
  // Restores a World from serialize() bytes; `scene` supplies the
  // parameters (its particle list is ignored). Grain, materials, shape model
  // and time step must match the original; the walls may change shape (the
  // same count, e.g. pour walls -> stirring walls) and so may the domain box.
  static Result<World> deserialize(const SceneDef& scene, const std::vector<std::uint8_t>& bytes);

  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  ~World();

  // Advances `steps` steps. Stops early with kPhysics on a blow-up (NaN,
  // runaway speed, overlap beyond the limit) naming the particle and step,
  // or kCancelled when *cancel turns true (checked every 64 steps).
  Status step(Executor& executor, std::int64_t steps = 1,
              const std::atomic<bool>* cancel = nullptr);

  const SceneDef& scene() const;
  int size() const;  // particles, lost ones included
  Vec3 position(int i) const;
  Quat orientation(int i) const;
  Vec3 velocity(int i) const;
  Vec3 angularVelocity(int i) const;
  int tag(int i) const;
  void setTag(int i, int tag);
  bool lost(int i) const;
  int lostCount() const;

  double time() const;  // s since the scene started
  std::int64_t stepCount() const;
  double timeStep() const;  // s
  // Steps at dt_s (s) from the next step on. Velocity Verlet's state
  // between steps (positions, full-step velocities, the forces of the last
  // step) does not depend on the step, so the change is exact. Refused
  // unless 0 < dt_s <= the scene's stability limit (stableTimeStep).
  Status setTimeStep(double dt_s);
  // The overlap a step may reach before it faults, as a fraction of the
  // minor semi-axis (health.max_overlap_fraction; the scene's on create
  // and deserialize), from the next step on; in (0, 1). The stability
  // limit is the scene's whatever this is set to.
  Status setOverlapLimit(double fraction);
  double overlapLimit() const;

  double wallAngle(int wall) const;  // rad turned so far
  double wallOmega(int wall) const;  // rad/s
  void setWallOmega(int wall, double omega_rad_s);
  // Replaces a wall's definition (e.g. tall side walls while pouring).
  Status setWall(int wall, const WallDef& def);

  // Adds particles (e.g. the second layer of a fill).
  Status addParticles(std::span<const ParticleState> particles);

  double kineticEnergy() const;   // J, translational + rotational, lost excluded
  Vec3 linearMomentum() const;    // kg m/s
  Vec3 angularMomentum() const;   // kg m^2/s about the origin
  double particleMass() const;    // kg
  Vec3 principalInertia() const;  // kg m^2, body frame
  WorldStats stats() const;
  // Heap memory the state holds (bytes, vector capacities): per body and
  // per sphere arrays, and separately the neighbour pairs and wall
  // candidates with their contact history.
  struct Memory {
    std::size_t bodies_bytes = 0;
    std::size_t pairs_bytes = 0;
  };
  Memory memory() const;
  // The compiled shape/contact-term combination this World runs, e.g.
  // "ellipsoid + hertz + mindlin + rolling" ("sphere + hertz" without
  // friction and rolling friction): only the terms the scene needs.
  std::string modelDescription() const;

  std::vector<std::uint8_t> serialize() const;
  // FNV-1a over positions, velocities, orientations and angular momenta.
  std::uint64_t stateHash() const;

 private:
  explicit World(std::unique_ptr<WorldState> engine);
  std::unique_ptr<WorldState> engine_;
};

// How the pair pass evaluates the contacts of spheres and clumps (the
// ellipsoids' are always one at a time), and how the first half kick, drift
// and free rotation of clumps are taken: one at a time, or four at once in
// AVX2 vector registers on a processor that has them (x86-64 since about
// 2013-2015). The two do the same IEEE operations in the same order, so
// they give the same state bit for bit (tests/physics/conservation_test.cc,
// Invariant.ContactKernelsGiveTheScalarStateBitForBit); the vector one is
// faster.
enum class ContactKernel : int { kScalar, kAvx2 };
// The fastest this processor runs: AVX2 where it has it.
ContactKernel bestContactKernel();
// Whether this build and processor can run k.
bool contactKernelSupported(ContactKernel k);
// The kernel the engines use from their next pair pass on (process-wide;
// bestContactKernel() unless set). For tests and benchmarks: false, and
// no change, when k is not supported.
bool setContactKernel(ContactKernel k);
ContactKernel contactKernel();
const char* contactKernelName(ContactKernel k);  // "scalar", "avx2"

}  // namespace ustir::core
