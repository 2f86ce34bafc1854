// Hertz-Mindlin (no slip) contact law, composed from sub-models (after LAMMPS
// src/GRANULAR/gran_sub_mod_*.h and HOOMD-blue's template evaluators). Each
// sub-model is a tiny struct with an inline pure function; ContactLaw<...>
// combines them at compile time, so a scene without friction or without
// rolling resistance compiles and runs no such term and keeps no history
// for it. The combination is chosen once per job (step/make_engine.h), outside the
// pair loop.
//
// Each term is written once, for a scalar type T that is double (one
// contact) or lanes::V (four contacts side by side, contact/pair_pass.h's AVX2 pair
// kernel), on lanes::V3T<T> and in the operations and order of the Eigen
// expressions it replaces (lanes.h): both give the same bits. Both ways of
// a contact-to-contact choice are computed and selected (lanes::select),
// with operands chosen so that neither way raises a floating-point
// exception. A term states whether it has the lane form (kHasLanes); the
// AVX2 kernel runs only for a law all of whose terms have it.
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
#include "core/dem/lanes.h"
#include "core/dem/state/pair_params.h"

namespace ustir::core {

// What one contact produces.
struct ContactForce {
  Vec3 force = Vec3::Zero();  // on body i (body j gets -force), N
  double F_n = 0;             // elastic normal force magnitude, N (for rolling and Coulomb)
};
template <typename T>
struct ContactForceOf {
  lanes::V3T<T> force;
  T F_n;
};

// With T = lanes::V the functions below pass 32-byte vectors by value (see
// lanes.h): they are always inlined into code compiled for AVX2.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

// --- Sub-models ----------------------------------------------------------

// The normal state of a contact: Hertz contact radius a = sqrt(R* delta_n)
// (m), stiffness S_n = 2 E* a (N/m), elastic force F_n (N), eq. (2), and the
// damping coefficient of eq. (3), -2 sqrt(5/6) beta sqrt(S_n m*) (N s/m).
template <typename T>
struct NormalStateOf {
  T a, S_n, F_n, c_n;
};
using NormalState = NormalStateOf<double>;

struct HertzNormal {
  static constexpr bool kHasLanes = true;
  // A contact apart (delta_n <= 0) has no normal state: callers drop its
  // result (a lane of four may hold one that the cheap test let through),
  // and it is evaluated at delta_n = 1 m so that it takes no square root
  // of a negative number.
  template <typename T>
  [[gnu::always_inline]] static inline NormalStateOf<T> evaluate(const PairParams& p,
                                                                 const T& delta_n, const T& R_eff,
                                                                 double m_eff) {
    const T dn = lanes::select(delta_n <= 0.0, lanes::splat<T>(1.0), delta_n);
    NormalStateOf<T> s;
    s.a = lanes::sqrt(R_eff * dn);
    s.S_n = 2.0 * p.E_star * s.a;
    s.F_n = (4.0 / 3.0) * p.E_star * s.a * dn;
    s.c_n = p.damping_n * lanes::sqrt(s.S_n * m_eff);
    return s;
  }
};

// Mindlin no-slip tangential spring with history and Coulomb cap. S_t =
// 8 G* a = (4 G*/E*) S_n, so the damping of eq. (5) is c_n sqrt(4 G*/E*).
struct MindlinTangential {
  static constexpr bool kNeedsHistory = true;
  static constexpr bool kHasLanes = true;
  template <typename T>
  [[gnu::always_inline]] static inline lanes::V3T<T> force(const PairParams& p,
                                                           const ContactGeometryOf<T>& g,
                                                           const lanes::V3T<T>& v_t,
                                                           const NormalStateOf<T>& ns, double dt,
                                                           lanes::V3T<T>& delta_t) {
    using V3 = lanes::V3T<T>;
    // Rotate the stored displacement into the current tangent plane,
    // keeping its length (the contact frame turns with the bodies):
    // delta' = (delta - (delta.n) n) sqrt(|delta|^2 / |delta - (delta.n) n|^2),
    // unchanged where delta.n = 0, and not rescaled where the turned
    // displacement is zero (so a new contact, delta = 0, divides by 1, not
    // 0 / 0).
    const T dn = lanes::dot(delta_t, g.normal);
    const T len2_old = lanes::squaredNorm(delta_t);
    V3 turned = delta_t - dn * g.normal;
    const T len2_new = lanes::squaredNorm(turned);
    const auto turns = len2_new > 0.0;
    const T ratio = len2_old / lanes::select(turns, len2_new, lanes::splat<T>(1.0));
    turned = lanes::select(turns, turned * lanes::sqrt(ratio), turned);
    V3 delta = lanes::select(dn != 0.0, turned, delta_t);
    delta = delta + v_t * lanes::splat<T>(dt);
    const T S_t = 8.0 * p.G_star * ns.a;
    V3 F_t = -S_t * delta - (ns.c_n * p.t_over_n_damping) * v_t;
    // Coulomb: where |F_t| > mu_s F_n the contact slides, F_t is scaled to
    // mu_s F_n and delta_t reset to -F_t / S_t (scaling by 1 and keeping
    // delta give the unscaled results exactly). The 1e-300 floor keeps a
    // sticking contact's unused scale finite (|F_t| = 0: no 0 / 0).
    const T cap = p.mu_s * ns.F_n;
    const T mag2 = lanes::squaredNorm(F_t);
    const auto slides = mag2 > cap * cap;
    const T scale = cap / lanes::sqrt(lanes::select(mag2 < 1e-300, lanes::splat<T>(1e-300), mag2));
    F_t = F_t * lanes::select(slides, scale, lanes::splat<T>(1.0));
    delta_t = lanes::select(slides, -F_t / S_t, delta);
    return F_t;
  }
};

struct NoTangential {
  static constexpr bool kNeedsHistory = false;
  static constexpr bool kHasLanes = true;
  template <typename T>
  [[gnu::always_inline]] static inline lanes::V3T<T> force(const PairParams&,
                                                           const ContactGeometryOf<T>&,
                                                           const lanes::V3T<T>&,
                                                           const NormalStateOf<T>&, double,
                                                           lanes::V3T<T>&) {
    return {T{}, T{}, T{}};
  }
};

// T_r = -mu_r F_n |r_c| omega_hat on a body at one contact: the lever |r_c|
// (m) per contact, the torque (N m) once the body's omega_hat is known.
struct ConstantDirectionalRolling {
  static constexpr bool kActive = true;
  static constexpr bool kHasLanes = true;
  // The unit spin direction omega_hat of a body spinning at omega (rad/s),
  // zero when it does not spin; computed once per body per step.
  static inline Vec3 direction(const Vec3& omega) {
    const double w = omega.norm();
    return w > 0.0 ? Vec3(omega / w) : Vec3::Zero();
  }
  // The lever |r_c| (m) of contact point r_c from the body's centre.
  template <typename T>
  [[gnu::always_inline]] static inline T lever(const lanes::V3T<T>& r) {
    return lanes::sqrt(lanes::squaredNorm(r));
  }
  // The size mu_r F_n |r_c| (N m) of one contact's torque, before the cap.
  static inline double size(double mu_r, double F_n, double lever) { return mu_r * F_n * lever; }
  // The body's rolling torque (N m) from M, the sum of its contacts' sizes
  // (N m): -min(M, M_stop) omega_hat, M_stop = |omega| / (dt inv_I_along)
  // the torque that brings the spin to rest within one step, inv_I_along =
  // omega_hat . I^-1 omega_hat (1/(kg m^2), world frame). The torque of
  // eq. (6) acts at full size on any spin however small, so on its own it
  // reverses a slow spin within a step and spins up a body whose spin is
  // round-off: the cap (the torque a rigid rolling resistance could
  // supply, Ai et al., Powder Technol. 206, 269, 2011, model A with its
  // static regime) lets it only take rotation away, and it vanishes with
  // the spin.
  // inv_I_along() gives omega_hat . I^-1 omega_hat, asked for only when
  // the body turns and has rolling contacts.
  template <typename InvIAlong>
  static inline Vec3 bodyTorque(double M, const Vec3& omega_hat, const Vec3& omega, double dt,
                                InvIAlong&& inv_I_along) {
    if (!(M > 0.0)) return Vec3::Zero();
    const double omega_norm = omega.norm();
    if (!(omega_norm > 0.0)) return Vec3::Zero();
    const double stop = omega_norm / (dt * inv_I_along());
    return -std::min(M, stop) * omega_hat;
  }
  // Torque (N m) on the body at one contact with lever arm |r_c| (m).
  template <typename T>
  [[gnu::always_inline]] static inline lanes::V3T<T> torque(double mu_r, const T& F_n,
                                                            const T& lever,
                                                            const lanes::V3T<T>& omega_hat) {
    return (-mu_r * F_n * lever) * omega_hat;
  }
  static inline Vec3 torque(double mu_r, double F_n, double lever, const Vec3& omega_hat) {
    return toVec3(torque<double>(mu_r, F_n, lever, toV3T(omega_hat)));
  }
};

struct NoRolling {
  static constexpr bool kActive = false;
  static constexpr bool kHasLanes = true;
  static inline Vec3 direction(const Vec3&) { return Vec3::Zero(); }
  template <typename T>
  [[gnu::always_inline]] static inline T lever(const lanes::V3T<T>&) {
    return T{};
  }
  template <typename T>
  [[gnu::always_inline]] static inline lanes::V3T<T> torque(double, const T&, const T&,
                                                            const lanes::V3T<T>&) {
    return {T{}, T{}, T{}};
  }
  static inline Vec3 torque(double, double, double, const Vec3&) { return Vec3::Zero(); }
  static inline double size(double, double, double) { return 0.0; }
  template <typename InvIAlong>
  static inline Vec3 bodyTorque(double, const Vec3&, const Vec3&, double, InvIAlong&&) {
    return Vec3::Zero();
  }
};

// --- The composed law ----------------------------------------------------

template <typename Tangential, typename Rolling>
struct ContactLaw {
  using TangentialModel = Tangential;
  using RollingModel = Rolling;
  // Whether every term has the lane form (T = lanes::V): the AVX2 pair
  // kernel is compiled only for such a law.
  static constexpr bool kHasLanes =
      HertzNormal::kHasLanes && Tangential::kHasLanes && Rolling::kHasLanes;

  // g.normal points from i to j; v_rel = velocity of i's surface minus j's
  // at the contact point (m/s). delta_t is the pair's tangential history.
  // F = -(F_n + c_n v_n) n + F_t, v_n = v_rel.n (> 0 approaching),
  // v_t = v_rel - v_n n. A contact with g.overlap <= 0 gives a result to
  // drop (HertzNormal).
  template <typename T>
  [[gnu::always_inline]] static inline ContactForceOf<T> evaluate(const PairParams& p,
                                                                  const ContactGeometryOf<T>& g,
                                                                  const lanes::V3T<T>& v_rel,
                                                                  double m_eff, double dt,
                                                                  lanes::V3T<T>& delta_t) {
    const NormalStateOf<T> ns = HertzNormal::evaluate(p, g.overlap, g.R_eff, m_eff);
    const T v_n = lanes::dot(v_rel, g.normal);
    ContactForceOf<T> out;
    out.F_n = ns.F_n;
    out.force = -(ns.F_n + ns.c_n * v_n) * g.normal;
    const lanes::V3T<T> v_t = v_rel - v_n * g.normal;
    // Added even when zero (NoTangential): -0 + 0 is +0.
    out.force = out.force + Tangential::force(p, g, v_t, ns, dt, delta_t);
    return out;
  }

  // The same on Eigen's vectors, for one contact.
  [[gnu::always_inline]] static inline ContactForce evaluate(const PairParams& p,
                                                             const ContactGeometry& g,
                                                             const Vec3& v_rel, double m_eff,
                                                             double dt, Vec3& delta_t) {
    lanes::V3T<double> history = toV3T(delta_t);
    const ContactForceOf<double> cf =
        evaluate<double>(p, geometryOf(g), toV3T(v_rel), m_eff, dt, history);
    delta_t = toVec3(history);
    ContactForce out;
    out.force = toVec3(cf.force);
    out.F_n = cf.F_n;
    return out;
  }
};

#pragma GCC diagnostic pop

}  // namespace ustir::core
