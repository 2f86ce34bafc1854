// Invariants: momentum of an isolated colliding set, determinism across
// thread counts, the state's independence of the Verlet skin and of the
// bodies' order in memory, and checkpoint -> restore -> continue.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::boxWalls;
using testing::emptyScene;
using testing::floorAt;
using testing::randomQuat;

// 40 grains thrown at each other in free space, with friction and rolling
// friction: every contact force acts equal and opposite on the pair (the
// pair slot is summed with opposite signs), so total linear momentum is
// conserved to round-off: 1e-12 of sum m |v|.
TEST(Conservation, LinearMomentumOfIsolatedCollidingSet) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), kind);
    s.shape.spheres = 5;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> U(-1, 1);
    std::uint64_t seed = 9;
    for (int i = 0; i < 40; ++i) {
      ParticleState p;
      p.position =
          Vec3(0.008 * (i % 4), 0.008 * ((i / 4) % 4), 0.008 * (i / 16)) - Vec3::Constant(0.012);
      p.velocity = -0.5 * p.position.normalized() * 20 + Vec3(U(rng), U(rng), U(rng)) * 0.2;
      p.angular_velocity = Vec3(U(rng), U(rng), U(rng)) * 50;
      p.orientation = randomQuat(seed);
      s.particles.push_back(p);
    }
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    const Vec3 P0 = world->linearMomentum();
    double scale = 0;
    for (int i = 0; i < world->size(); ++i)
      scale += world->particleMass() * world->velocity(i).norm();
    SerialExecutor ex;
    std::size_t contacts = 0;
    for (int k = 0; k < 40; ++k) {
      ASSERT_TRUE(world->step(ex, 100).ok());
      contacts += world->stats().contacts;
    }
    EXPECT_GT(contacts, 0u) << "no collisions happened: the test would prove nothing";
    EXPECT_LT((world->linearMomentum() - P0).norm(), 1e-12 * scale) << toString(s.shape);
  }
}

SceneDef boxOfGrains(ShapeKind kind, int n) {
  SceneDef s;
  s.shape.kind = kind;
  s.shape.spheres = 3;
  s.domain_min = Vec3::Constant(-0.1);
  s.domain_max = Vec3::Constant(0.1);
  s.walls = boxWalls(Vec3(-0.015, 0, -0.015), Vec3(0.015, 0.1, 0.015));
  std::uint64_t seed = 3;
  for (int i = 0; i < n; ++i) {
    ParticleState p;
    p.position = Vec3(-0.0115 + 7.6e-3 * (i % 4), 0.004 + 7.6e-3 * (i / 16),
                      -0.0115 + 7.6e-3 * ((i / 4) % 4));
    p.orientation = randomQuat(seed);
    p.velocity = Vec3(0.1 * std::sin(i), 0, 0.1 * std::cos(i));
    s.particles.push_back(p);
  }
  return s;
}

// boxOfGrains' 96 grains dropped onto a blade turning in the box: they
// land on it and on the floor, and it throws some of them.
SceneDef grainsOverBlade(ShapeKind kind) {
  SceneDef s = boxOfGrains(kind, 96);
  WallDef w;
  w.name = "blade";
  BladeWall b;
  b.axis_x = 0.0;
  b.axis_y = 0.014;
  b.reach = 0.008;
  b.z_center = 0.0;
  w.shape = b;
  w.motion.axis_point = Vec3(0.0, 0.014, 0.0);
  w.motion.omega_rad_s = 25.0;  // tip at 0.2 m/s, 5 mm above the floor
  s.walls.push_back(w);
  for (ParticleState& p : s.particles) p.position.y() += 0.02;  // all above the blade
  return s;
}

// The state hash of 96 grains of `kind` landed in a box (8000 steps, 0.09
// s) on `threads` threads; 0 if the run failed (and the test with it).
std::uint64_t landedHash(ShapeKind kind, int threads) {
  auto world = World::create(boxOfGrains(kind, 96));
  EXPECT_TRUE(world.ok()) << world.error().message;
  if (!world.ok()) return 0;
  ThreadPoolExecutor ex(threads);
  EXPECT_TRUE(world->step(ex, 8000).ok());
  EXPECT_GT(world->stats().contacts, 10u);
  return world->stateHash();
}

// Box2D test_determinism.c: the same scene at 1, 2 and 3 threads gives the
// same state hash, bit for bit (each body's forces are summed in pair
// order).
TEST(Determinism, SameStateAtOneTwoAndThreeThreads) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    const std::uint64_t one = landedHash(kind, 1);
    EXPECT_EQ(one, landedHash(kind, 2)) << toString(ShapeModel{kind, 5});
    EXPECT_EQ(one, landedHash(kind, 3)) << toString(ShapeModel{kind, 5});
  }
}

// Each thread's pair range adds its contacts at once to the bodies it owns
// and keeps, in pair order, the sums of a body that an earlier range's
// pairs reach too, which the per-body pass then adds range by range
// (core/dem/contact/accumulate.h). Six ranges over 96 grains: most
// bodies near a cut are shared, some reached from two earlier ranges. The
// state is still the one-thread state, bit for bit (no tolerance: a sum
// taken in another order would change the hash).
TEST(Determinism, ManyPairRangesKeepTheOneThreadState) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid})
    EXPECT_EQ(landedHash(kind, 1), landedHash(kind, 6)) << toString(ShapeModel{kind, 5});
}

// Sets the contact kernel for a scope, and back to the default after.
struct KernelScope {
  explicit KernelScope(ContactKernel k) { ok = setContactKernel(k); }
  ~KernelScope() { setContactKernel(bestContactKernel()); }
  bool ok = false;
};

// The vector contact kernel (world.h, ContactKernel) does the scalar code's
// IEEE operations in its order, lane by lane, so it gives the scalar state
// bit for bit: after thousands of steps any one operation taken in
// another order or rounded otherwise (a sum regrouped, a fused
// multiply-add) would have spread through the chaotic collisions to the
// whole hash. Spheres, 5-sphere clumps (their sub-spheres of different
// radii) and ellipsoids (their pair solves four at a time in lanes as
// well), with each combination of contact terms the engine compiles
// (Mindlin friction and rolling friction, either, neither), on one thread
// and on two (where the bodies shared by the two pair ranges have their
// sums kept and added after the pass). The grains
// land on a turning blade and on the floor: contacts slide (the Coulomb
// cap) as well as stick.
TEST(Invariant, ContactKernelsGiveTheScalarStateBitForBit) {
  EXPECT_TRUE(contactKernelSupported(ContactKernel::kScalar));
  EXPECT_TRUE(contactKernelSupported(bestContactKernel()));
  if (!contactKernelSupported(ContactKernel::kAvx2)) {
    KernelScope scope(ContactKernel::kAvx2);
    EXPECT_FALSE(scope.ok) << "avx2 was accepted where not supported";
    EXPECT_EQ(contactKernel(), ContactKernel::kScalar);
    GTEST_SKIP() << "no AVX2 on this processor: the vector kernel cannot run";
  }
  const ContactParams laws[] = {
      {0.6, 0.43, 0.01}, {0.6, 0.43, 0.0}, {0.6, 0.0, 0.01}, {0.6, 0.0, 0.0}};
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    for (const ContactParams& law : laws) {
      SceneDef s = grainsOverBlade(kind);
      s.shape.spheres = 5;
      s.particle_particle = law;
      // Landed on the blade and the floor, one thread, scalar kernel.
      std::vector<std::uint8_t> landed;
      {
        auto world = World::create(s);
        ASSERT_TRUE(world.ok()) << world.error().message;
        SerialExecutor ex;
        ASSERT_TRUE(world->step(ex, 12000).ok());  // 0.13 s
        landed = world->serialize();
      }
      for (int threads : {1, 2}) {
        std::vector<std::uint64_t> hashes;
        std::size_t contacts = 0;
        for (ContactKernel k : {ContactKernel::kScalar, ContactKernel::kAvx2}) {
          KernelScope scope(k);
          ASSERT_TRUE(scope.ok);
          auto world = World::deserialize(s, landed);
          ASSERT_TRUE(world.ok()) << world.error().message;
          ThreadPoolExecutor ex(threads);
          for (int chunk = 0; chunk < 20; ++chunk) {
            ASSERT_TRUE(world->step(ex, 100).ok());
            contacts = std::max(contacts, world->stats().contacts);
          }
          hashes.push_back(world->stateHash());
        }
        const std::string what =
            toString(s.shape) + ", mu_s " + std::to_string(law.static_friction) + ", mu_r " +
            std::to_string(law.rolling_friction) + ", " + std::to_string(threads) + " thread(s)";
        // Enough contacts at a step (the most at any hundredth step here)
        // that full groups of four go through the lanes, on two threads too: a
        // change of 1e-7 in any one lane operation (tried: the slid
        // history, the history's turn, the rolling lever) changes these
        // hashes.
        EXPECT_GE(contacts, 10u) << what << ": too few contacts to prove anything";
        EXPECT_EQ(hashes[1], hashes[0]) << what;
      }
    }
  }
}

// The Verlet skin decides when the neighbour lists are rebuilt, never which
// contacts act: a pair is listed while it may touch, and forces are summed
// per body over the touching pairs in pair order, which is (sphere, sphere)
// order whatever else the list holds. So the same grains, stirred by a blade
// that throws some of them, give the same state bit for bit with the
// default skin (0.15 minor semi-axes), a wide one (1.5 mm, rebuilds seldom)
// and one of 1e-9 m (a rebuild at almost every step). A staleness test that
// let a touching pair go unlisted for a step changes the state. Spheres and
// clumps; not ellipsoids, whose solver is warm-started from the last step's
// normal while a pair stays listed (same contacts, other round-off).
TEST(Invariant, SkinDecidesWhenListsAreRebuiltNotWhichContactsAct) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere}) {
    std::vector<std::uint64_t> hashes, rebuilds;
    std::size_t blade_contacts = 0;
    for (const double skin : {0.0, 1.5e-3, 1e-9}) {
      SceneDef s = grainsOverBlade(kind);
      s.skin_m = skin;
      auto world = World::create(s);
      ASSERT_TRUE(world.ok()) << world.error().message;
      SerialExecutor ex;
      std::size_t wall_contacts = 0;
      for (int k = 0; k < 80; ++k) {  // 0.18 s: the grains land on the blade and the floor
        const Status st = world->step(ex, 200);
        ASSERT_TRUE(st.ok()) << st.error().message;
        wall_contacts += world->stats().wall_contacts;
      }
      blade_contacts = std::max(blade_contacts, wall_contacts);
      EXPECT_GT(world->stats().contacts, 10u);
      hashes.push_back(world->stateHash());
      rebuilds.push_back(world->stats().rebuilds);
    }
    EXPECT_EQ(hashes[0], hashes[1]) << toString(boxOfGrains(kind, 1).shape);
    EXPECT_EQ(hashes[0], hashes[2]) << toString(boxOfGrains(kind, 1).shape);
    // The three runs rebuilt on different schedules.
    EXPECT_LT(rebuilds[1], rebuilds[0]);
    EXPECT_GT(rebuilds[2], 14000u);  // of 16000 steps
    EXPECT_GT(blade_contacts, 0u);
  }
}

// Reordering the bodies in memory (along a space-filling curve, core/dem/neighbor/morton_reorder.h)
// is a layout, not physics: the contact history moves with the pairs (a
// pair listed from the other body's side after the reorder has its
// tangential displacement reversed), and only the order of each body's
// sums changes. So a run that reorders at step 16384 and one that does not
// agree to round-off after it (measured: 1e-14 m/s at most over the 64
// steps), while a history dropped at the reorder, or carried without its
// sign reversed, gives 1e-3 to 2e-2 m/s (both checked). Particle ids (and
// tags) stay with the particles.
TEST(Invariant, ReorderingBodiesKeepsContactsAndIds) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    SceneDef s = boxOfGrains(kind, 96);
    for (std::size_t i = 0; i < s.particles.size(); ++i) s.particles[i].tag = static_cast<int>(i);
    s.reorder_steps = 16384;
    SceneDef fixed = s;
    fixed.reorder_steps = 0;  // at the first step only
    auto a = World::create(s);
    auto b = World::create(fixed);
    ASSERT_TRUE(a.ok() && b.ok());
    SerialExecutor ex;
    ASSERT_TRUE(a->step(ex, 16383).ok());
    ASSERT_TRUE(b->step(ex, 16383).ok());
    ASSERT_EQ(a->stateHash(), b->stateHash());  // the same schedule so far
    ASSERT_TRUE(a->step(ex, 65).ok());
    ASSERT_TRUE(b->step(ex, 65).ok());
    EXPECT_GT(a->stats().contacts, 10u)
        << toString(s.shape) << " walls " << a->stats().wall_contacts;
    // The reorder moved bodies: other round-off.
    EXPECT_NE(a->stateHash(), b->stateHash()) << "nothing moved: the test proves nothing";
    double dx = 0.0, dv = 0.0;
    for (int i = 0; i < a->size(); ++i) {
      EXPECT_EQ(a->tag(i), i);
      dx = std::max(dx, (a->position(i) - b->position(i)).norm());
      dv = std::max(dv, (a->velocity(i) - b->velocity(i)).norm());
    }
    EXPECT_LT(dx, 1e-12) << toString(s.shape);  // m
    EXPECT_LT(dv, 1e-9) << toString(s.shape);   // m/s
  }
}

// Box2D test_snapshot.c: checkpoint -> restore -> continue matches the
// uninterrupted run bit for bit.
TEST(Checkpoint, RestoreAndContinueMatchesUninterruptedRun) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    const SceneDef s = boxOfGrains(kind, 64);
    SerialExecutor ex;
    auto straight = World::create(s);
    ASSERT_TRUE(straight.ok());
    ASSERT_TRUE(straight->step(ex, 1500).ok());
    const std::vector<std::uint8_t> blob = straight->serialize();
    ASSERT_TRUE(straight->step(ex, 1500).ok());

    auto restored = World::deserialize(s, blob);
    ASSERT_TRUE(restored.ok()) << restored.error().message;
    EXPECT_EQ(restored->stepCount(), 1500);
    ASSERT_TRUE(restored->step(ex, 1500).ok());
    EXPECT_EQ(restored->stateHash(), straight->stateHash()) << toString(s.shape);
  }
}

// A world saved before the normal contact history (format version 2) is
// still read: its contacts carry on as new ones (no history: X = 0 and the
// window's tangent start, contact/contact_law.h). Two grains resting one on
// the other on a floor, saved as version 2 (the version 3 bytes less their
// last four fields, the pairs' and the wall candidates' h_n and d_n, with
// the version set to 2), continue within 1e-9 m of the uninterrupted run
// over 200 steps, where a contact dropped at the restore would let its
// grains fall g t^2/2, about 2e-5 m (measured: 7e-11 to 2e-10 m).
TEST(Checkpoint, ReadsVersion2WorldsWithoutNormalHistory) {
  for (ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kMultisphere, ShapeKind::kEllipsoid}) {
    SceneDef s;
    s.shape.kind = kind;
    s.shape.spheres = 3;
    s.domain_min = Vec3::Constant(-0.1);
    s.domain_max = Vec3::Constant(0.1);
    s.walls = {floorAt(0.0)};
    const double half =
        kind == ShapeKind::kSphere ? std::cbrt(s.semi_axes.prod()) : s.semi_axes.y();
    ParticleState lower, upper;
    lower.position = Vec3(0, half, 0);
    upper.position = Vec3(0, 3.0 * half, 0);
    s.particles = {lower, upper};  // lying flat (long axis along x), at rest
    SerialExecutor ex;
    auto straight = World::create(s);
    ASSERT_TRUE(straight.ok());
    ASSERT_TRUE(straight->step(ex, 8000).ok());  // settled
    ASSERT_GE(straight->stats().contacts, 1u) << toString(s.shape);
    ASSERT_GE(straight->stats().wall_contacts, 1u) << toString(s.shape);
    std::vector<std::uint8_t> blob = straight->serialize();
    // Strip the last four vectors (a u64 count n, then n doubles each),
    // in two pairs of equal counts, found from the end: the largest count
    // at which both vectors' counts match their places (a smaller one can
    // match by chance, where the doubles are 0.0).
    const auto countAt = [&](std::size_t pos) {
      std::uint64_t n = 0;
      std::memcpy(&n, blob.data() + pos, sizeof n);
      return n;
    };
    std::size_t end = blob.size();
    for (int twice = 0; twice < 2; ++twice) {
      bool found = false;
      for (std::size_t k = end / 16; k > 0 && !found; --k) {
        const std::size_t n = k - 1, one = 8 * k;
        if (countAt(end - one) == n && countAt(end - 2 * one) == n) {
          end -= 2 * one;
          found = true;
        }
      }
      ASSERT_TRUE(found);
    }
    blob.resize(end);
    const std::uint32_t v2 = 2;
    std::memcpy(blob.data() + 8, &v2, sizeof v2);  // after the 8-byte magic
    auto restored = World::deserialize(s, blob);
    ASSERT_TRUE(restored.ok()) << restored.error().message;
    ASSERT_TRUE(straight->step(ex, 200).ok());
    ASSERT_TRUE(restored->step(ex, 200).ok());
    double dx = 0.0;
    for (int i = 0; i < straight->size(); ++i)
      dx = std::max(dx, (restored->position(i) - straight->position(i)).norm());
    RecordProperty(std::string("dx_") + toString(s.shape), ::testing::PrintToString(dx));
    EXPECT_LT(dx, 1e-9) << toString(s.shape);
    EXPECT_EQ(restored->stats().contacts, straight->stats().contacts) << toString(s.shape);
  }
}

TEST(Checkpoint, RejectsForeignAndTruncatedBytes) {
  const SceneDef s = boxOfGrains(ShapeKind::kEllipsoid, 8);
  auto w = World::create(s);
  ASSERT_TRUE(w.ok());
  std::vector<std::uint8_t> blob = w->serialize();
  std::vector<std::uint8_t> cut(blob.begin(), blob.begin() + static_cast<long>(blob.size() / 2));
  EXPECT_FALSE(World::deserialize(s, cut).ok());
  std::vector<std::uint8_t> junk(100, 7);
  auto r = World::deserialize(s, junk);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("magic"), std::string::npos);
  SceneDef other = s;
  other.shape.kind = ShapeKind::kSphere;
  EXPECT_FALSE(World::deserialize(other, blob).ok());
}

}  // namespace
}  // namespace ustir::core
