// The fill (fill.h): the pour has no overlaps by construction; the settled
// bed has settled (kinetic energy per grain below
// kSettledKineticEnergyPerGrainJ = 1e-9 J), holds every grain inside the
// tank, has no overlap beyond 1% of the sphere radius (the Hertz static
// overlap under ~10 grains of weight is ~3 um = 0.16% of r = 1.9 mm:
// delta = (9 F^2 / (16 R* E*^2))^(1/3), Johnson, Contact Mechanics, 1985,
// eq. 4.23), and splits the layers half/half with layer 0 below.
#include "core/study/fill.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include "core/study/tank.h"
#include "tests/study/small_scene.h"

namespace ustir::core {
namespace {

using testing::kSmallCount;
using testing::sharedBed;
using testing::smallSpec;

TEST(Fill, LayeredBedSettlesWithoutOverlapsAndSplitsHalfHalf) {
  const MixingSpec spec = smallSpec();
  Result<World> wr = worldFromBed(spec, sharedBed());
  ASSERT_TRUE(wr.ok()) << wr.error().message;
  const World& w = *wr;
  ASSERT_EQ(w.size(), kSmallCount);
  EXPECT_EQ(w.lostCount(), 0);
  // Settled: the fill's stopping criterion.
  EXPECT_LT(w.kineticEnergy() / w.size(), kSettledKineticEnergyPerGrainJ);

  const double r = grainBoundRadius(spec);  // equal-volume sphere radius
  const TankGeometry& t = spec.tank;
  int n0 = 0, n1 = 0;
  double y0 = 0, y1 = 0, max_overlap = 0;
  for (int i = 0; i < w.size(); ++i) {
    const Vec3 p = w.position(i);
    EXPECT_LT(std::abs(p.x()), t.tank_radius_m);
    EXPECT_GT(p.y(), -t.tank_radius_m);
    EXPECT_LT(p.y(), t.tank_height_m - t.tank_radius_m);
    EXPECT_GT(p.z(), 0.0);
    EXPECT_LT(p.z(), t.tank_length_m);
    (w.tag(i) == 0 ? n0 : n1)++;
    (w.tag(i) == 0 ? y0 : y1) += p.y();
    for (int j = 0; j < i; ++j)
      max_overlap = std::max(max_overlap, 2.0 * r - (p - w.position(j)).norm());
  }
  EXPECT_LT(max_overlap, 0.01 * r);
  EXPECT_EQ(n0, kSmallCount / 2);
  EXPECT_EQ(n1, kSmallCount - kSmallCount / 2);
  EXPECT_LT(y0 / n0, y1 / n1);  // layer 0 poured first lies lower on average
}

TEST(Fill, AllAtOnceTagsTheLowerHalfByHeight) {
  MixingSpec spec = smallSpec();
  spec.particle_count = 150;  // fewer: this pour is for the tags only
  spec.fill = FillMode::kAllAtOnce;
  ThreadPoolExecutor ex(2);
  int calls = 0;
  Result<std::vector<std::uint8_t>> bed = settleBed(spec, ex, [&](const FillProgress& p) {
    ++calls;
    EXPECT_EQ(p.particles_poured, 150);
  });
  ASSERT_TRUE(bed.ok()) << bed.error().message;
  EXPECT_GT(calls, 0);
  Result<World> w = worldFromBed(spec, *bed);
  ASSERT_TRUE(w.ok()) << w.error().message;
  double max0 = -kInf, min1 = kInf;
  int n0 = 0;
  for (int i = 0; i < w->size(); ++i) {
    if (w->tag(i) == 0) {
      ++n0;
      max0 = std::max(max0, w->position(i).y());
    } else {
      min1 = std::min(min1, w->position(i).y());
    }
  }
  EXPECT_EQ(n0, 75);
  EXPECT_LE(max0, min1);  // a sharp interface by construction
}

TEST(Fill, BedRejectsAnotherSpec) {
  MixingSpec spec = smallSpec();
  spec.particle_count = kSmallCount + 1;
  EXPECT_FALSE(worldFromBed(spec, sharedBed()).ok());
  spec = smallSpec();
  spec.rayleigh_fraction = 0.2;  // another time step
  EXPECT_FALSE(worldFromBed(spec, sharedBed()).ok());
  std::vector<std::uint8_t> junk = sharedBed();
  junk[0] = 'X';
  EXPECT_FALSE(worldFromBed(smallSpec(), junk).ok());
}

TEST(Fill, TheBedKeyNamesWhatThePourDependsOnAndNothingElse) {
  const MixingSpec base = smallSpec();
  const std::string key = bedKey(base);
  // What happens after the pour shares the bed: the runs of a study at
  // several speeds start from one.
  MixingSpec after = base;
  after.rpm = 10.0;
  after.revolutions = 15.0;
  after.analysis.samples_per_revolution = 4;
  after.analysis.snapshot_revolutions = {1, 2};
  after.health.max_overlap_fraction = 0.3;
  after.guard.enabled = false;
  EXPECT_EQ(bedKey(after), key);
  // What the pour depends on does not.
  std::vector<MixingSpec> others(9, base);
  others[0].seed = base.seed + 1;
  others[1].rayleigh_fraction = 0.2;  // another step
  others[2].tank.shaft_radius_m = 0.004;
  others[3].tank.blade_stagger_deg = 90.0;
  others[4].particle_count = kSmallCount + 2;
  others[5].shape = ShapeModel{ShapeKind::kMultisphere, 3};
  others[6].particle_particle.restitution = 0.5;
  others[7].fill = FillMode::kAllAtOnce;
  others[8].wall_material.shear_modulus_pa *= 2.0;
  std::set<std::string> keys = {key};
  for (const MixingSpec& o : others) keys.insert(bedKey(o));
  EXPECT_EQ(keys.size(), others.size() + 1) << "each changes the key";
  // The same time step given in seconds instead of as a fraction of T_R is
  // the same pour.
  MixingSpec seconds = base;
  seconds.time_step_s = effectiveTimeStep(fillScene(base));
  EXPECT_EQ(bedKey(seconds), key);
}

TEST(Fill, ThePourPhysicsFingerprintSeesTheGrainAndTheWallContactLaws) {
  // Its grains must collide with each other and with the wall, or a
  // change to either law would slip past it: the restitution of each
  // changes the bounce, so the hash, for every shape model.
  for (const ShapeModel shape :
       {ShapeModel{ShapeKind::kEllipsoid, 5}, ShapeModel{ShapeKind::kMultisphere, 3},
        ShapeModel{ShapeKind::kSphere, 5}}) {
    MixingSpec spec = smallSpec();
    spec.shape = shape;
    const std::uint64_t base = pourPhysicsFingerprint(spec);
    EXPECT_NE(base, 0u) << toString(shape);
    EXPECT_EQ(pourPhysicsFingerprint(spec), base) << "deterministic";
    MixingSpec pp = spec;
    pp.particle_particle.restitution = 0.5;
    EXPECT_NE(pourPhysicsFingerprint(pp), base) << toString(shape) << ": the grains touch";
    MixingSpec pw = spec;
    pw.particle_wall.restitution = 0.5;
    EXPECT_NE(pourPhysicsFingerprint(pw), base) << toString(shape) << ": a grain meets the wall";
    MixingSpec later = spec;
    later.rpm = 10.0;
    EXPECT_EQ(pourPhysicsFingerprint(later), base);
  }
}

TEST(Fill, ARunHandsOutTheBedItPouredOnceAndItIsTheBedSettleBedPours) {
  Result<std::unique_ptr<MixingRun>> run = MixingRun::create(smallSpec());
  ASSERT_TRUE(run.ok()) << run.error().message;
  EXPECT_TRUE((*run)->takeSettledBed().empty()) << "nothing poured yet";
  ThreadPoolExecutor ex(2);
  Result<Sample> s0 = (*run)->advance(ex, nullptr);
  ASSERT_TRUE(s0.ok()) << s0.error().message;
  const std::vector<std::uint8_t> bed = (*run)->takeSettledBed();
  EXPECT_EQ(bed, sharedBed()) << "the same bits as settleBed";
  EXPECT_TRUE((*run)->takeSettledBed().empty()) << "handed out once";
  // A run made from that bed pours nothing and has none to hand out.
  Result<std::unique_ptr<MixingRun>> again = createMixingRunFromBed(smallSpec(), bed);
  ASSERT_TRUE(again.ok()) << again.error().message;
  Result<Sample> t0 = (*again)->advance(ex, nullptr);
  ASSERT_TRUE(t0.ok()) << t0.error().message;
  EXPECT_EQ(t0->separation_index, s0->separation_index);
  EXPECT_TRUE((*again)->takeSettledBed().empty());
}

}  // namespace
}  // namespace ustir::core
