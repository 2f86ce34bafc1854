// Admission: what a job may cost before the daemon queues it.
//
// core::validate checks that a MixingSpec is physically meaningful (signs,
// geometry, the stability limit). It does not bound what a spec costs: a
// 65536 x 65536 grid, 1e9 revolutions or a trajectory point every 1e-12 s are
// all "valid" and would take the daemon's memory or its only worker for
// ever. admitJob first bounds every field to a range a real study can need
// and a machine can hold (so that no later product overflows), then runs
// core::validate, then estimates the job's cost in 64-bit / double
// arithmetic and refuses it above the daemon's limits (DaemonLimits, the
// ustird flags of the same names). It knows neither gRPC nor storage.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "core/study/mixing_spec.h"

namespace ustir::server {

// The daemon's limits on one job; ustird sets them from its flags. The
// defaults admit every study of docs/mixing-study.md with a wide margin and
// keep one job within a few GiB (docs/hardening.md gives the reasoning).
struct DaemonLimits {
  std::int64_t max_particles = 200'000;             // grains per job
  std::int64_t max_steps = 500'000'000;             // time steps per job, fill + stirring
  double max_grain_steps = 2e12;                    // time steps x grains per job
  std::int64_t max_samples = 100'000;               // separation-index samples per job
  std::int64_t max_trajectory_points = 5'000'000;   // trajectory points per job, all particles
  std::int64_t max_grid_cells = 1'000'000;          // separation grid nx x ny
  std::int64_t max_velocity_cells = 50'000'000;     // velocity-field cells per job, all fields
  std::int64_t max_memory_bytes = 4'000'000'000LL;  // estimated memory of one job's run
  std::int64_t max_spec_bytes = 65'536;             // a serialized JobSpec, as stored
};

// What a job is estimated to cost (upper bounds where the fill's length is
// not known in advance: each pour is counted at its time-out).
struct CostEstimate {
  double time_step_s = 0;      // the step the run will use
  double rayleigh_time_s = 0;  // T_R of the grain
  double stir_time_s = 0;      // simulated stirring time, revolutions x 60 / rpm
  double fill_time_s = 0;      // simulated fill time at most (every pour to its time-out)
  double steps = 0;            // (fill + stir time) / time step
  double grain_steps = 0;      // steps x particles
  std::int64_t samples = 0;    // separation-index samples, the settled bed included
  std::int64_t trajectory_points = 0;
  std::int64_t velocity_cells = 0;
  double memory_bytes = 0;  // engine state, recordings held until the end, checkpoints
};

struct Refusal {
  enum class Kind {
    kInvalidArgument,    // a field out of its range: INVALID_ARGUMENT
    kResourceExhausted,  // within range but over a daemon limit: RESOURCE_EXHAUSTED
  };
  Kind kind = Kind::kInvalidArgument;
  std::string field;    // the JobSpec field (dotted path) to change
  std::string message;  // names the field, its value and unit, the limit
};

// Bounds, validates and costs a spec. nullopt = admitted (*cost filled when
// given); otherwise why not. Never throws for any input: every product is
// formed only after its factors are bounded.
std::optional<Refusal> admitJob(const core::MixingSpec& spec, const DaemonLimits& limits,
                                CostEstimate* cost = nullptr);

// The cost of a spec that admitJob accepted (or whose fields are in range).
CostEstimate estimateCost(const core::MixingSpec& spec);

}  // namespace ustir::server
