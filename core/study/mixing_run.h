// MixingRun: the narrow interface between the DEM core and the service:
// create a run from a spec, advance it one sample at a time,
// checkpoint and restore it, and read what it recorded. It knows nothing of
// gRPC or SQLite.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/analysis/cross_section.h"
#include "core/common/result.h"
#include "core/dem/guarded_stepper.h"
#include "core/parallel/executor.h"
#include "core/study/mixing_spec.h"

namespace ustir::core {

enum class RunPhase {
  kFilling,   // pouring and settling the bed (no S samples yet)
  kStirring,  // shaft turning; one Sample per 1/samples_per_revolution rev
  kFinished,
};

// One sample of the mixing curve (docs/design.md, Mixing curve). Revolution 0 is the
// settled bed just before the shaft starts.
struct Sample {
  int index = 0;                // 0, 1, 2, ... in order
  double revolution = 0.0;      // shaft revolutions N since the start of stirring
  double sim_time_s = 0.0;      // simulated time since the start of stirring
  double separation_index = 0;  // S, eqs. (7)-(9)
  double lacey_index = 0;       // Lacey M on the same grid: 0 segregated, 1 random
  int particles_in_slab = 0;    // N_t of eq. (9)
  int particles_lost = 0;       // grains that have left the tank so far
  double wall_time_s = 0;       // wall time spent in the run so far
  int recoveries = 0;           // health-guard faults recovered from so far (GuardedStepper)
  // The deepest overlap of any step since the previous sample, as a
  // fraction of the minor semi-axis (health.max_overlap_fraction bounds it).
  double max_overlap_fraction = 0;
  // Of the recoveries, the pinches let through at the pinch bound
  // (GuardPolicy.pinch_overlap_fraction) so far: grains squeezed between a
  // blade and the wall, stepped finest with the overlap limit raised.
  int pinches = 0;
};

// A change of the run's own time step, made when it was resumed.
struct StepChange {
  double at_s = 0.0;                // simulated time since stirring began
  double from_s = 0.0, to_s = 0.0;  // the step before and after (s)
};

// Progress of the filling phase, reported between samples.
struct FillProgress {
  int particles_poured = 0;
  double kinetic_energy_j = 0.0;
  double sim_time_s = 0.0;
};

struct TrajectoryPoint {
  double t_s;  // simulated time since stirring began
  double x_m, y_m, z_m;
};
struct Trajectory {
  int particle = 0;
  std::vector<TrajectoryPoint> points;
};

// Mean particle velocity per XY cell at one shaft angle (Figs. 5-7).
struct VelocityField {
  int revolution = 0;
  double shaft_angle_deg = 0;
  int nx = 0, ny = 0;
  double x_min_m = 0, y_min_m = 0, dx_m = 0, dy_m = 0;
  std::vector<double> vx_m_s, vy_m_s;  // row-major, nx * ny, iy * nx + ix
  std::vector<int> count;              // particles averaged in each cell
};

class MixingRun {
 public:
  virtual ~MixingRun() = default;

  // Validates the spec and builds the scene (cheap: the fill happens in advance()).
  static Result<std::unique_ptr<MixingRun>> create(const MixingSpec& spec);
  // Rebuilds a run from checkpoint() bytes; the spec must be the one it
  // was made with, but for its time step (time_step_s, rayleigh_fraction):
  // a run resumed with another step carries on at it from the
  // checkpoint, every later event still at its simulated time, and the
  // change is listed in stepChanges().
  static Result<std::unique_ptr<MixingRun>> restore(const MixingSpec& spec,
                                                    const std::vector<std::uint8_t>& checkpoint);

  virtual RunPhase phase() const = 0;
  // Runs until the next sample is ready (filling first, if needed) and
  // returns it. Returns kCancelled soon after *cancel becomes true, and
  // kPhysics with a message naming particle and step if the run blew up.
  virtual Result<Sample> advance(Executor& executor, const std::atomic<bool>* cancel) = 0;
  virtual FillProgress fillProgress() const = 0;

  virtual const std::vector<Sample>& samples() const = 0;
  virtual std::vector<Trajectory> trajectories() const = 0;
  virtual std::vector<VelocityField> velocityFields() const = 0;
  // The stretches stepped finer than the run's own step after a health
  // guard tripped (times since stirring began), oldest first.
  virtual std::vector<FineStretch> fineStretches() const = 0;
  virtual std::vector<StepChange> stepChanges() const = 0;
  // Legacy VTK (ParaView) text of the current particle state.
  virtual std::string vtkSnapshot() const = 0;
  // The current bed seen along the tank axis (Fig. 3): the particles whose
  // centre lies in the analysis slab (slab_center_z_m +- cell_dz_m / 2),
  // each projected on XY, with its layer. Positions in m, world frame (the
  // tank axis is z, y up). Spheres (shape model "sphere") are drawn at their
  // equal-volume radius.
  virtual Result<std::vector<analysis::ProjectedEllipse>> crossSection() const = 0;

  // The bed this run poured and settled itself (settleBed bytes, see
  // fill.h), handed out once: non-empty only from the advance() that ended
  // the fill until the first call, empty for a run made from a bed or
  // restored past its fill. For keeping the bed so that other runs of the
  // same scene can start from it (bedKey).
  virtual std::vector<std::uint8_t> takeSettledBed() = 0;

  // Versioned binary blob (magic "USTIRCK1") holding everything needed to
  // continue bit-for-bit: state, contact history, samples and recordings.
  virtual std::vector<std::uint8_t> checkpoint() const = 0;

  // Expected number of samples in the whole run (for ETA).
  virtual int totalSamples() const = 0;
};

}  // namespace ustir::core
