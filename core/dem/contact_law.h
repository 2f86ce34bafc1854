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
};

PairParams makePairParams(const Material& a, const Material& b, const ContactParams& c);

// What one contact produces.
struct ContactForce {
  Vec3 force = Vec3::Zero();  // on body i (body j gets -force), N
  double F_n = 0;             // elastic normal force magnitude, N (for rolling and Coulomb)
};

// --- Sub-models ----------------------------------------------------------

struct HertzNormal {
  // Returns the elastic normal force magnitude and the stiffness S_n.
  static inline double force(const PairParams& p, double delta_n, double R_eff, double* S_n) {
    const double a = std::sqrt(R_eff * delta_n);  // contact radius (m)
    *S_n = 2.0 * p.E_star * a;
    return (4.0 / 3.0) * p.E_star * a * delta_n;
  }
};

struct HertzMindlinDamping {
  // Damping coefficient (N s/m) for stiffness S and effective mass m*.
  static inline double coefficient(const PairParams& p, double S, double m_eff) {
    return -2.0 * std::sqrt(5.0 / 6.0) * p.beta * std::sqrt(S * m_eff);
  }
};

// Mindlin no-slip tangential spring with history and Coulomb cap.
struct MindlinTangential {
  static constexpr bool kNeedsHistory = true;
  static inline Vec3 force(const PairParams& p, const ContactGeometry& g, const Vec3& v_t,
                           double F_n, double m_eff, double dt, Vec3& delta_t) {
    // Rotate the stored displacement into the current tangent plane,
    // keeping its length (the contact frame turns with the bodies).
    const double len = delta_t.norm();
    delta_t -= delta_t.dot(g.normal) * g.normal;
    const double len2 = delta_t.norm();
    if (len2 > 0.0) delta_t *= len / len2;
    delta_t += v_t * dt;
    const double S_t = 8.0 * p.G_star * std::sqrt(g.R_eff * g.overlap);
    Vec3 F_t = -S_t * delta_t - HertzMindlinDamping::coefficient(p, S_t, m_eff) * v_t;
    const double cap = p.mu_s * F_n;
    const double mag = F_t.norm();
    if (mag > cap) {
      F_t *= cap / mag;
      delta_t = -F_t / S_t;
    }
    return F_t;
  }
};

struct NoTangential {
  static constexpr bool kNeedsHistory = false;
  static inline Vec3 force(const PairParams&, const ContactGeometry&, const Vec3&, double, double,
                           double, Vec3&) {
    return Vec3::Zero();
  }
};

struct ConstantDirectionalRolling {
  static constexpr bool kActive = true;
  // Torque (N m) on a body spinning at omega, contact at lever arm |r_c| (m).
  static inline Vec3 torque(double mu_r, double F_n, double lever, const Vec3& omega) {
    const double w = omega.norm();
    if (w <= 0.0) return Vec3::Zero();
    return (-mu_r * F_n * lever / w) * omega;
  }
};

struct NoRolling {
  static constexpr bool kActive = false;
  static inline Vec3 torque(double, double, double, const Vec3&) { return Vec3::Zero(); }
};

// --- The composed law ----------------------------------------------------

template <typename Tangential, typename Rolling>
struct ContactLaw {
  using TangentialModel = Tangential;
  using RollingModel = Rolling;

  // g.normal points from i to j; v_rel = velocity of i's surface minus j's
  // at the contact point (m/s). delta_t is the pair's tangential history.
  static inline ContactForce evaluate(const PairParams& p, const ContactGeometry& g,
                                      const Vec3& v_rel, double m_eff, double dt, Vec3& delta_t) {
    double S_n = 0.0;
    const double F_n = HertzNormal::force(p, g.overlap, g.R_eff, &S_n);
    const double v_n = v_rel.dot(g.normal);  // > 0 approaching
    const double F_nd = HertzMindlinDamping::coefficient(p, S_n, m_eff) * v_n;
    ContactForce out;
    out.F_n = F_n;
    out.force = -(F_n + F_nd) * g.normal;
    const Vec3 v_t = v_rel - v_n * g.normal;
    out.force += Tangential::force(p, g, v_t, F_n, m_eff, dt, delta_t);
    return out;
  }
};

}  // namespace ustir::core
