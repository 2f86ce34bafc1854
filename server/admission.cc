#include "server/admission.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/dem/scene.h"
#include "core/study/fill.h"
#include "core/study/tank.h"

namespace ustir::server {

namespace {

// Every range below is what a laboratory mixing study can need, widened by
// an order of magnitude or more, and narrow enough that every product formed
// from the fields (steps, samples, cells, bytes) stays far inside a double's
// exact-integer range and an int64.
constexpr double kMinLengthM = 1e-5;  // grain semi-axes, cell sizes, blade parts
constexpr double kMaxLengthM = 2.0;   // tank and everything in it
constexpr double kMaxCoordinateM = 10.0;
constexpr double kMinDensity = 10.0;       // kg/m^3: below any granular solid (aerogels ~100)
constexpr double kMaxDensity = 30000.0;    // kg/m^3: above osmium (22,590)
constexpr double kMinShearModulus = 1e4;   // Pa: softer than any rubber
constexpr double kMaxShearModulus = 1e12;  // Pa: above diamond (~5e11)
constexpr double kMaxStaticFriction = 5.0;
constexpr double kMaxRollingFriction = 1.0;
constexpr double kMinRpm = 0.1;      // rev/min: one revolution in ten minutes
constexpr double kMaxRpm = 10000.0;  // rev/min; the tip speed bound below is tighter
constexpr double kMaxRevolutions = 100000.0;
constexpr int kMaxSamplesPerRevolution = 100000;
constexpr int kMaxBlades = 64;
constexpr int kMaxGridAxis = 100000;
constexpr double kMaxTrajectoryIntervalS = 1e4;
constexpr std::size_t kMaxVelocityAngles = 360;
constexpr std::size_t kMaxSnapshots = 1000;
// The slowest step a run may take, as a fraction of the Rayleigh time T_R:
// the reference runs at 0.2 T_R and convergence studies go down to ~0.02.
constexpr double kMinRayleighFraction = 0.01;
// Blade tips may move at most this fraction of the engine's runaway-speed
// health limit: grains flung by a blade leave faster than the tip, and a run
// whose grains trip the limit fails after its fill.
constexpr double kTipSpeedFractionOfHealthLimit = 0.2;

// Bytes per grain of the engine's state, neighbour lists and cell grid
// (docs/performance.md gives 352-886 B of state per grain by shape; the
// lists and grid about double it).
constexpr double kBytesPerGrain = 2048.0;
constexpr double kCheckpointBytesPerGrain = 400.0;  // one checkpoint blob, per grain
constexpr double kBytesPerTrajectoryPoint = 32.0;   // t, x, y, z as doubles
constexpr double kBytesPerVelocityCell = 20.0;      // vx, vy as doubles, a count as int32
constexpr double kBytesPerGridCell = 16.0;

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

Refusal invalid(std::string field, std::string message) {
  return {Refusal::Kind::kInvalidArgument, std::move(field), std::move(message)};
}

Refusal exhausted(std::string field, std::string message) {
  return {Refusal::Kind::kResourceExhausted, std::move(field), std::move(message)};
}

// "<field> must be in [lo, hi] unit, got v unit".
std::optional<Refusal> inRange(const std::string& field, double v, double lo, double hi,
                               const std::string& unit) {
  if (std::isfinite(v) && v >= lo && v <= hi) return std::nullopt;
  const std::string u = unit.empty() ? "" : " " + unit;
  return invalid(
      field, field + " must be in [" + num(lo) + ", " + num(hi) + "]" + u + ", got " + num(v) + u);
}

std::optional<Refusal> finiteCoordinate(const std::string& field, double v) {
  return inRange(field, v, -kMaxCoordinateM, kMaxCoordinateM, "m");
}

std::optional<Refusal> checkMaterial(const core::Material& m, const std::string& prefix) {
  if (auto r =
          inRange(prefix + ".density_kg_m3", m.density_kg_m3, kMinDensity, kMaxDensity, "kg/m^3"))
    return r;
  if (!(std::isfinite(m.poisson) && m.poisson > -1.0 && m.poisson < 0.5))
    return invalid(prefix + ".poisson",
                   prefix + ".poisson (dimensionless) must be in (-1, 0.5), got " + num(m.poisson));
  return inRange(prefix + ".shear_modulus_pa", m.shear_modulus_pa, kMinShearModulus,
                 kMaxShearModulus, "Pa");
}

std::optional<Refusal> checkContact(const core::ContactParams& c, const std::string& prefix) {
  if (!(std::isfinite(c.restitution) && c.restitution > 0.0 && c.restitution <= 1.0))
    return invalid(
        prefix + ".restitution",
        prefix + ".restitution (dimensionless) must be in (0, 1], got " + num(c.restitution));
  if (auto r = inRange(prefix + ".static_friction", c.static_friction, 0.0, kMaxStaticFriction,
                       "(dimensionless)"))
    return r;
  return inRange(prefix + ".rolling_friction", c.rolling_friction, 0.0, kMaxRollingFriction,
                 "(dimensionless)");
}

std::optional<Refusal> checkTank(const core::TankGeometry& t) {
  const std::pair<const char*, double> lengths[] = {
      {"tank.tank_radius_m", t.tank_radius_m}, {"tank.tank_height_m", t.tank_height_m},
      {"tank.tank_length_m", t.tank_length_m}, {"tank.shaft_radius_m", t.shaft_radius_m},
      {"tank.blade_reach_m", t.blade_reach_m}, {"tank.blade_arc_radius_m", t.blade_arc_radius_m},
      {"tank.blade_width_m", t.blade_width_m}, {"tank.blade_thickness_m", t.blade_thickness_m},
  };
  for (const auto& [field, v] : lengths) {
    if (auto r = inRange(field, v, kMinLengthM, kMaxLengthM, "m")) return r;
  }
  const std::pair<const char*, double> coordinates[] = {
      {"tank.shaft_z_min_m", t.shaft_z_min_m},
      {"tank.shaft_z_max_m", t.shaft_z_max_m},
      {"tank.blade_first_z_m", t.blade_first_z_m},
      {"tank.blade_pitch_m", t.blade_pitch_m},
  };
  for (const auto& [field, v] : coordinates) {
    if (auto r = finiteCoordinate(field, v)) return r;
  }
  if (!std::isfinite(t.blade_stagger_deg) || t.blade_stagger_deg < 0.0 ||
      t.blade_stagger_deg >= 360.0)
    return invalid(
        "tank.blade_stagger_deg",
        "tank.blade_stagger_deg must be in [0, 360) deg, got " + num(t.blade_stagger_deg) + " deg");
  if (t.blade_count < 0 || t.blade_count > kMaxBlades)
    return invalid("tank.blade_count", "tank.blade_count must be in [0, " +
                                           std::to_string(kMaxBlades) + "] blades, got " +
                                           std::to_string(t.blade_count));
  return std::nullopt;
}

// Fields of the analysis that do not depend on the time step.
std::optional<Refusal> checkAnalysis(const core::MixingSpec& spec, const DaemonLimits& limits) {
  const core::AnalysisSpec& a = spec.analysis;
  if (a.grid_nx < 1 || a.grid_nx > kMaxGridAxis)
    return invalid("analysis.grid_nx", "analysis.grid_nx must be in [1, " +
                                           std::to_string(kMaxGridAxis) + "] cells, got " +
                                           std::to_string(a.grid_nx));
  if (a.grid_ny < 1 || a.grid_ny > kMaxGridAxis)
    return invalid("analysis.grid_ny", "analysis.grid_ny must be in [1, " +
                                           std::to_string(kMaxGridAxis) + "] cells, got " +
                                           std::to_string(a.grid_ny));
  // 64-bit: the product of two ints in range cannot overflow it.
  const std::int64_t cells = std::int64_t{a.grid_nx} * std::int64_t{a.grid_ny};
  if (cells > limits.max_grid_cells)
    return exhausted("analysis.grid_nx",
                     "analysis.grid_nx x grid_ny = " + std::to_string(a.grid_nx) + " x " +
                         std::to_string(a.grid_ny) + " = " + std::to_string(cells) +
                         " cells exceeds the daemon's limit of " +
                         std::to_string(limits.max_grid_cells) + " cells (--max-grid-cells)");
  const std::pair<const char*, double> sizes[] = {{"analysis.cell_dx_m", a.cell_dx_m},
                                                  {"analysis.cell_dy_m", a.cell_dy_m},
                                                  {"analysis.cell_dz_m", a.cell_dz_m}};
  for (const auto& [field, v] : sizes) {
    if (auto r = inRange(field, v, kMinLengthM, kMaxLengthM, "m")) return r;
  }
  if (auto r = finiteCoordinate("analysis.grid_x_min_m", a.grid_x_min_m)) return r;
  if (auto r = finiteCoordinate("analysis.grid_y_min_m", a.grid_y_min_m)) return r;
  if (auto r = finiteCoordinate("analysis.slab_center_z_m", a.slab_center_z_m)) return r;
  if (a.samples_per_revolution < 1 || a.samples_per_revolution > kMaxSamplesPerRevolution)
    return invalid("analysis.samples_per_revolution",
                   "analysis.samples_per_revolution must be in [1, " +
                       std::to_string(kMaxSamplesPerRevolution) + "] per revolution, got " +
                       std::to_string(a.samples_per_revolution));
  if (a.trajectory_particles.size() > static_cast<std::size_t>(spec.particle_count))
    return invalid(
        "analysis.trajectory_particles",
        "analysis.trajectory_particles lists " + std::to_string(a.trajectory_particles.size()) +
            " particle ids, more than particle_count = " + std::to_string(spec.particle_count));
  if (a.trajectory_random_count < 0 || a.trajectory_random_count > spec.particle_count)
    return invalid("analysis.trajectory_random_count",
                   "analysis.trajectory_random_count must be in [0, particle_count = " +
                       std::to_string(spec.particle_count) + "] particles, got " +
                       std::to_string(a.trajectory_random_count));
  const bool tracking = !a.trajectory_particles.empty() || a.trajectory_random_count > 0;
  if (tracking && !(std::isfinite(a.trajectory_interval_s) && a.trajectory_interval_s > 0.0 &&
                    a.trajectory_interval_s <= kMaxTrajectoryIntervalS))
    return invalid("analysis.trajectory_interval_s",
                   "analysis.trajectory_interval_s must be in (0, " + num(kMaxTrajectoryIntervalS) +
                       "] s, got " + num(a.trajectory_interval_s) + " s");
  if (a.velocity_field_angles_deg.size() > kMaxVelocityAngles)
    return invalid("analysis.velocity_field_angles_deg",
                   "analysis.velocity_field_angles_deg lists " +
                       std::to_string(a.velocity_field_angles_deg.size()) + " angles, at most " +
                       std::to_string(kMaxVelocityAngles) + " allowed");
  for (std::size_t i = 0; i < a.velocity_field_angles_deg.size(); ++i) {
    const double angle = a.velocity_field_angles_deg[i];
    if (!(std::isfinite(angle) && angle >= 0.0 && angle < 360.0))
      return invalid("analysis.velocity_field_angles_deg",
                     "analysis.velocity_field_angles_deg[" + std::to_string(i) +
                         "] must be in [0, 360) deg, got " + num(angle) + " deg");
  }
  if (a.snapshot_revolutions.size() > kMaxSnapshots)
    return invalid("analysis.snapshot_revolutions",
                   "analysis.snapshot_revolutions lists " +
                       std::to_string(a.snapshot_revolutions.size()) + " revolutions, at most " +
                       std::to_string(kMaxSnapshots) + " allowed");
  return std::nullopt;
}

double rayleighTimeOf(const core::MixingSpec& spec) {
  return core::rayleighTime(core::baseScene(spec));
}

double timeStepOf(const core::MixingSpec& spec, double rayleigh_time_s) {
  return spec.time_step_s > 0.0 ? spec.time_step_s : spec.rayleigh_fraction * rayleigh_time_s;
}

// The JobSpec field a core::validate message is about: its leading dotted
// identifier, mapped where the core speaks of a derived scene quantity.
std::string fieldOfCoreMessage(const std::string& message) {
  std::size_t end = 0;
  while (end < message.size() && (std::isalnum(static_cast<unsigned char>(message[end])) ||
                                  message[end] == '_' || message[end] == '.')) {
    ++end;
  }
  const std::string head = message.substr(0, end);
  if (head == "time") return "time_step_s";  // "time step X s exceeds the stability limit"
  if (head == "semi_axes") return "semi_axis_long_m";
  if (head == "walls" || head == "domain_min") return "tank";
  if (head.empty()) return "spec";
  return head;
}

}  // namespace

CostEstimate estimateCost(const core::MixingSpec& spec) {
  CostEstimate c;
  const core::AnalysisSpec& a = spec.analysis;
  c.rayleigh_time_s = rayleighTimeOf(spec);
  c.time_step_s = timeStepOf(spec, c.rayleigh_time_s);
  c.stir_time_s = spec.revolutions * 60.0 / spec.rpm;
  int pours = 1;
  switch (spec.fill) {
    case core::FillMode::kLayered:
      pours = 2;
      break;
    case core::FillMode::kAllAtOnce:
      pours = 1;
      break;
  }
  c.fill_time_s = pours * core::kMaxSettleTimeS;
  c.steps = (c.fill_time_s + c.stir_time_s) / c.time_step_s;
  c.grain_steps = c.steps * spec.particle_count;
  // As MixingRun counts them: the settled bed, then one per 1/spr revolution.
  c.samples =
      1 + static_cast<std::int64_t>(std::floor(spec.revolutions * a.samples_per_revolution + 1e-9));
  const std::int64_t tracked = std::min<std::int64_t>(
      spec.particle_count,
      static_cast<std::int64_t>(a.trajectory_particles.size()) + a.trajectory_random_count);
  if (tracked > 0) {
    // One point at t = 0 and one per interval; an interval shorter than the
    // step still records one point per interval (several per step).
    // Clamped without dividing, so that a tiny interval cannot overflow.
    const double per_particle = a.trajectory_interval_s * 1e15 < c.stir_time_s
                                    ? 1e15
                                    : std::floor(c.stir_time_s / a.trajectory_interval_s) + 1.0;
    c.trajectory_points = static_cast<std::int64_t>(std::min(per_particle * tracked, 9e18));
  }
  const std::int64_t cells = std::int64_t{a.grid_nx} * a.grid_ny;
  if (!a.velocity_field_angles_deg.empty()) {
    // One field per angle in every revolution begun.
    const double fields = (std::floor(spec.revolutions) + 1.0) *
                          static_cast<double>(a.velocity_field_angles_deg.size());
    c.velocity_cells = static_cast<std::int64_t>(std::min(fields * cells, 9e18));
  }
  // Trajectories and velocity fields are held by the run until it ends, then
  // copied into storage records: counted twice. A checkpoint is taken (and
  // copied once into SQLite) after every sample.
  c.memory_bytes = spec.particle_count * (kBytesPerGrain + 2 * kCheckpointBytesPerGrain) +
                   2.0 * kBytesPerTrajectoryPoint * static_cast<double>(c.trajectory_points) +
                   2.0 * kBytesPerVelocityCell * static_cast<double>(c.velocity_cells) +
                   kBytesPerGridCell * static_cast<double>(cells);
  return c;
}

std::optional<Refusal> admitJob(const core::MixingSpec& spec, const DaemonLimits& limits,
                                CostEstimate* cost_out) {
  // --- each field in its own range -------------------------------------------
  if (spec.particle_count < 2 || spec.particle_count > 10'000'000)
    return invalid("particle_count", "particle_count must be in [2, 10000000] grains, got " +
                                         std::to_string(spec.particle_count));
  if (spec.particle_count > limits.max_particles)
    return exhausted("particle_count", "particle_count = " + std::to_string(spec.particle_count) +
                                           " grains exceeds the daemon's limit of " +
                                           std::to_string(limits.max_particles) +
                                           " grains (--max-particles)");
  if (auto r = inRange("semi_axis_long_m", spec.semi_axis_long_m, kMinLengthM, 0.05, "m")) return r;
  if (auto r = inRange("semi_axis_short_m", spec.semi_axis_short_m, kMinLengthM, 0.05, "m"))
    return r;
  if (spec.shape.kind == core::ShapeKind::kMultisphere &&
      (spec.shape.spheres < 2 || spec.shape.spheres > 32))
    return invalid("shape.spheres",
                   "shape.spheres must be in [2, 32] spheres for a multisphere, got " +
                       std::to_string(spec.shape.spheres));
  if (auto r = checkMaterial(spec.particle_material, "particle_material")) return r;
  if (auto r = checkMaterial(spec.wall_material, "wall_material")) return r;
  if (auto r = checkContact(spec.particle_particle, "particle_particle")) return r;
  if (auto r = checkContact(spec.particle_wall, "particle_wall")) return r;
  if (auto r = checkTank(spec.tank)) return r;
  if (auto r = inRange("rpm", spec.rpm, kMinRpm, kMaxRpm, "rev/min")) return r;
  const double tip_radius_m =
      spec.tank.blade_count > 0 ? spec.tank.blade_reach_m : spec.tank.shaft_radius_m;
  const double max_tip_m_s = kTipSpeedFractionOfHealthLimit * core::HealthLimits{}.max_speed_m_s;
  const double tip_m_s = core::shaftOmegaRadS(spec.rpm) * tip_radius_m;
  if (tip_m_s > max_tip_m_s)
    return invalid(
        "rpm", "rpm = " + num(spec.rpm) + " rev/min drives the blade tips (" + num(tip_radius_m) +
                   " m from the axis) at " + num(tip_m_s) + " m/s, above " + num(max_tip_m_s) +
                   " m/s (a fifth of the engine's runaway-speed limit of " +
                   num(core::HealthLimits{}.max_speed_m_s) + " m/s); use rpm <= " +
                   num(max_tip_m_s / tip_radius_m * 60.0 / (2.0 * std::numbers::pi)) + " rev/min");
  if (!(std::isfinite(spec.revolutions) && spec.revolutions > 0.0 &&
        spec.revolutions <= kMaxRevolutions))
    return invalid("revolutions", "revolutions must be in (0, " + num(kMaxRevolutions) +
                                      "] rev, got " + num(spec.revolutions) + " rev");
  if (!std::isfinite(spec.time_step_s) || spec.time_step_s < 0.0)
    return invalid("time_step_s",
                   "time_step_s must be >= 0 s (0 = rayleigh_fraction x the "
                   "Rayleigh time), got " +
                       num(spec.time_step_s) + " s");
  if (spec.time_step_s == 0.0) {
    if (auto r = inRange("rayleigh_fraction", spec.rayleigh_fraction, kMinRayleighFraction, 1.0,
                         "(fraction of the Rayleigh time)"))
      return r;
  }
  if (auto r = checkAnalysis(spec, limits)) return r;

  // --- the time step against the grain's Rayleigh time -------------------------
  // Every factor of T_R is bounded now, so it is finite and positive.
  const double rayleigh_s = rayleighTimeOf(spec);
  if (spec.time_step_s > 0.0) {
    if (spec.time_step_s < kMinRayleighFraction * rayleigh_s)
      return invalid(
          "time_step_s",
          "time_step_s = " + num(spec.time_step_s) + " s is below " + num(kMinRayleighFraction) +
              " x the Rayleigh time T_R = " + num(rayleigh_s) +
              " s of this grain; use time_step_s >= " + num(kMinRayleighFraction * rayleigh_s) +
              " s (or 0 for rayleigh_fraction x T_R)");
    const double stable_s = core::stableTimeStep(core::baseScene(spec));
    if (spec.time_step_s > stable_s)
      return invalid("time_step_s", "time_step_s = " + num(spec.time_step_s) +
                                        " s exceeds the stability limit of this scene, " +
                                        num(stable_s) + " s (T_R = " + num(rayleigh_s) + " s)");
  }

  // --- the physics, through the core -------------------------------------------
  // Safe now: blade_count and every length are bounded, so the scene it
  // builds is small and every product it forms is finite.
  if (const core::Status s = core::validate(spec); !s.ok())
    return invalid(fieldOfCoreMessage(s.error().message), s.error().message);

  // --- the cost, against the daemon's limits -------------------------------------
  const CostEstimate c = estimateCost(spec);
  if (cost_out) *cost_out = c;
  const core::AnalysisSpec& a = spec.analysis;
  const double sample_interval_s = 60.0 / spec.rpm / a.samples_per_revolution;
  if (sample_interval_s < c.time_step_s)
    return invalid("analysis.samples_per_revolution",
                   "analysis.samples_per_revolution = " + std::to_string(a.samples_per_revolution) +
                       " per revolution at " + num(spec.rpm) + " rev/min samples every " +
                       num(sample_interval_s) + " s, shorter than the time step " +
                       num(c.time_step_s) + " s; use at most " +
                       num(std::floor(60.0 / spec.rpm / c.time_step_s)) + " per revolution");
  if (c.samples > limits.max_samples)
    return exhausted("analysis.samples_per_revolution",
                     "revolutions x analysis.samples_per_revolution gives " +
                         std::to_string(c.samples) + " samples, above the daemon's limit of " +
                         std::to_string(limits.max_samples) + " samples (--max-samples)");
  const bool tracking = !a.trajectory_particles.empty() || a.trajectory_random_count > 0;
  if (tracking && a.trajectory_interval_s < c.time_step_s)
    return invalid("analysis.trajectory_interval_s",
                   "analysis.trajectory_interval_s = " + num(a.trajectory_interval_s) +
                       " s is shorter than the time step " + num(c.time_step_s) +
                       " s; use an interval >= the time step");
  if (c.trajectory_points > limits.max_trajectory_points)
    return exhausted("analysis.trajectory_interval_s",
                     "the trajectories would hold " + std::to_string(c.trajectory_points) +
                         " points (" + num(c.stir_time_s) + " s of stirring every " +
                         num(a.trajectory_interval_s) +
                         " s per tracked particle), above the daemon's limit of " +
                         std::to_string(limits.max_trajectory_points) +
                         " points (--max-trajectory-points); lengthen "
                         "analysis.trajectory_interval_s or track fewer particles");
  if (c.velocity_cells > limits.max_velocity_cells)
    return exhausted("analysis.velocity_field_angles_deg",
                     "the velocity fields (analysis.velocity_field_angles_deg at every "
                     "revolution, analysis.grid_nx x grid_ny cells each) would hold " +
                         std::to_string(c.velocity_cells) + " cells, above the daemon's limit of " +
                         std::to_string(limits.max_velocity_cells) +
                         " cells (--max-velocity-cells)");
  if (c.steps > static_cast<double>(limits.max_steps)) {
    const bool stirring = c.stir_time_s >= c.fill_time_s;
    const std::string field =
        stirring ? "revolutions" : (spec.time_step_s > 0.0 ? "time_step_s" : "rayleigh_fraction");
    return exhausted(field,
                     "estimated " + num(c.steps) + " time steps (fill up to " + num(c.fill_time_s) +
                         " s + stirring " + num(c.stir_time_s) +
                         " s = revolutions x 60 / rpm, at a step of " + num(c.time_step_s) +
                         " s) exceeds the daemon's limit of " + std::to_string(limits.max_steps) +
                         " steps (--max-steps); reduce revolutions, raise rpm or the time step "
                         "(" +
                         field + ")");
  }
  if (c.grain_steps > limits.max_grain_steps)
    return exhausted("particle_count",
                     "estimated " + num(c.grain_steps) + " grain-steps (" + num(c.steps) +
                         " time steps x particle_count " + std::to_string(spec.particle_count) +
                         ") exceeds the daemon's limit of " + num(limits.max_grain_steps) +
                         " (--max-grain-steps); use fewer particles or a shorter run");
  if (c.memory_bytes > static_cast<double>(limits.max_memory_bytes))
    return exhausted("particle_count",
                     "estimated memory " + num(c.memory_bytes / 1e6) +
                         " MB (particle_count, trajectories, velocity fields) exceeds the "
                         "daemon's limit of " +
                         num(static_cast<double>(limits.max_memory_bytes) / 1e6) +
                         " MB per job (--max-job-memory-mb)");
  return std::nullopt;
}

}  // namespace ustir::server
