// Per-body state in structure-of-arrays form, in slots along a
// space-filling curve (neighbor/morton_reorder.h): id_of[k] is the particle
// in slot k, slot_of its inverse.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/dem/types.h"

namespace ustir::core {

// Per body, what the contacts add up to: the force F (N) and torque T
// (N m) on it, and for the pair pass the unit spin direction (the rolling
// torque's), the deepest overlap (m) and the size the rolling torque would
// have before its cap, sum of mu_r F_n |r_c| (N m; contact/contact_law.h). One record, not four
// arrays: a contact's b body lies anywhere within a few thousand bodies of its a body, and each
// array would be one more cache line to fetch for it.
struct BodySums {
  Vec3 F = Vec3::Zero(), T = Vec3::Zero(), spin = Vec3::Zero();
  double overlap = 0.0;
  double roll = 0.0;
};
inline constexpr std::size_t kSumsStride = sizeof(BodySums) / sizeof(double);

struct Bodies {
  // Hot. omega (rad/s) is L's angular velocity as of the last drift
  // (integrate/kick_drift.h), which is when the pair pass and walls read it.
  std::vector<Vec3> x, v, L, omega;  // m, m/s, kg m^2/s (world frame), rad/s
  std::vector<BodySums> sums;
  std::vector<Quat> q;
  std::vector<Mat3> M;  // ellipsoids: shape matrix R diag(a^2) R^T (m^2); empty otherwise
  std::vector<Mat3> R;  // ellipsoids: body -> world rotation; empty otherwise
  // Ellipsoids: a running upper bound (m) on how far any point of the body
  // has moved since the start: sum over steps of |v| dt + a_max theta,
  // theta the bound on the step's rotation angle. A pair proven apart with
  // gap g (a separating plane) stays apart while the two bodies' travel
  // grows by less than g, so its exact test can wait.
  std::vector<double> travel;
  std::vector<std::int32_t> id_of, slot_of;
  // Since a reorder and until the rebuild that follows it: the slot each
  // sphere had before (the current lists are in those slots); empty when
  // nothing moved.
  std::vector<std::int32_t> sphere_was;
  // Cold.
  std::vector<int> tag;
  std::vector<std::uint8_t> lost;
  int lost_count = 0;

  std::size_t size() const { return x.size(); }
};

// Velocity of body i's material point at p (m/s).
inline Vec3 pointVelocity(const Bodies& b, std::size_t i, const Vec3& p) {
  const Vec3 r = p - b.x[i];  // a plain vector: Eigen's cross of an expression is not inlined
  return b.v[i] + b.omega[i].cross(r);
}

}  // namespace ustir::core
