// SceneDef: the plain, copyable description of a DEM scene, with documented
// defaults (after Box2D's b2WorldDef). World::create validates it once and
// the hot loop validates nothing. SI units throughout.
#pragma once

#include <cstdint>
#include <vector>

#include "core/dem/geometry/walls.h"
#include "core/dem/types.h"

namespace ustir::core {

struct ParticleState {
  Vec3 position = Vec3::Zero();          // m, world frame
  Quat orientation = Quat::Identity();   // body -> world
  Vec3 velocity = Vec3::Zero();          // m/s
  Vec3 angular_velocity = Vec3::Zero();  // rad/s, world frame
  int tag = 0;                           // user label (the study's layer), carried along
};

// Run-time health limits (docs/design.md, Errors): breaking one stops the run
// with a message naming the particle and the step.
struct HealthLimits {
  double max_speed_m_s = 50.0;        // runaway speed; grains launched at a pinch reach ~6
  double max_overlap_fraction = 0.4;  // overlap / minor semi-axis
};

// How a run that trips a health limit recovers (core/dem/guarded_stepper.h):
// it goes back to a rolling snapshot and steps finer for a stretch.
struct GuardPolicy {
  bool enabled = true;                    // false: a fault stops the run at once
  std::int64_t snapshot_interval = 2000;  // own steps between rolling snapshots
  int first_factor = 4;                   // the first recovery steps at dt / 4 ...
  int max_factor = 16;                    // ... halved again per fault, down to dt / 16
  std::int64_t stretch_steps = 2000;      // own steps past the fault that run finer
  // Recoveries per run at most: each costs up to (2 snapshot intervals +
  // stretch) x max_factor world steps, so this bounds what a scene too
  // coarse for its step can cost before it fails.
  int max_recoveries = 100;
  // A pinch: an overlap fault that the finest step (dt / max_factor) trips
  // again. The step resolves that contact, so the overlap is the scene's,
  // not the integration's: a grain pressed by a moving wall into a gap
  // narrower than itself, or an impact too hard for the small-overlap
  // limit. Below this bound (over the minor semi-axis) it is a counted
  // event: the stretch is run again at the finest step with the overlap
  // limit raised to it, and the run goes on; beyond it, or on a runaway
  // or a non-finite value, the run stops. 0: no pinch is let through.
  double pinch_overlap_fraction = 0.6;
};

struct SceneDef {
  // One grain type per scene. Body frame: x along semi_axes.x() etc. For
  // multisphere, x must be the longest axis (the spheres lie along it).
  Vec3 semi_axes{0.0035, 0.0014, 0.0014};  // m
  ShapeModel shape;
  Material particle_material;
  Material wall_material{7800.0, 0.3, 7.0e10};
  ContactParams particle_particle{0.6, 0.43, 0.01};
  ContactParams particle_wall{0.6, 0.3, 0.01};
  Vec3 gravity{0.0, -9.81, 0.0};  // m/s^2

  // Time step: time_step_s if > 0, else rayleigh_fraction x Rayleigh time
  // T_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), r the minor semi-axis
  // (the grain's, for every shape model, so a fraction means one dt).
  double time_step_s = 0.0;
  double rayleigh_fraction = 0.2;

  // Particles whose centre leaves this box are parked (frozen, out of every
  // contact) and counted as lost; nothing disappears unannounced.
  Vec3 domain_min{-0.1, -0.1, -0.1};
  Vec3 domain_max{0.1, 0.1, 0.1};

  std::vector<WallDef> walls;
  std::vector<ParticleState> particles;

  // Verlet skin (m): pairs and walls within it at a rebuild are listed;
  // the lists are rebuilt when a pair or wall they lack may touch (searched
  // for once the two spheres that moved most since the last rebuild moved
  // more than it together) or a sphere moved four times it.
  // 0 = 0.15 x minor semi-axis (bench/engine_throughput: the fastest of
  // 0.1, 0.15, 0.2 and 0.3 on the reference tank).
  double skin_m = 0.0;
  // Bodies are sorted along a space-filling curve through their centres
  // at the first step and then every this many steps (a memory layout: the
  // physics is the same, only the round-off of each body's sums changes;
  // neighbor/morton_reorder.h). 0 = at the first step only.
  std::int64_t reorder_steps = 1024;
  HealthLimits health;
};

// Rayleigh time (s) of the scene's grain.
double rayleighTime(const SceneDef& scene);
// The largest stable step (s): the smaller of T_R and 2 / omega_max, omega_max
// the frequency sqrt(S_n / m*) of the stiffest Hertz contact (particle or
// wall) at the overlap limit.
double stableTimeStep(const SceneDef& scene);
// The step a scene will run with.
double effectiveTimeStep(const SceneDef& scene);

Status validate(const SceneDef& scene);

}  // namespace ustir::core
