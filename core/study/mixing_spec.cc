// validate(MixingSpec): every field once, before anything is built; the
// message names the first bad field, its value and the fix (docs/design.md,
// Errors). The scene-level checks (materials, time step against the
// stability limit, walls) reuse the DEM core's validate(SceneDef) on the
// stirring scene the spec describes.
#include "core/study/mixing_spec.h"

#include <cmath>
#include <cstdint>
#include <sstream>

#include "core/dem/scene.h"
#include "core/study/tank.h"

namespace ustir::core {

namespace {

template <typename... Args>
Error bad(Args&&... args) {
  std::ostringstream os;
  os.precision(6);
  (os << ... << args);
  return invalidArgument(os.str());
}

bool positive(double v) {
  return std::isfinite(v) && v > 0.0;
}

Status validateTank(const TankGeometry& t) {
  const double R = t.tank_radius_m;
  if (!positive(R)) return bad("tank.tank_radius_m must be > 0, got ", R, " m");
  if (!positive(t.tank_height_m) || !(t.tank_height_m > R))
    return bad("tank.tank_height_m must exceed tank.tank_radius_m (", R,
               " m) so the flat walls have a height, got ", t.tank_height_m, " m");
  if (!positive(t.tank_length_m))
    return bad("tank.tank_length_m must be > 0, got ", t.tank_length_m, " m");
  if (!positive(t.shaft_radius_m))
    return bad("tank.shaft_radius_m must be > 0, got ", t.shaft_radius_m, " m");
  if (!std::isfinite(t.shaft_z_min_m) || !std::isfinite(t.shaft_z_max_m) || t.shaft_z_min_m < 0.0 ||
      t.shaft_z_max_m > t.tank_length_m || !(t.shaft_z_min_m < t.shaft_z_max_m))
    return bad("tank.shaft_z_min_m / shaft_z_max_m must satisfy 0 <= min < max <= tank_length_m (",
               t.tank_length_m, " m), got [", t.shaft_z_min_m, ", ", t.shaft_z_max_m, "] m");
  if (t.blade_count < 0) return bad("tank.blade_count must be >= 0, got ", t.blade_count);
  if (t.blade_count == 0) return okStatus();
  if (!positive(t.blade_reach_m))
    return bad("tank.blade_reach_m must be > 0, got ", t.blade_reach_m, " m");
  if (!positive(t.blade_thickness_m))
    return bad("tank.blade_thickness_m must be > 0, got ", t.blade_thickness_m, " m");
  if (!positive(t.blade_width_m))
    return bad("tank.blade_width_m must be > 0, got ", t.blade_width_m, " m");
  const double core_reach = t.blade_reach_m - 0.5 * t.blade_thickness_m;  // the arc's chord
  if (!(t.shaft_radius_m < core_reach))
    return bad("tank.shaft_radius_m (", t.shaft_radius_m,
               " m) must be smaller than tank.blade_reach_m - blade_thickness_m / 2 (", core_reach,
               " m): the blades must stick out of the shaft");
  if (t.blade_reach_m >= R)
    return bad("tank.blade_reach_m = ", t.blade_reach_m,
               " m reaches through the wall (tank_radius_m = ", R,
               " m); shorten the blades or widen the tank");
  if (!positive(t.blade_arc_radius_m) || !(t.blade_arc_radius_m > 0.5 * core_reach))
    return bad("tank.blade_arc_radius_m must exceed (blade_reach_m - blade_thickness_m / 2) / 2 = ",
               0.5 * core_reach, " m (the arc must span the chord), got ", t.blade_arc_radius_m,
               " m");
  if (!std::isfinite(t.blade_first_z_m) || !std::isfinite(t.blade_pitch_m) ||
      (t.blade_count > 1 && !(t.blade_pitch_m > 0.0)))
    return bad("tank.blade_pitch_m must be > 0 with more than one blade, got ", t.blade_pitch_m,
               " m");
  if (!std::isfinite(t.blade_stagger_deg) || t.blade_stagger_deg < 0.0 ||
      t.blade_stagger_deg >= 360.0)
    return bad("tank.blade_stagger_deg must be in [0, 360) deg, got ", t.blade_stagger_deg, " deg");
  const double z_lo = t.blade_first_z_m - 0.5 * t.blade_width_m;
  const double z_hi =
      t.blade_first_z_m + (t.blade_count - 1) * t.blade_pitch_m + 0.5 * t.blade_width_m;
  if (z_lo < 0.0 || z_hi > t.tank_length_m)
    return bad(
        "tank.blade_first_z_m + blade_pitch_m x (blade_count - 1) puts the blades over z in [",
        z_lo, ", ", z_hi, "] m, beyond the tank length [0, ", t.tank_length_m,
        "] m; reduce blade_pitch_m or blade_count, or lengthen the tank");
  return okStatus();
}

Status validateAnalysis(const AnalysisSpec& a, const MixingSpec& spec) {
  if (a.grid_nx < 1) return bad("analysis.grid_nx must be >= 1, got ", a.grid_nx);
  if (a.grid_ny < 1) return bad("analysis.grid_ny must be >= 1, got ", a.grid_ny);
  // The grid's cells and the run's samples are counted in int (and each
  // cell and sample is held in memory): bounded far above any study's
  // needs and far below int's range, the product taken in 64 bits.
  constexpr std::int64_t kMaxGridCells = std::int64_t{1} << 22;
  if (const std::int64_t cells = std::int64_t{a.grid_nx} * a.grid_ny; cells > kMaxGridCells)
    return bad("analysis.grid_nx x analysis.grid_ny must be at most ", kMaxGridCells,
               " cells, got ", a.grid_nx, " x ", a.grid_ny, " = ", cells);
  if (!positive(a.cell_dx_m)) return bad("analysis.cell_dx_m must be > 0, got ", a.cell_dx_m, " m");
  if (!positive(a.cell_dy_m)) return bad("analysis.cell_dy_m must be > 0, got ", a.cell_dy_m, " m");
  if (!positive(a.cell_dz_m)) return bad("analysis.cell_dz_m must be > 0, got ", a.cell_dz_m, " m");
  if (!std::isfinite(a.grid_x_min_m) || !std::isfinite(a.grid_y_min_m))
    return bad("analysis.grid_x_min_m and grid_y_min_m must be finite");
  if (!std::isfinite(a.slab_center_z_m) || a.slab_center_z_m < 0.0 ||
      a.slab_center_z_m > spec.tank.tank_length_m)
    return bad("analysis.slab_center_z_m must lie in the tank, [0, ", spec.tank.tank_length_m,
               "] m, got ", a.slab_center_z_m, " m");
  if (a.samples_per_revolution < 1)
    return bad("analysis.samples_per_revolution must be >= 1, got ", a.samples_per_revolution);
  constexpr double kMaxSamples = 1e7;
  if (const double samples = spec.revolutions * a.samples_per_revolution; !(samples <= kMaxSamples))
    return bad("revolutions x analysis.samples_per_revolution must be at most ", kMaxSamples,
               " samples, got ", spec.revolutions, " x ", a.samples_per_revolution, " = ", samples);
  for (std::size_t i = 0; i < a.trajectory_particles.size(); ++i) {
    const int p = a.trajectory_particles[i];
    if (p < 0 || p >= spec.particle_count)
      return bad("analysis.trajectory_particles[", i, "] = ", p, " is not a particle id in [0, ",
                 spec.particle_count, ")");
  }
  if (a.trajectory_random_count < 0 || a.trajectory_random_count > spec.particle_count)
    return bad("analysis.trajectory_random_count must be in [0, particle_count = ",
               spec.particle_count, "], got ", a.trajectory_random_count);
  if ((!a.trajectory_particles.empty() || a.trajectory_random_count > 0) &&
      !positive(a.trajectory_interval_s))
    return bad("analysis.trajectory_interval_s must be > 0, got ", a.trajectory_interval_s, " s");
  for (std::size_t i = 0; i < a.velocity_field_angles_deg.size(); ++i) {
    const double ang = a.velocity_field_angles_deg[i];
    if (!(ang >= 0.0 && ang < 360.0))
      return bad("analysis.velocity_field_angles_deg[", i, "] must be in [0, 360), got ", ang);
  }
  for (std::size_t i = 0; i < a.snapshot_revolutions.size(); ++i) {
    const int r = a.snapshot_revolutions[i];
    if (r < 0 || r > spec.revolutions)
      return bad("analysis.snapshot_revolutions[", i,
                 "] must be in [0, revolutions = ", spec.revolutions, "], got ", r);
  }
  return okStatus();
}

}  // namespace

void useShortTank(MixingSpec& s) {
  s.tank.tank_length_m = 0.022;
  s.tank.blade_count = 2;
  s.tank.shaft_z_max_m = 0.0215;
  s.analysis.slab_center_z_m = 0.011;
  s.analysis.grid_nx = 10;
  s.analysis.grid_ny = 16;
  s.analysis.cell_dx_m = 0.00715;
  s.analysis.cell_dy_m = 0.00725;
}

Status validate(const MixingSpec& spec) {
  if (spec.particle_count < 1) return bad("particle_count must be >= 1, got ", spec.particle_count);
  switch (spec.fill) {
    case FillMode::kLayered:
    case FillMode::kAllAtOnce:
      if (spec.particle_count < 2)
        return bad("particle_count must be >= 2 for a two-layer bed, got ", spec.particle_count);
      break;
  }
  const GuardPolicy& g = spec.guard;
  if (g.snapshot_interval < 1)
    return bad("guard.snapshot_interval must be >= 1 step, got ", g.snapshot_interval);
  if (g.stretch_steps < 1)
    return bad("guard.stretch_steps must be >= 1 step, got ", g.stretch_steps);
  if (g.first_factor < 2 || g.first_factor > 64)
    return bad("guard.first_factor must be in 2..64, got ", g.first_factor);
  if (g.max_factor < g.first_factor || g.max_factor > 1024)
    return bad("guard.max_factor must be in guard.first_factor (", g.first_factor, ")..1024, got ",
               g.max_factor);
  if (g.max_recoveries < 0 || g.max_recoveries > 100000)
    return bad("guard.max_recoveries must be in 0..100000, got ", g.max_recoveries);
  const double limit = spec.health.max_overlap_fraction;
  if (!std::isfinite(limit) || limit <= 0.0 || limit >= 1.0)
    return bad("health.max_overlap_fraction must be in (0, 1), got ", limit);
  if (!std::isfinite(g.pinch_overlap_fraction) ||
      (g.pinch_overlap_fraction != 0.0 &&
       (g.pinch_overlap_fraction <= spec.health.max_overlap_fraction ||
        g.pinch_overlap_fraction >= 1.0)))
    return bad("guard.pinch_overlap_fraction must be 0 (off) or in (health.max_overlap_fraction = ",
               spec.health.max_overlap_fraction, ", 1), got ", g.pinch_overlap_fraction);
  if (!positive(spec.semi_axis_long_m))
    return bad("semi_axis_long_m must be > 0, got ", spec.semi_axis_long_m, " m");
  if (!positive(spec.semi_axis_short_m))
    return bad("semi_axis_short_m must be > 0, got ", spec.semi_axis_short_m, " m");
  if (spec.semi_axis_long_m < spec.semi_axis_short_m)
    return bad("semi_axis_long_m (", spec.semi_axis_long_m, " m) must be >= semi_axis_short_m (",
               spec.semi_axis_short_m, " m): the grain is a prolate spheroid");
  if (spec.shape.kind == ShapeKind::kMultisphere &&
      (spec.shape.spheres < 2 || spec.shape.spheres > 32))
    return bad("shape: multisphere:N needs N in 2..32, got ", spec.shape.spheres);
  if (Status s = validateMaterial(spec.particle_material, "particle_material"); !s.ok()) return s;
  if (Status s = validateMaterial(spec.wall_material, "wall_material"); !s.ok()) return s;
  if (Status s = validateContact(spec.particle_particle, "particle_particle"); !s.ok()) return s;
  if (Status s = validateContact(spec.particle_wall, "particle_wall"); !s.ok()) return s;
  if (!positive(spec.rpm)) return bad("rpm must be > 0, got ", spec.rpm);
  if (!positive(spec.revolutions)) return bad("revolutions must be > 0, got ", spec.revolutions);
  if (!std::isfinite(spec.time_step_s) || spec.time_step_s < 0.0)
    return bad("time_step_s must be >= 0 (0 = rayleigh_fraction x Rayleigh time), got ",
               spec.time_step_s, " s");
  if (spec.time_step_s == 0.0 && !(spec.rayleigh_fraction > 0.0 && spec.rayleigh_fraction <= 1.0))
    return bad("rayleigh_fraction must be in (0, 1], got ", spec.rayleigh_fraction);
  if (Status s = validateTank(spec.tank); !s.ok()) return s;

  // The bed must fit below the top of the tank at a loose random packing.
  const double bed_m3 = spec.particle_count * grainVolume(spec) / kBedPackingFraction;
  const double tank_m3 = tankVolume(spec.tank);
  if (bed_m3 > tank_m3) {
    const int fit = static_cast<int>(tank_m3 * kBedPackingFraction / grainVolume(spec));
    return bad("particle_count = ", spec.particle_count, " needs a bed of about ", bed_m3,
               " m^3 at packing fraction ", kBedPackingFraction, " but the tank holds ", tank_m3,
               " m^3 below its top; use at most ", fit, " particles or a larger tank");
  }
  if (Status s = validateAnalysis(spec.analysis, spec); !s.ok()) return s;

  // Time step against the stability limit, and the walls, through the core.
  if (Status s = validate(stirScene(spec)); !s.ok()) return s;
  return okStatus();
}

}  // namespace ustir::core
