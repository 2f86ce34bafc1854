// Normal impacts against Hertz theory, and the restitution the damping of
// eq. (3) actually produces.
//
// Hertz (Johnson 1985, "Contact Mechanics", sec. 11.4): for approach speed v,
// effective mass m* and radius R*, energy conservation
//   1/2 m* v^2 = 8/15 E* sqrt(R*) delta_max^(5/2)
// gives delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), and the contact
// lasts t_c = 2 (delta_max / v) int_0^1 dxi / sqrt(1 - xi^(5/2)) (= 2.9432
// delta_max / v).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/dem/contact/contact_law.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::floorAt;
using testing::frictionless;

double hertzDurationIntegral() {
  // xi = 1 - s^2 removes the end-point singularity; Simpson's rule.
  const int n = 20000;
  auto f = [](double s) {
    if (s == 0.0) return 2.0 / std::sqrt(2.5);
    return 2.0 * s / std::sqrt(1.0 - std::pow(1.0 - s * s, 2.5));
  };
  double sum = f(0.0) + f(1.0);
  for (int i = 1; i < n; ++i) sum += f(static_cast<double>(i) / n) * (i % 2 ? 4.0 : 2.0);
  return sum / (3.0 * n);
}

struct Impact {
  double duration_s = 0;
  double peak_overlap_m = 0;
  double rebound_speed = 0;  // relative normal speed after, m/s
};

// Two equal spheres of radius r approaching at speed v (or one against a
// floor when `wall`), with restitution e and no friction.
Impact runImpact(bool wall, double r, double v, double e, double dt) {
  SceneDef s = emptyScene(Vec3::Constant(r), ShapeKind::kSphere);
  s.particle_particle = frictionless(e);
  s.particle_wall = frictionless(e);
  s.time_step_s = dt;
  const double gap = 20 * v * dt;
  if (wall) {
    s.walls.push_back(floorAt(0.0));
    ParticleState p;
    p.position = Vec3(0, r + gap, 0);
    p.velocity = Vec3(0, -v, 0);
    s.particles = {p};
  } else {
    ParticleState a, b;
    a.position = Vec3(-r - 0.5 * gap, 0, 0);
    a.velocity = Vec3(0.5 * v, 0, 0);
    b.position = Vec3(r + 0.5 * gap, 0, 0);
    b.velocity = Vec3(-0.5 * v, 0, 0);
    s.particles = {a, b};
  }
  auto world = World::create(s);
  EXPECT_TRUE(world.ok()) << (world.ok() ? "" : world.error().message);
  SerialExecutor ex;
  Impact out;
  bool touched = false;
  long in_contact = 0;
  for (long n = 0; n < 10'000'000; ++n) {
    EXPECT_TRUE(world->step(ex).ok());
    const double overlap = wall ? r - world->position(0).y()
                                : 2 * r - (world->position(1) - world->position(0)).norm();
    if (overlap > 0) {
      touched = true;
      ++in_contact;
      out.peak_overlap_m = std::max(out.peak_overlap_m, overlap);
    } else if (touched) {
      break;
    }
  }
  out.duration_s = static_cast<double>(in_contact) * dt;
  // The contact law still acts on the step the surfaces part, while its
  // window reaches into overlap (contact/contact_law.h): the rebound once
  // it has let go.
  for (int n = 0; n < 8 && world->stats().contacts + world->stats().wall_contacts > 0; ++n)
    EXPECT_TRUE(world->step(ex).ok());
  out.rebound_speed =
      wall ? world->velocity(0).y() : world->velocity(1).x() - world->velocity(0).x();
  return out;
}

struct Theory {
  double delta_max, t_c;
};

Theory hertz(double m_eff, double R_eff, double E_star, double v) {
  const double delta_max = std::pow(15.0 * m_eff * v * v / (16.0 * E_star * std::sqrt(R_eff)), 0.4);
  return {delta_max, 2.0 * delta_max / v * hertzDurationIntegral()};
}

constexpr double kR = 1.4e-3;  // m, the grain's minor semi-axis
constexpr double kV = 1.0;     // m/s

TEST(HertzImpact, SphereSphereDurationAndPeakOverlap) {
  const Material m;
  const double mass = m.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * kR * kR * kR;
  const PairParams p = makePairParams(m, m, ContactParams{1.0, 0, 0});
  const Theory th = hertz(0.5 * mass, 0.5 * kR, p.E_star, kV);
  const Impact got = runImpact(false, kR, kV, 1.0, th.t_c / 4000);
  RecordProperty("duration_rel_err", ::testing::PrintToString(got.duration_s / th.t_c - 1));
  RecordProperty("peak_rel_err", ::testing::PrintToString(got.peak_overlap_m / th.delta_max - 1));
  // Tolerance 1% (docs/design.md, Tolerances); the step is t_c / 4000, so sampling adds < 0.05%.
  EXPECT_NEAR(got.duration_s, th.t_c, 0.01 * th.t_c);
  EXPECT_NEAR(got.peak_overlap_m, th.delta_max, 0.01 * th.delta_max);
  EXPECT_NEAR(got.rebound_speed, kV, 1e-3 * kV);  // elastic: e = 1
}

TEST(HertzImpact, SphereWallDurationAndPeakOverlap) {
  const Material m;
  const Material steel{7800.0, 0.3, 7.0e10};
  const double mass = m.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * kR * kR * kR;
  const PairParams p = makePairParams(m, steel, ContactParams{1.0, 0, 0});
  const Theory th = hertz(mass, kR, p.E_star, kV);
  const Impact got = runImpact(true, kR, kV, 1.0, th.t_c / 4000);
  RecordProperty("duration_rel_err", ::testing::PrintToString(got.duration_s / th.t_c - 1));
  RecordProperty("peak_rel_err", ::testing::PrintToString(got.peak_overlap_m / th.delta_max - 1));
  EXPECT_NEAR(got.duration_s, th.t_c, 0.01 * th.t_c);
  EXPECT_NEAR(got.peak_overlap_m, th.delta_max, 0.01 * th.delta_max);
  EXPECT_NEAR(got.rebound_speed, kV, 1e-3 * kV);
}

// The damping of eq. (3), -2 sqrt(5/6) beta sqrt(S_n m*) v_n with
// beta = ln e / sqrt(ln^2 e + pi^2), is EDEM's (Tsuji et al. 1992 form with
// Hertz stiffness). Since S_n ~ delta^(1/2) the coefficient it yields is, in
// the continuum, independent of the impact speed and exactly the e put in.
// Measured at 0.05 T_R, at 0.3 and 3 m/s, with the window impulse of
// contact/contact_law.h: within 0.01% of e for e in [0.1, 0.9] (before it,
// the step's own error: 3% (pairs) to 5% (wall) low at e = 0.1, within 2%
// from e = 0.2 on; the tolerances are those of then; the 1% target up to
// 0.4 T_R is window_impulse_test.cc's).
class Restitution : public ::testing::TestWithParam<double> {};

TEST_P(Restitution, SphereSphereAndSphereWallMatchInput) {
  const double e = GetParam();
  SceneDef s = emptyScene(Vec3::Constant(kR), ShapeKind::kSphere);
  const double dt = 0.05 * rayleighTime(s);
  for (bool wall : {false, true}) {
    for (double v : {0.3, 3.0}) {
      const Impact got = runImpact(wall, kR, v, e, dt);
      const double e_meas = got.rebound_speed / v;
      // Tolerance: 2% of e, 6% at e = 0.1 (see above; docs/design.md, Tolerances).
      const double tol = e >= 0.2 ? 0.02 : 0.06;
      EXPECT_NEAR(e_meas, e, tol * e) << (wall ? "sphere-wall" : "sphere-sphere") << " v=" << v;
      RecordProperty((wall ? "wall_v" : "pair_v") + std::to_string(v), std::to_string(e_meas));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(InputRange, Restitution,
                         ::testing::Values(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9));

}  // namespace
}  // namespace ustir::core
