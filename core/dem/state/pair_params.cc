#include "core/dem/state/pair_params.h"

#include <cmath>
#include <numbers>

namespace ustir::core {

PairParams makePairParams(const Material& a, const Material& b, const ContactParams& c) {
  const double Ea = 2.0 * a.shear_modulus_pa * (1.0 + a.poisson);  // E = 2 G (1 + nu)
  const double Eb = 2.0 * b.shear_modulus_pa * (1.0 + b.poisson);
  PairParams p;
  p.E_star = 1.0 / ((1.0 - a.poisson * a.poisson) / Ea + (1.0 - b.poisson * b.poisson) / Eb);
  p.G_star =
      1.0 / ((2.0 - a.poisson) / a.shear_modulus_pa + (2.0 - b.poisson) / b.shear_modulus_pa);
  const double ln_e = std::log(c.restitution);
  p.beta = ln_e / std::sqrt(ln_e * ln_e + std::numbers::pi * std::numbers::pi);
  p.mu_s = c.static_friction;
  p.mu_r = c.rolling_friction;
  p.damping_n = -2.0 * std::sqrt(5.0 / 6.0) * p.beta;
  p.t_over_n_damping = std::sqrt(4.0 * p.G_star / p.E_star);
  return p;
}

}  // namespace ustir::core
