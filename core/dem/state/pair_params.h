// The contact law's parameters for one pair of materials (particle-particle
// or particle-wall), derived once per job from the materials and the
// contact coefficients; symbols as in contact/contact_law.h.
#pragma once

#include "core/dem/types.h"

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

}  // namespace ustir::core
