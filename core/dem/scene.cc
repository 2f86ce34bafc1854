#include "core/dem/scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "core/dem/state/pair_params.h"

namespace ustir::core {

namespace {

template <typename... Args>
Error bad(Args&&... args) {
  std::ostringstream os;
  os.precision(6);
  (os << ... << args);
  return invalidArgument(os.str());
}
}  // namespace

double rayleighTime(const SceneDef& s) {
  // Rayleigh wave time over the grain's minor semi-axis r (s):
  // T_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766) (Li, Xu & Thornton 2005).
  const Material& m = s.particle_material;
  const double r = s.semi_axes.minCoeff();
  return std::numbers::pi * r * std::sqrt(m.density_kg_m3 / m.shear_modulus_pa) / (0.1631 * m.poisson + 0.8766);
}

double stableTimeStep(const SceneDef& s) {
  // Velocity Verlet is stable for omega dt < 2 on a linear spring; the Hertz
  // stiffness S_n = 2 E* sqrt(R* delta_n) grows with overlap, so take it at
  // the overlap limit, with the largest R* the grain can present (its
  // largest Gaussian radius, halved against another grain).
  const double a = s.semi_axes.maxCoeff(), c = s.semi_axes.minCoeff();
  const double b = s.semi_axes.sum() - a - c;
  const double Rg_max = s.shape.kind == ShapeKind::kSphere ? std::cbrt(a * b * c) : a * b / c;
  const double delta = s.health.max_overlap_fraction * c;
  const double mass = s.particle_material.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * a * b * c;
  const PairParams pp =
      makePairParams(s.particle_material, s.particle_material, s.particle_particle);
  const PairParams pw = makePairParams(s.particle_material, s.wall_material, s.particle_wall);
  const double S_pp = 2.0 * pp.E_star * std::sqrt(0.5 * Rg_max * delta);
  const double S_pw = 2.0 * pw.E_star * std::sqrt(Rg_max * delta);
  const double w2 = std::max(S_pp / (0.5 * mass), S_pw / mass);
  return std::min(rayleighTime(s), 2.0 / std::sqrt(w2));
}

double effectiveTimeStep(const SceneDef& s) {
  return s.time_step_s > 0 ? s.time_step_s : s.rayleigh_fraction * rayleighTime(s);
}

Status validate(const SceneDef& s) {
  if (!s.semi_axes.allFinite() || (s.semi_axes.array() <= 0).any())
    return bad("semi_axes must be finite and > 0, got (", s.semi_axes.x(), ", ", s.semi_axes.y(),
               ", ", s.semi_axes.z(), ") m");
  if (s.shape.kind == ShapeKind::kMultisphere) {
    if (s.shape.spheres < 2 || s.shape.spheres > 32)
      return bad("shape: multisphere:N needs N in 2..32, got ", s.shape.spheres);
    if (s.semi_axes.x() < s.semi_axes.y() || s.semi_axes.x() < s.semi_axes.z())
      return bad("semi_axes.x must be the longest for multisphere (spheres lie along body x)");
  }
  if (Status st = validateMaterial(s.particle_material, "particle_material"); !st.ok()) return st;
  if (Status st = validateMaterial(s.wall_material, "wall_material"); !st.ok()) return st;
  if (Status st = validateContact(s.particle_particle, "particle_particle"); !st.ok()) return st;
  if (Status st = validateContact(s.particle_wall, "particle_wall"); !st.ok()) return st;
  if (!s.gravity.allFinite()) return bad("gravity must be finite");
  if (!(s.health.max_speed_m_s > 0)) return bad("health.max_speed_m_s must be > 0");
  if (!(s.health.max_overlap_fraction > 0 && s.health.max_overlap_fraction < 1))
    return bad("health.max_overlap_fraction must be in (0, 1), got ",
               s.health.max_overlap_fraction);
  if (s.time_step_s < 0 || !std::isfinite(s.time_step_s))
    return bad("time_step_s must be >= 0 (0 = rayleigh_fraction x Rayleigh time), got ",
               s.time_step_s);
  if (s.time_step_s == 0 && !(s.rayleigh_fraction > 0 && s.rayleigh_fraction <= 1))
    return bad("rayleigh_fraction must be in (0, 1], got ", s.rayleigh_fraction);
  const double dt = effectiveTimeStep(s), dt_max = stableTimeStep(s);
  if (dt > dt_max)
    return bad("time step ", dt, " s exceeds the stability limit ", dt_max,
               " s (the smaller of the Rayleigh time T_R = ", rayleighTime(s),
               " s and 2/omega of the stiffest Hertz contact at the overlap limit); use "
               "rayleigh_fraction <= ",
               dt_max / rayleighTime(s), " or time_step_s <= ", dt_max);
  if (!(s.skin_m >= 0)) return bad("skin_m must be >= 0, got ", s.skin_m);
  if (s.reorder_steps < 0) return bad("reorder_steps must be >= 0, got ", s.reorder_steps);
  if (!s.domain_min.allFinite() || !s.domain_max.allFinite() ||
      (s.domain_min.array() >= s.domain_max.array()).any())
    return bad("domain_min must be below domain_max on every axis");
  if (s.walls.size() > 32000) return bad("walls: at most 32000");
  for (std::size_t w = 0; w < s.walls.size(); ++w)
    if (Status st =
            validateWall(s.walls[w], "walls[" + std::to_string(w) + "] (" + s.walls[w].name + ")");
        !st.ok())
      return st;
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    const ParticleState& p = s.particles[i];
    const std::string f = "particles[" + std::to_string(i) + "]";
    if (!p.position.allFinite() || !p.velocity.allFinite() || !p.angular_velocity.allFinite() ||
        !p.orientation.coeffs().allFinite())
      return bad(f, " has a non-finite position, velocity or orientation");
    if (std::abs(p.orientation.norm() - 1.0) > 1e-6)
      return bad(f, ".orientation must be a unit quaternion, |q| = ", p.orientation.norm());
    if ((p.position.array() < s.domain_min.array()).any() ||
        (p.position.array() > s.domain_max.array()).any())
      return bad(f, ".position (", p.position.x(), ", ", p.position.y(), ", ", p.position.z(),
                 ") m is outside the domain box");
  }
  return okStatus();
}

}  // namespace ustir::core
