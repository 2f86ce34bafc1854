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
// The normal force of eqs. (2)-(3) is integrated over each step as a window
// impulse (HertzNormal, below), which returns the input e over the step.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/dem/geometry/contact_geometry.h"
#include "core/dem/lanes.h"
#include "core/dem/state/pair_list.h"
#include "core/dem/state/pair_params.h"

namespace ustir::core {

// What one contact produces.
struct ContactForce {
  Vec3 force = Vec3::Zero();  // on body i (body j gets -force), N
  double F_n = 0;             // elastic normal force magnitude, N (for rolling and Coulomb)
  bool active = false;        // the contact acts (else force and F_n are zero)
};
template <typename T>
struct ContactForceOf {
  lanes::V3T<T> force;
  T F_n;
  decltype(T{} < T{}) active;
};

// With T = lanes::V the functions below pass 32-byte vectors by value (see
// lanes.h): they are always inlined into code compiled for AVX2.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

// --- Sub-models ----------------------------------------------------------

// The normal contact over the time step: a window impulse.
//
// The continuous law is Hertz's elastic force with the damping of eq. (3),
//   F = k delta^(3/2) + c0 delta^(1/4) delta',
//   k = (4/3) E* sqrt(R*) (N/m^1.5),  c0 = damping_n sqrt(2 E* sqrt(R*) m*) (N s/m^1.25),
// (S_n = (3/2) k delta^(1/2), so c0 delta^(1/4) = damping_n sqrt(S_n m*)).
// As a continuous model it returns the input restitution e for any impact
// speed; evaluating it at x(n+1) with the half-step speed, as velocity
// Verlet does, does not (docs/restitution.md): the dashpot lags by dt/2,
// and the first and last force of a contact act over whole steps although
// the contact holds for part of one. This law instead gives each step the
// impulse of the contact over the step's own window, along the path the
// step itself takes.
//
// At step n+1, after the drift, per contact:
//   delta  signed overlap at x(n+1) (m, < 0 a gap); delta_p the one at
//          x(n), kept by the contact
//   w      relative normal approach speed from the half-step velocities
//          v(n+1/2) (m/s, > 0 approaching)
//   h = dt/2 (s)
// Velocity Verlet applies F(n+1) as the impulse J = dt F(n+1), half at the
// end of this step and half at the start of the next: in leapfrog form over
// the window [t(n+1/2), t(n+3/2)]. The overlap at its ends is taken as
//   a = (delta_p + delta)/2        (at t(n+1/2); delta - w h on a
//                                   contact's first step)
//   b = delta + u h,  u = w - J/m* (at t(n+3/2); u the approach speed this
//                                   contact alone leaves after the kick)
// For a straight drift the two forms of a agree (delta - delta_p = w dt),
// and each window starts where the last one ended. Where the overlap is
// curved in time (oblique pairs, grains that turn) the tangent form
// delta - w h misses the overlap at t(n+1/2) by the chord's sagitta, with a
// sign that can hand an elastic contact energy; the midpoint of the two
// overlaps follows the curve (docs/restitution.md, Elastic impacts). And
// the impulse is
//   J = dt [Ue(b) - Ue(a)] / (b - a) + [Gd + Gx](bd) - [Gd + Gx](a),
//   bd = b + X h,
// every function of the positive part of its argument (zero apart):
// - The elastic part is the discrete gradient of the potential Ue: the kick
//   changes the pair's kinetic energy by -J (w + u)/2 and (w + u) h = b - a,
//   so K + Ue(overlap at the half steps) is conserved exactly, and an
//   elastic impact gives back its kinetic energy whatever the phase of its
//   onset within a step.
// - The dashpot part is exact: c0 delta^(1/4) delta' = d/dt Gd(delta), so
//   its impulse along the path is the difference of the dashpot potential
//   Gd, with no lag; it always takes energy ((b - a) [Gd(b) - Gd(a)] >= 0).
// - u makes the window implicit, but only in this contact's own impulse:
//   u = w - J(u)/m*, by two Newton steps from u = w, a fixed count so that
//   four contacts go through the same operations (1e-9 of the energy of an
//   elastic impact; the solved equation is monotonic in u).
// - Two corrections of order dt^2, from the scale invariance of the
//   Hertz-dashpot impact (its restitution error is a function of e and
//   dt/T only, T = delta*/v0, delta* = (m* v0^2/k)^(2/5)):
//     Ue(d) = (2/5) k d^(5/2) + a_k dt^2 k^2 d^3 / (2 m*),  a_k = 1/4:
//       the stiffened potential that makes the resting overlap of a loaded
//       contact (the fixed point of the window) Hertz's to O(dt^4);
//     Gd(d) = c0 [(4/5) d^(5/4) + alpha_d dt^2 (3k/(2 m*)) (4/7) d^(7/4)],
//       alpha_d = (1 - beta^2)/6 + 7/48: the dashpot of coefficient
//       c0 d^(1/4) (1 + alpha_d dt^2 S_n/m*), which cancels the leading
//       (dt^2) restitution error of the window, with 7/48 = (7/12) a_k
//       for the stiffened potential's share.
// - History, two doubles per contact: delta_p, and H = w - J/m* of the
//   step before (the approach speed this contact predicted for itself),
//   kNewContact for a new contact (state/pair_list.h). X = w - H is what
//   the rest of the step (other contacts, gravity, a wall) changed of it:
//   0 for a new contact. Shifting the dashpot's far end by X h lets the
//   dashpot see the whole motion, so a loaded contact at rest has no
//   dashpot force (without X a resting grain settles 1-5% off Hertz's
//   overlap).
// - Gx(d) = cx sqrt(d), cx = (1/8) E* sqrt(R*) |X| dt^2: a loaded
//   enduring contact's window keeps a width, and the discrete gradient of
//   a convex force over it is, linearised, a negative damping of order
//   F F'' dt^3/m*; this dashpot, half the linear estimate, always takes
//   energy, cancels it, and is zero in an isolated impact (X = 0).
// The divided difference is taken without cancellation: for a, b > 0,
// with s = sqrt(a), t = sqrt(b),
//   [Ue(b) - Ue(a)]/(b - a) = (2/5) k (t^4 + t^3 s + t^2 s^2 + t s^3 + s^4)/(t + s)
//                             + a_k dt^2 k^2 (a^2 + a b + b^2)/(2 m*).
// The law returns the normal force J/dt (repulsive; applied as today's
// F(n+1), in the two half kicks), and as F_n (the Coulomb cap and the
// rolling torque) the window's elastic force [Ue(b) - Ue(a)]/(b - a): the
// normal force the elastic contact actually transmits over the step, which
// is positive whenever the window reaches into overlap (Fe(delta) would be
// zero on the steps where the window starts or ends in a gap).
//
// A contact acts while its window reaches into overlap: a > 0, or
// delta + |w| h > 0, or delta + (w + X) h > 0. A new contact is therefore
// evaluated from a gap of |w| h on (the pair pass and the walls test with a
// margin for it, WorldState::gate_margin); an enduring one (a valid H) is
// evaluated until the law lets it go. Without the gap steps the first and
// last windows of a contact are cut short, and the error comes back.
//
// m* is the pair's m1 m2/(m1 + m2) (m1 against a wall), also where the
// contact turns the grains. Off-centre, an impulse J n changes the
// approach speed by more, J (1/m* + sum of (r x n) . I^-1 (r x n)): the
// prediction u errs high, X < 0 at the next step, and the X terms take the
// difference as dissipation, so an elastic contact that turns its grains
// loses a little energy and gains none. With the turning in m* it loses
// less but can gain, where a contact's path curves fast (a grain spun by
// a wall; docs/restitution.md, Elastic impacts). Normal impacts on the
// tip, the restitution's case, do not turn the grain.

// The normal state of a contact at delta_n (m): the Hertz contact radius a
// = sqrt(R* delta_n) (m), stiffness S_n = 2 E* a (N/m) and damping
// coefficient c_n = damping_n sqrt(S_n m*) (N s/m), which the tangential
// term uses; F_n the window's elastic force (N), F the normal force (N,
// repulsive), h the history for the next step (m/s) and active whether the
// contact acts.
template <typename T>
struct NormalStateOf {
  using Mask = decltype(T{} < T{});
  T a, S_n, F_n, c_n;
  T F, h;
  Mask active;
};
using NormalState = NormalStateOf<double>;

// The window's potentials of one contact (HertzNormal), each of the
// positive part d+ of its argument d, given with its square root (and, for
// the dashpot's, its fourth root): Ue, its derivative Fe, Gd, Gd', Gx, Gx'
// and the divided difference [Ue(b) - Ue(a)]/(b - a) from the window's
// start a. One square root per point: the Newton steps take three.
template <typename T>
struct NormalWindowOf {
  // A point d of the window: d, d+ and sqrt(d+) (and r = sqrt(sqrt(d+)),
  // for the dashpot's points).
  struct Point {
    T d, p, s, r;
  };
  T k, qk, c0, qd, cx;  // the coefficients (HertzNormal)
  Point a;              // the window's start
  T Ue_a;               // Ue(a)
  [[gnu::always_inline]] static inline Point at(const T& d) {
    Point q;
    q.d = d;
    q.p = lanes::select(d > 0.0, d, lanes::splat<T>(0.0));
    q.s = lanes::sqrt(q.p);
    return q;
  }
  [[gnu::always_inline]] static inline Point dashpotAt(const T& d) {
    Point q = at(d);
    q.r = lanes::sqrt(q.s);
    return q;
  }
  [[gnu::always_inline]] inline T Ue(const Point& q) const {
    return 0.4 * k * q.p * q.p * q.s + qk * q.p * q.p * q.p;
  }
  [[gnu::always_inline]] inline T Fe(const Point& q) const {
    return k * q.p * q.s + 3.0 * qk * q.p * q.p;
  }
  [[gnu::always_inline]] inline T Gd(const Point& q) const {
    return c0 * q.p * q.r * (0.8 + (4.0 / 7.0) * qd * q.s);
  }
  [[gnu::always_inline]] inline T Gdp(const Point& q) const { return c0 * q.r * (1.0 + qd * q.s); }
  [[gnu::always_inline]] inline T Gx(const Point& q) const { return cx * q.s; }
  // Gx' = cx / (2 sqrt(d)), zero at d <= 0.
  [[gnu::always_inline]] inline T Gxp(const Point& q) const {
    const auto in = q.d > 0.0;
    return lanes::select(in, 0.5 * cx / lanes::select(in, q.s, lanes::splat<T>(1.0)),
                         lanes::splat<T>(0.0));
  }
  // One division serves both branches: inside the contact (a, b > 0) the
  // difference quotient in closed form, 0.4 k poly / (sqrt b + sqrt a) +
  // qk (a^2 + ab + b^2); across its edge (Ue(b) - Ue(a)) / (b - a).
  [[gnu::always_inline]] inline T DG(const Point& b) const {
    const T one = lanes::splat<T>(1.0);
    const auto both = (a.d > 0.0) & (b.d > 0.0);
    const T s2 = a.s * a.s, t2 = b.s * b.s;
    const T poly = t2 * t2 + t2 * b.s * a.s + t2 * s2 + b.s * s2 * a.s + s2 * s2;
    const T diff = b.d - a.d;
    const T q = lanes::select(both, 0.4 * k * poly, Ue(b) - Ue_a) /
                lanes::select(both, b.s + a.s, lanes::select(diff != 0.0, diff, one));
    return lanes::select(both, q + qk * (a.p * a.p + a.p * b.p + b.p * b.p), q);
  }
};

struct HertzNormal {
  static constexpr bool kHasLanes = true;
  // Newton steps on u = w - J(u)/m*.
  static constexpr int kNewtonSteps = 2;
  // delta_n: signed overlap (m); delta_p: the one at the step before (m;
  // unused for a new contact); w: approach speed (m/s); h_prev: the
  // history (kNewContact for a new contact); m_eff: m* (kg); dt: the
  // step (s), > 0. A
  // contact with delta_n <= 0 takes a, S_n and c_n at delta_n = 1 m (to
  // take no square root of a negative number): the tangential term drops
  // them.
  template <typename T>
  [[gnu::always_inline]] static inline NormalStateOf<T> evaluate(const PairParams& p,
                                                                 const T& delta_n, const T& delta_p,
                                                                 const T& R_eff, const T& w,
                                                                 const T& h_prev, double m_eff,
                                                                 double dt) {
    using Window = NormalWindowOf<T>;
    const T zero = lanes::splat<T>(0.0), one = lanes::splat<T>(1.0);
    const double h = 0.5 * dt;
    const double inv_m = 1.0 / m_eff;
    const double alpha_d = (1.0 - p.beta * p.beta) / 6.0 + 7.0 / 48.0;
    const auto fresh = h_prev == kNewContact;
    const T X = lanes::select(fresh, zero, w - h_prev);
    const T abs_X = lanes::select(X < 0.0, -X, X), abs_w = lanes::select(w < 0.0, -w, w);
    const T sR = lanes::sqrt(R_eff);
    Window win;
    win.k = (4.0 / 3.0 * p.E_star) * sR;
    win.c0 = p.damping_n * lanes::sqrt((2.0 * p.E_star * m_eff) * sR);
    win.qk = (0.25 * dt * dt * 0.5 * inv_m) * (win.k * win.k);
    win.qd = (alpha_d * dt * dt * 1.5 * inv_m) * win.k;
    win.cx = (0.125 * p.E_star * dt * dt) * (sR * abs_X);
    const T a = lanes::select(fresh, delta_n - h * w, 0.5 * (delta_p + delta_n));
    const typename Window::Point pa = Window::dashpotAt(a);
    win.a = pa;
    win.Ue_a = win.Ue(pa);
    const T Ga = win.Gd(pa) + win.Gx(pa);
    T u = w;
    for (int it = 0; it < kNewtonSteps; ++it) {
      const typename Window::Point pb = Window::at(delta_n + h * u);
      const typename Window::Point pbd = Window::dashpotAt(pb.d + h * X);
      const T D = win.DG(pb);
      const T J = dt * D + win.Gd(pbd) + win.Gx(pbd) - Ga;
      const T f = u - w + J * inv_m;
      // d/db of the divided difference: (Fe(b) - D)/(b - a); Fe'(b)/2 where
      // b is within round-off of a; -D/(b - a) with b apart.
      const T b = pb.d;
      const T diff = b - a;
      const T abs_diff = lanes::select(diff < 0.0, -diff, diff);
      const T abs_a = lanes::select(a < 0.0, -a, a), abs_b = lanes::select(b < 0.0, -b, b);
      const auto apart_ab = abs_diff > 1e-9 * (abs_a + abs_b);
      // One division serves both quotients.
      const T safe = lanes::select(diff != 0.0, diff, one);
      const auto inside = b > 0.0;
      const T quotient = lanes::select(inside, win.Fe(pb) - D, -D) / safe;
      const T dD_in =
          lanes::select(apart_ab, quotient, 0.5 * (1.5 * win.k * pb.s + 6.0 * win.qk * pb.p));
      const T dD_out = lanes::select(diff != 0.0, quotient, zero);
      const T dD = lanes::select(inside, dD_in, dD_out);
      u = u - f / (1.0 + h * (dt * dD + win.Gdp(pbd) + win.Gxp(pbd)) * inv_m);
    }
    const typename Window::Point pb = Window::at(delta_n + h * u);
    const typename Window::Point pbd = Window::dashpotAt(pb.d + h * X);
    const T D = win.DG(pb);
    const T J = dt * D + win.Gd(pbd) + win.Gx(pbd) - Ga;
    NormalStateOf<T> s;
    s.active = (a > 0.0) | (delta_n + h * abs_w > 0.0) | (delta_n + h * (w + X) > 0.0);
    s.F = lanes::select(s.active, J / dt, zero);
    s.F_n = lanes::select(s.active, D, zero);
    s.h = lanes::select(s.active, w - J * inv_m, lanes::splat<T>(kNewContact));
    const T dn = lanes::select(delta_n <= 0.0, one, delta_n);
    s.a = lanes::sqrt(R_eff * dn);
    s.S_n = 2.0 * p.E_star * s.a;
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
  // at the contact point (m/s), from the half-step velocities. m_eff: m*
  // (kg). dt: the step
  // (s); dt_hist: the step the tangential history advances by (s; 0 for the
  // priming pass). delta_t: the pair's tangential history; h_n, d_n: its
  // normal history and its overlap at the step before (m), d_n set to
  // g.overlap (HertzNormal). F = -F_normal n + F_t, v_n = v_rel.n (> 0
  // approaching), v_t = v_rel - v_n n; the tangential term acts only where
  // the surfaces overlap (delta_n > 0). A contact that does not act
  // (!active) gives zero force, and the caller drops it.
  template <typename T>
  [[gnu::always_inline]] static inline ContactForceOf<T> evaluate(
      const PairParams& p, const ContactGeometryOf<T>& g, const lanes::V3T<T>& v_rel, double m_eff,
      double dt, double dt_hist, lanes::V3T<T>& delta_t, T& h_n, T& d_n) {
    const T v_n = lanes::dot(v_rel, g.normal);
    const NormalStateOf<T> ns =
        HertzNormal::evaluate(p, g.overlap, d_n, g.R_eff, v_n, h_n, m_eff, dt);
    h_n = ns.h;
    d_n = g.overlap;
    ContactForceOf<T> out;
    out.F_n = ns.F_n;
    out.active = ns.active;
    out.force = -ns.F * g.normal;
    const lanes::V3T<T> v_t = v_rel - v_n * g.normal;
    const lanes::V3T<T> delta_before = delta_t;
    const lanes::V3T<T> F_t = Tangential::force(p, g, v_t, ns, dt_hist, delta_t);
    const auto grips = ns.active & (g.overlap > 0.0);
    const lanes::V3T<T> none{T{}, T{}, T{}};
    // Added even when zero (NoTangential): -0 + 0 is +0.
    out.force = out.force + lanes::select(grips, F_t, none);
    delta_t = lanes::select(grips, delta_t, lanes::select(ns.active, none, delta_before));
    return out;
  }

  // The same on Eigen's vectors, for one contact.
  [[gnu::always_inline]] static inline ContactForce evaluate(
      const PairParams& p, const ContactGeometry& g, const Vec3& v_rel, double m_eff, double dt,
      double dt_hist, Vec3& delta_t, double& h_n, double& d_n) {
    lanes::V3T<double> history = toV3T(delta_t);
    const ContactForceOf<double> cf =
        evaluate<double>(p, geometryOf(g), toV3T(v_rel), m_eff, dt, dt_hist, history, h_n, d_n);
    delta_t = toVec3(history);
    ContactForce out;
    out.force = toVec3(cf.force);
    out.F_n = cf.F_n;
    out.active = cf.active;
    return out;
  }
};

#pragma GCC diagnostic pop

}  // namespace ustir::core
