// The contact law written once for T = double and T = lanes::V: which laws
// have the lane form (ContactLaw::kHasLanes), and that four contacts in
// four lanes give bit for bit what each gives alone, for a new contact
// (zero history), a sliding one, a sticking one (both enduring, with a
// normal history) and one apart, or, every other round, a new one within
// the gate's gap.
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <random>

#include "core/dem/contact/contact_law.h"
#include "core/dem/geometry/sphere_pair.h"

// The lanes:: vectors (32 bytes) cross no call here but in evaluateLanes,
// compiled for AVX2; GCC still warns that passing them changes the ABI.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core {
namespace {

using lanes::V3T;
using V3d = V3T<double>;

// A tangential model written for double only (no lane form).
struct ScalarOnlyTangential {
  static constexpr bool kNeedsHistory = true;
  static constexpr bool kHasLanes = false;
  static V3d force(const PairParams&, const ContactGeometryOf<double>&, const V3d& v_t,
                   const NormalStateOf<double>&, double, V3d&) {
    return v_t;
  }
};
struct ScalarOnlyRolling {
  static constexpr bool kActive = true;
  static constexpr bool kHasLanes = false;
};

TEST(ContactLawLanes, LawHasLanesOnlyWhenEveryTermHasThem) {
  EXPECT_TRUE((ContactLaw<MindlinTangential, ConstantDirectionalRolling>::kHasLanes));
  EXPECT_TRUE((ContactLaw<MindlinTangential, NoRolling>::kHasLanes));
  EXPECT_TRUE((ContactLaw<NoTangential, ConstantDirectionalRolling>::kHasLanes));
  EXPECT_TRUE((ContactLaw<NoTangential, NoRolling>::kHasLanes));
  EXPECT_FALSE((ContactLaw<ScalarOnlyTangential, NoRolling>::kHasLanes));
  EXPECT_FALSE((ContactLaw<MindlinTangential, ScalarOnlyRolling>::kHasLanes));
  // The scalar form of such a law still evaluates.
  const PairParams p = makePairParams(Material{}, Material{}, ContactParams{});
  ContactGeometry g;
  g.overlap = 1e-5;
  g.R_eff = 1e-3;
  Vec3 delta_t = Vec3::Zero();
  double h_n = kNewContact, d_n = 0.0;
  const ContactForce cf = ContactLaw<ScalarOnlyTangential, NoRolling>::evaluate(
      p, g, Vec3(0.0, 0.1, 0.0), 1e-5, 1e-6, 1e-6, delta_t, h_n, d_n);
  EXPECT_GT(cf.F_n, 0.0);
  EXPECT_EQ(cf.force.y(), 0.1);
}

// One contact's inputs and what the law gives for it.
struct Case {
  V3d ca, cb;
  double ra, rb;
  V3d v_rel, delta_t;
  double h_n, d_n;
};
struct Result {
  V3d force, delta_t;
  double F_n, h_n, d_n;
  bool active;
  V3d point;
  double lever;
};

using Law = ContactLaw<MindlinTangential, ConstantDirectionalRolling>;
constexpr double kMass = 2e-5;  // kg
constexpr double kDt = 1e-6;    // s

template <typename L>
Result scalarResult(const PairParams& p, const Case& c) {
  const ContactGeometryOf<double> g = spherePairGeometry(c.ca, c.cb, c.ra, c.rb);
  Result r;
  r.delta_t = c.delta_t;
  r.h_n = c.h_n;
  r.d_n = c.d_n;
  const ContactForceOf<double> cf =
      L::template evaluate<double>(p, g, c.v_rel, kMass, kDt, kDt, r.delta_t, r.h_n, r.d_n);
  r.force = cf.force;
  r.F_n = cf.F_n;
  r.active = cf.active;
  r.point = g.point;
  r.lever = L::RollingModel::lever(g.point - c.ca);
  return r;
}

#if USTIR_HAVE_LANES
// field of cases c[0..3], lane by lane.
[[gnu::always_inline]] inline V3T<lanes::V> gatherField(const Case* c, V3d Case::*field) {
  return {lanes::gather([&](int l) { return (c[l].*field).x; }),
          lanes::gather([&](int l) { return (c[l].*field).y; }),
          lanes::gather([&](int l) { return (c[l].*field).z; })};
}

// The four cases in four lanes, in a function compiled for AVX2 (run only
// where the processor has it).
template <typename L>
[[gnu::target("avx2"), gnu::noinline]] void laneResults(const PairParams& p, const Case* c,
                                                        Result* out) {
  using lanes::V;
  const V3T<V> ca = gatherField(c, &Case::ca);
  const ContactGeometryOf<V> g = spherePairGeometry(ca, gatherField(c, &Case::cb),
                                                    lanes::gather([&](int l) { return c[l].ra; }),
                                                    lanes::gather([&](int l) { return c[l].rb; }));
  V3T<V> delta = gatherField(c, &Case::delta_t);
  V h_n = lanes::gather([&](int l) { return c[l].h_n; });
  V d_n = lanes::gather([&](int l) { return c[l].d_n; });
  const ContactForceOf<V> cf =
      L::template evaluate<V>(p, g, gatherField(c, &Case::v_rel), kMass, kDt, kDt, delta, h_n, d_n);
  const V lever = L::RollingModel::lever(g.point - ca);
  for (int l = 0; l < lanes::kWidth; ++l) {
    out[l].force = V3d{cf.force.x[l], cf.force.y[l], cf.force.z[l]};
    out[l].delta_t = V3d{delta.x[l], delta.y[l], delta.z[l]};
    out[l].F_n = cf.F_n[l];
    out[l].h_n = h_n[l];
    out[l].d_n = d_n[l];
    out[l].active = cf.active[l] != 0;
    out[l].point = V3d{g.point.x[l], g.point.y[l], g.point.z[l]};
    out[l].lever = lever[l];
  }
}
#endif

std::uint64_t bits(double x) {
  return std::bit_cast<std::uint64_t>(x);
}
void expectSameBits(const V3d& a, const V3d& b, const char* what, int lane) {
  EXPECT_EQ(bits(a.x), bits(b.x)) << what << ".x, lane " << lane;
  EXPECT_EQ(bits(a.y), bits(b.y)) << what << ".y, lane " << lane;
  EXPECT_EQ(bits(a.z), bits(b.z)) << what << ".z, lane " << lane;
}

// Lane 0 a new contact, lane 1 sliding (a large history), lane 2 sticking
// (a small one), lane 3 apart after all (overlap <= 0, its result to drop:
// it must raise no floating-point exception, which the tests trap).
std::array<Case, 4> randomCases(std::mt19937_64& rng, bool gap_contact) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), radius(0.8e-3, 1.6e-3),
      rel_overlap(1e-4, 2e-2);
  const auto unit = [&] {
    V3d n{u(rng), u(rng), u(rng)};
    const double len = std::sqrt(lanes::squaredNorm(n));
    return V3d{n.x / len, n.y / len, n.z / len};
  };
  std::array<Case, 4> cs;
  for (int l = 0; l < 4; ++l) {
    Case& c = cs[static_cast<std::size_t>(l)];
    c.ca = V3d{u(rng) * 0.05, u(rng) * 0.05, u(rng) * 0.05};
    c.ra = radius(rng);
    c.rb = radius(rng);
    const double apart = gap_contact ? 1.0 + 1e-10 : 1.001;
    const double dist = (c.ra + c.rb) * (l == 3 ? apart : 1.0 - rel_overlap(rng));
    c.cb = c.ca + dist * unit();
    // Slow enough for the damping to stay below the cap where it sticks.
    const double speed = l == 2 ? 1e-4 : 0.3;
    c.v_rel = V3d{speed * u(rng), speed * u(rng), speed * u(rng)};
    const double history = l == 0 ? 0.0 : l == 1 ? 1e-3 : 1e-9;
    c.delta_t = history * unit();
    // The enduring ones with a normal history near their approach speed.
    c.h_n = l == 1 || l == 2 ? speed * u(rng) : kNewContact;
    // Their overlap at the step before: near the one now (m).
    c.d_n = (c.ra + c.rb - dist) * (1.0 + 0.1 * u(rng));
  }
  return cs;
}

TEST(ContactLawLanes, FourLanesGiveTheScalarBits) {
#if USTIR_HAVE_LANES
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this processor";
  const PairParams p = makePairParams(Material{}, Material{}, ContactParams{});
  std::mt19937_64 rng(20261219);
  int slid = 0, stuck = 0;
  for (int round = 0; round < 200; ++round) {
    const bool gap_contact = round % 2 == 1;
    const std::array<Case, 4> cs = randomCases(rng, gap_contact);
    Result lane[4], notan[4];
    laneResults<Law>(p, cs.data(), lane);
    laneResults<ContactLaw<NoTangential, NoRolling>>(p, cs.data(), notan);
    for (int l = 0; l < 4; ++l) {
      const Case& c = cs[static_cast<std::size_t>(l)];
      const Result s = scalarResult<Law>(p, c);
      expectSameBits(lane[l].force, s.force, "force", l);
      expectSameBits(lane[l].delta_t, s.delta_t, "delta_t", l);
      expectSameBits(lane[l].point, s.point, "point", l);
      EXPECT_EQ(bits(lane[l].F_n), bits(s.F_n)) << "F_n, lane " << l;
      EXPECT_EQ(bits(lane[l].h_n), bits(s.h_n)) << "h_n, lane " << l;
      EXPECT_EQ(bits(lane[l].d_n), bits(s.d_n)) << "d_n, lane " << l;
      EXPECT_EQ(lane[l].active, s.active) << "active, lane " << l;
      // A contact apart does not act; one within the gate's gap does.
      EXPECT_EQ(s.active, l != 3 || gap_contact) << "lane " << l;
      EXPECT_EQ(bits(lane[l].lever), bits(s.lever)) << "lever, lane " << l;
      const Result sn = scalarResult<ContactLaw<NoTangential, NoRolling>>(p, c);
      expectSameBits(notan[l].force, sn.force, "force (no tangential)", l);
      EXPECT_EQ(bits(notan[l].lever), 0u);
      if (l == 3) continue;
      // The case is what it is meant to be: |F_t| at the Coulomb cap
      // mu_s F_n when sliding, below it when sticking.
      const double cap = p.mu_s * s.F_n;
      const V3d f_t = s.force - sn.force;
      const double f_t_len = std::sqrt(lanes::squaredNorm(f_t));
      if (l == 1) {
        EXPECT_NEAR(f_t_len, cap, 1e-12 * cap);
        ++slid;
      }
      if (l == 2) {
        EXPECT_LT(f_t_len, cap);
        ++stuck;
      }
    }
  }
  EXPECT_EQ(slid, 200);
  EXPECT_EQ(stuck, 200);
#else
  GTEST_SKIP() << "no lanes on this architecture";
#endif
}

}  // namespace
}  // namespace ustir::core
