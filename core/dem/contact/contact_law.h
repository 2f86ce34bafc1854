// Hertz-Mindlin (no slip) contact law, composed from sub-models (after LAMMPS
// src/GRANULAR/gran_sub_mod_*.h and HOOMD-blue's template evaluators). Each
// sub-model is a tiny struct with an inline pure function; ContactLaw<...>
// combines them at compile time, so a scene without friction or without
// rolling resistance compiles and runs no such term and keeps no history
// for it. The combination is chosen once per job (engine.cc), outside the
// pair loop.
//
// Symbols (SI), after Liu et al. 2015 eqs. (2)-(6) and EDEM's Hertz-Mindlin:
//   delta_n  normal overlap (m)            R*   effective radius (m)
//   E*       effective Young's modulus (Pa): 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2
//   G*       effective shear modulus (Pa):   1/G* = (2-nu1)/G1 + (2-nu2)/G2
//   m*       effective mass (kg): m1 m2 / (m1 + m2), m1 against a wall
//   e        restitution; beta = ln e / sqrt(ln^2 e + pi^2)  (<= 0)
//   S_n      normal stiffness (N/m) = 2 E* sqrt(R* delta_n)
//   S_t      tangential stiffness (N/m) = 8 G* sqrt(R* delta_n)
//   F_n      = 4/3 E* sqrt(R*) delta_n^(3/2)                         eq. (2)
//   F_n^d    = -2 sqrt(5/6) beta sqrt(S_n m*) v_n                     eq. (3)
//   F_t      = -S_t delta_t, delta_t the tangential displacement      eq. (4)
//   F_t^d    = -2 sqrt(5/6) beta sqrt(S_t m*) v_t                     eq. (5)
//   |F_t + F_t^d| <= mu_s F_n (Coulomb); when it would exceed, the
//   tangential force is mu_s F_n along it and delta_t is reset to match.
//   T_r      = -mu_r F_n |r_c| omega_hat (constant directional torque,
//              EDEM's rolling friction; the mu_r of eq. (6))
#pragma once

#include <algorithm>
#include <cmath>

#include "core/dem/geometry/contact_geometry.h"

namespace ustir::core {

// Per material pair, computed once per job.
struct PairParams {
  double E_star = 0;  // Pa
  double G_star = 0;  // Pa
  double beta = 0;    // dimensionless, <= 0
  double mu_s = 0;    // static friction
  double mu_r = 0;    // rolling friction
  // Derived once (so the pair loop takes no square root for them):
  double damping_n = 0;         // -2 sqrt(5/6) beta (dimensionless, >= 0)
  double t_over_n_damping = 0;  // sqrt(S_t / S_n) = sqrt(4 G* / E*)
};

PairParams makePairParams(const Material& a, const Material& b, const ContactParams& c);

// What one contact produces.
struct ContactForce {
  Vec3 force = Vec3::Zero();  // on body i (body j gets -force), N
  double F_n = 0;             // elastic normal force magnitude, N (for rolling and Coulomb)
};

// --- Sub-models ----------------------------------------------------------

// The normal state of a contact: Hertz contact radius a = sqrt(R* delta_n)
// (m), stiffness S_n = 2 E* a (N/m), elastic force F_n (N), eq. (2), and the
// damping coefficient of eq. (3), -2 sqrt(5/6) beta sqrt(S_n m*) (N s/m).
struct NormalState {
  double a, S_n, F_n, c_n;
};

struct HertzNormal {
  static inline NormalState evaluate(const PairParams& p, double delta_n, double R_eff,
                                     double m_eff) {
    NormalState s;
    s.a = std::sqrt(R_eff * delta_n);
    s.S_n = 2.0 * p.E_star * s.a;
    s.F_n = (4.0 / 3.0) * p.E_star * s.a * delta_n;
    s.c_n = p.damping_n * std::sqrt(s.S_n * m_eff);
    return s;
  }
};

// Mindlin no-slip tangential spring with history and Coulomb cap. S_t =
// 8 G* a = (4 G*/E*) S_n, so the damping of eq. (5) is c_n sqrt(4 G*/E*).
struct MindlinTangential {
  static constexpr bool kNeedsHistory = true;
  static inline Vec3 force(const PairParams& p, const ContactGeometry& g, const Vec3& v_t,
                           const NormalState& ns, double dt, Vec3& delta_t) {
    // Rotate the stored displacement into the current tangent plane,
    // keeping its length (the contact frame turns with the bodies).
    const double dn = delta_t.dot(g.normal);
    if (dn != 0.0) {
      const double len2_old = delta_t.squaredNorm();
      delta_t -= dn * g.normal;
      const double len2_new = delta_t.squaredNorm();
      if (len2_new > 0.0) delta_t *= std::sqrt(len2_old / len2_new);
    }
    delta_t += v_t * dt;
    const double S_t = 8.0 * p.G_star * ns.a;
    const double F_n = ns.F_n;
    Vec3 F_t = -S_t * delta_t - (ns.c_n * p.t_over_n_damping) * v_t;
    const double cap = p.mu_s * F_n;
    const double mag2 = F_t.squaredNorm();
    // Whether the contact slides varies from contact to contact: computed
    // both ways and selected, without a branch (scaling by 1 and keeping
    // delta_t give the unscaled results exactly).
    const bool slides = mag2 > cap * cap;
    const double scale = cap / std::sqrt(std::max(mag2, 1e-300));
    F_t *= slides ? scale : 1.0;
    const Vec3 delta_slid = -F_t / S_t;
    delta_t = slides ? delta_slid : delta_t;
    return F_t;
  }
};

struct NoTangential {
  static constexpr bool kNeedsHistory = false;
  static inline Vec3 force(const PairParams&, const ContactGeometry&, const Vec3&,
                           const NormalState&, double, Vec3&) {
    return Vec3::Zero();
  }
};

struct ConstantDirectionalRolling {
  static constexpr bool kActive = true;
  // The unit spin direction omega_hat of a body spinning at omega (rad/s),
  // zero when it does not spin; computed once per body per step.
  static inline Vec3 direction(const Vec3& omega) {
    const double w = omega.norm();
    return w > 0.0 ? Vec3(omega / w) : Vec3::Zero();
  }
  // Torque (N m) on the body at one contact with lever arm |r_c| (m).
  static inline Vec3 torque(double mu_r, double F_n, double lever, const Vec3& omega_hat) {
    return (-mu_r * F_n * lever) * omega_hat;
  }
};

struct NoRolling {
  static constexpr bool kActive = false;
  static inline Vec3 direction(const Vec3&) { return Vec3::Zero(); }
  static inline Vec3 torque(double, double, double, const Vec3&) { return Vec3::Zero(); }
};

// --- The composed law ----------------------------------------------------

template <typename Tangential, typename Rolling>
struct ContactLaw {
  using TangentialModel = Tangential;
  using RollingModel = Rolling;

  // g.normal points from i to j; v_rel = velocity of i's surface minus j's
  // at the contact point (m/s). delta_t is the pair's tangential history.
  [[gnu::always_inline]] static inline ContactForce evaluate(const PairParams& p,
                                                             const ContactGeometry& g,
                                                             const Vec3& v_rel, double m_eff,
                                                             double dt, Vec3& delta_t) {
    const NormalState ns = HertzNormal::evaluate(p, g.overlap, g.R_eff, m_eff);
    const double v_n = v_rel.dot(g.normal);  // > 0 approaching
    ContactForce out;
    out.F_n = ns.F_n;
    out.force = -(ns.F_n + ns.c_n * v_n) * g.normal;
    const Vec3 v_t = v_rel - v_n * g.normal;
    out.force += Tangential::force(p, g, v_t, ns, dt, delta_t);
    return out;
  }
};

}  // namespace ustir::core
