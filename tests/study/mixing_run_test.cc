// MixingRun: a small stirred scene (400 spheres, short tank (small_scene.h), 30 rpm, half a
// revolution, 4 samples per revolution) from the shared layered bed. S falls as the blades mix the
// layers (Liu et al. 2015, Fig. 9: S(N) = s0 + a exp(-b N) decreases monotonically in N); grains
// never vanish: those in the tank plus those reported lost add up to the particle count; checkpoint
// -> restore -> continue equals the uninterrupted run bit-for-bit (Box2D test_snapshot.c;
// docs/design.md, Verification).
#include "core/study/mixing_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <sstream>
#include <thread>

#include "core/study/fill.h"
#include "core/study/run_state.h"
#include "core/study/tank.h"
#include "tests/study/small_scene.h"

namespace ustir::core {
namespace {

using testing::kSmallCount;
using testing::sharedBed;
using testing::smallSpec;

int grainsInTank(const World& w) {
  const TankGeometry t = smallSpec().tank;
  int n = 0;
  for (int i = 0; i < w.size(); ++i) {
    if (w.lost(i)) continue;
    const Vec3 p = w.position(i);
    if (std::abs(p.x()) < t.tank_radius_m + 0.01 && p.y() < t.tank_height_m && p.z() > -0.01 &&
        p.z() < t.tank_length_m + 0.01)
      ++n;
  }
  return n;
}

std::unique_ptr<MixingRun> fromBed(const MixingSpec& spec) {
  Result<std::unique_ptr<MixingRun>> r = createMixingRunFromBed(spec, sharedBed());
  EXPECT_TRUE(r.ok()) << r.error().message;
  return std::move(r).value();
}

TEST(MixingRun, CreateIsCheapAndValidates) {
  MixingSpec bad = smallSpec();
  bad.rpm = -1;
  Result<std::unique_ptr<MixingRun>> r = MixingRun::create(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.error().message, ::testing::HasSubstr("rpm"));
  Result<std::unique_ptr<MixingRun>> ok = MixingRun::create(smallSpec());
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_EQ((*ok)->phase(), RunPhase::kFilling);
  // 1 + revolutions x samples_per_revolution = 1 + 0.5 x 4.
  EXPECT_EQ((*ok)->totalSamples(), 3);
  EXPECT_EQ((*ok)->fillProgress().particles_poured, kSmallCount / 2);
  EXPECT_EQ((*ok)->checkpoint().size() > 8, true);
}

TEST(MixingRun, StirringLowersSAndLosesNothingSilently) {
  MixingSpec spec = smallSpec();
  spec.analysis.trajectory_particles = {0, 399};
  spec.analysis.trajectory_random_count = 2;
  spec.analysis.trajectory_interval_s = 0.05;
  spec.analysis.velocity_field_angles_deg = {0.0, 90.0};
  std::unique_ptr<MixingRun> run = fromBed(spec);
  ThreadPoolExecutor ex(2);
  std::vector<Sample> got;
  while (run->phase() != RunPhase::kFinished) {
    Result<Sample> s = run->advance(ex, nullptr);
    ASSERT_TRUE(s.ok()) << s.error().message;
    got.push_back(*s);
    const World* w = runWorld(*run);
    ASSERT_NE(w, nullptr);
    // Every grain is in the tank or counted lost.
    EXPECT_EQ(grainsInTank(*w) + s->particles_lost, kSmallCount);
    EXPECT_EQ(s->particles_lost, w->lostCount());
  }
  ASSERT_EQ(got.size(), 3u);
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].index, static_cast<int>(k));
    EXPECT_DOUBLE_EQ(got[k].revolution, 0.25 * static_cast<double>(k));
    // Sample k lands on the step nearest t = N 60 / rpm: within dt / 2.
    EXPECT_NEAR(got[k].sim_time_s, got[k].revolution * 2.0, 1e-4);
    EXPECT_GT(got[k].particles_in_slab, 0);
    EXPECT_GE(got[k].separation_index, 0.0);
    EXPECT_LE(got[k].separation_index, 0.5 + 1e-12);  // S <= sqrt(p (1 - p)) <= 1/2, eq. (7)
    // The deepest overlap since the previous sample: none before stirring
    // (sample 0 is the bed as settled), then a bed under its own weight
    // (a few percent of the minor semi-axis, and below the health limit
    // the run kept to: no recovery in this run).
    EXPECT_EQ(got[k].recoveries, 0);
    if (k == 0) {
      EXPECT_EQ(got[k].max_overlap_fraction, 0.0);
    } else {
      EXPECT_GT(got[k].max_overlap_fraction, 0.0);
      EXPECT_LT(got[k].max_overlap_fraction, 0.4);
    }
  }
  // A layered bed starts segregated (paper: S(0) ~ 0.46; this small bed of
  // spheres measured 0.44) and the blades mix it: S(0.5) measured 0.34
  // (paper, Table 2 at 30 rpm: 0.074 + 0.389 exp(-0.237 x 0.5) = 0.42).
  EXPECT_GT(got.front().separation_index, 0.3);
  EXPECT_LT(got.back().separation_index, got.front().separation_index);
  for (const Sample& s : got)
    std::printf("N=%.2f S=%.4f M=%.4f Nt=%d lost=%d wall=%.2fs\n", s.revolution, s.separation_index,
                s.lacey_index, s.particles_in_slab, s.particles_lost, s.wall_time_s);

  // Recordings: 4 tracks (2 explicit + 2 random, distinct), one point per
  // 0.05 s over 1 s (21 points); fields at 0 and 90 degrees of revolution 0.
  const std::vector<Trajectory> tr = run->trajectories();
  ASSERT_EQ(tr.size(), 4u);
  EXPECT_EQ(tr[0].particle, 0);
  EXPECT_EQ(tr[1].particle, 399);
  EXPECT_NE(tr[2].particle, tr[3].particle);
  for (const Trajectory& t : tr) EXPECT_EQ(t.points.size(), 21u);
  const std::vector<VelocityField> vf = run->velocityFields();
  ASSERT_EQ(vf.size(), 2u);
  EXPECT_EQ(vf[1].revolution, 0);
  EXPECT_DOUBLE_EQ(vf[1].shaft_angle_deg, 90.0);
  EXPECT_EQ(vf[1].nx * vf[1].ny, static_cast<int>(vf[1].count.size()));
  // The VTK snapshot holds every grain still in the tank.
  std::ostringstream points;
  points << "POINTS " << kSmallCount - got.back().particles_lost;
  EXPECT_THAT(run->vtkSnapshot(), ::testing::HasSubstr(points.str()));
  EXPECT_FALSE(run->advance(ex, nullptr).ok());  // finished
}

// Fig. 3(a) of the paper: the settled layered bed seen along the axis,
// layer 1 (poured second) on top of layer 0. crossSection() holds exactly
// the grains whose centre is in the analysis slab, each drawn at the
// equal-volume radius for the sphere model (round-off tolerance).
TEST(MixingRun, CrossSectionOfTheSettledBedShowsTwoLayers) {
  const MixingSpec spec = smallSpec();
  std::unique_ptr<MixingRun> run = fromBed(spec);
  Result<std::vector<analysis::ProjectedEllipse>> cs = run->crossSection();
  ASSERT_TRUE(cs.ok()) << cs.error().message;
  const World* w = runWorld(*run);
  ASSERT_NE(w, nullptr);
  int in_slab = 0;
  for (int i = 0; i < w->size(); ++i)
    if (!w->lost(i) && std::abs(w->position(i).z() - spec.analysis.slab_center_z_m) <=
                           0.5 * spec.analysis.cell_dz_m)
      ++in_slab;
  ASSERT_GT(in_slab, 20);
  EXPECT_EQ(static_cast<int>(cs->size()), in_slab);
  const double r =
      std::cbrt(spec.semi_axis_long_m * spec.semi_axis_short_m * spec.semi_axis_short_m);
  double y_sum[2] = {0, 0};
  int n[2] = {0, 0};
  for (const analysis::ProjectedEllipse& e : *cs) {
    EXPECT_NEAR(e.semi_major_m, r, 1e-12);
    EXPECT_NEAR(e.semi_minor_m, r, 1e-12);
    EXPECT_LT(std::abs(e.cx_m), spec.tank.tank_radius_m);
    EXPECT_GT(e.cy_m, -spec.tank.tank_radius_m);
    ASSERT_TRUE(e.layer == 0 || e.layer == 1);
    y_sum[e.layer] += e.cy_m;
    ++n[e.layer];
  }
  ASSERT_GT(n[0], 0);
  ASSERT_GT(n[1], 0);
  // Layer 1 lies above layer 0 by about half the bed depth (~25 mm here):
  // at least a grain diameter between the mean heights.
  EXPECT_GT(y_sum[1] / n[1] - y_sum[0] / n[0], 2.0 * r);
}

TEST(MixingRun, CheckpointRestoreContinuesBitForBit) {
  MixingSpec spec = smallSpec();
  spec.revolutions = 0.125;
  spec.analysis.samples_per_revolution = 16;  // 3 samples, 1/16 revolution apart
  spec.analysis.trajectory_random_count = 3;
  ThreadPoolExecutor ex(2);

  std::unique_ptr<MixingRun> straight = fromBed(spec);
  std::vector<double> s_straight;
  while (straight->phase() != RunPhase::kFinished) {
    Result<Sample> s = straight->advance(ex, nullptr);
    ASSERT_TRUE(s.ok()) << s.error().message;
    s_straight.push_back(s->separation_index);
  }

  std::unique_ptr<MixingRun> first = fromBed(spec);
  ASSERT_TRUE(first->advance(ex, nullptr).ok());
  ASSERT_TRUE(first->advance(ex, nullptr).ok());
  const std::vector<std::uint8_t> ck = first->checkpoint();
  EXPECT_EQ(std::string(ck.begin(), ck.begin() + 8), "USTIRCK1");
  first.reset();
  Result<std::unique_ptr<MixingRun>> restored = MixingRun::restore(spec, ck);
  ASSERT_TRUE(restored.ok()) << restored.error().message;
  std::unique_ptr<MixingRun> second = std::move(restored).value();
  EXPECT_EQ(second->samples().size(), 2u);
  while (second->phase() != RunPhase::kFinished) {
    Result<Sample> s = second->advance(ex, nullptr);
    ASSERT_TRUE(s.ok()) << s.error().message;
  }
  ASSERT_EQ(second->samples().size(), s_straight.size());
  for (std::size_t k = 0; k < s_straight.size(); ++k)
    EXPECT_EQ(second->samples()[k].separation_index, s_straight[k]) << "sample " << k;
  EXPECT_EQ(runWorld(*second)->stateHash(), runWorld(*straight)->stateHash());
  const std::vector<Trajectory> a = straight->trajectories(), b = second->trajectories();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].points.size(), b[i].points.size());
    EXPECT_EQ(a[i].points.back().x_m, b[i].points.back().x_m);
  }

  // A corrupt checkpoint is refused, not crashed on.
  std::vector<std::uint8_t> bad = ck;
  bad.resize(bad.size() / 2);
  EXPECT_FALSE(MixingRun::restore(spec, bad).ok());
}

TEST(MixingRun, ResumedAtAnotherStepKeepsEveryEventAtItsTime) {
  // A run checkpointed after two samples and resumed at two thirds of its
  // step: the later samples and trajectory points fall at their simulated
  // times (within half the new step: each is placed on the nearest step),
  // and the change is listed once. The bed is not the uninterrupted run's
  // bit for bit (another step is another integration), but it loses no
  // grain.
  MixingSpec spec = smallSpec();
  spec.revolutions = 0.125;
  spec.analysis.samples_per_revolution = 16;
  spec.analysis.trajectory_random_count = 2;
  ThreadPoolExecutor ex(2);
  std::unique_ptr<MixingRun> first = fromBed(spec);
  ASSERT_TRUE(first->advance(ex, nullptr).ok());
  ASSERT_TRUE(first->advance(ex, nullptr).ok());
  const std::vector<std::uint8_t> ck = first->checkpoint();
  const double old_dt = runWorld(*first)->timeStep();

  MixingSpec finer = spec;
  finer.rayleigh_fraction = spec.rayleigh_fraction * 2.0 / 3.0;
  Result<std::unique_ptr<MixingRun>> restored = MixingRun::restore(finer, ck);
  ASSERT_TRUE(restored.ok()) << restored.error().message;
  MixingRun& run = **restored;
  const double new_dt = runWorld(run)->timeStep();
  EXPECT_NEAR(new_dt / old_dt, 2.0 / 3.0, 1e-12);
  while (run.phase() != RunPhase::kFinished) ASSERT_TRUE(run.advance(ex, nullptr).ok());
  const double period = 60.0 / spec.rpm / spec.analysis.samples_per_revolution;
  ASSERT_EQ(run.samples().size(), 3u);
  for (const Sample& s : run.samples()) {
    const double dt = s.index < 2 ? old_dt : new_dt;
    EXPECT_NEAR(s.sim_time_s, s.index * period, 0.5 * dt + 1e-12) << "sample " << s.index;
  }
  for (const Trajectory& t : run.trajectories())
    for (std::size_t j = 0; j < t.points.size(); ++j)
      EXPECT_NEAR(t.points[j].t_s, static_cast<double>(j) * spec.analysis.trajectory_interval_s,
                  0.5 * old_dt + 1e-12)
          << "point " << j;
  ASSERT_EQ(run.stepChanges().size(), 1u);
  EXPECT_NEAR(run.stepChanges()[0].at_s, period, 0.5 * old_dt);
  EXPECT_EQ(run.stepChanges()[0].from_s, old_dt);
  EXPECT_EQ(run.stepChanges()[0].to_s, new_dt);
  EXPECT_EQ(runWorld(run)->lostCount(), 0);
  // The change survives a further checkpoint.
  Result<std::unique_ptr<MixingRun>> again = MixingRun::restore(finer, run.checkpoint());
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ((*again)->stepChanges().size(), 1u);
}

TEST(MixingRun, AGuardFaultGoesBackAndRecordsEveryEventOnce) {
  // A fault (injected, as a tripped guard would be) between samples, after
  // trajectory points and a velocity field were recorded: the run goes back
  // to a snapshot, drops what it recorded past it, steps finer for a
  // stretch and records again. The events are those of the run without
  // the fault, at the same times; the sample counts the recovery and the
  // stretch is listed. Through a checkpoint inside the stretch it gives
  // the same bits.
  MixingSpec spec = smallSpec();
  spec.revolutions = 0.125;
  spec.analysis.samples_per_revolution = 8;
  spec.analysis.trajectory_random_count = 2;
  spec.analysis.trajectory_interval_s = 0.02;
  spec.analysis.velocity_field_angles_deg = {10.0, 20.0};
  spec.guard.snapshot_interval = 1000;
  spec.guard.stretch_steps = 300;
  ThreadPoolExecutor ex(2);
  auto finish = [&](MixingRun& run) {
    while (run.phase() != RunPhase::kFinished) ASSERT_TRUE(run.advance(ex, nullptr).ok());
  };
  std::unique_ptr<MixingRun> plain = fromBed(spec);
  finish(*plain);

  std::unique_ptr<MixingRun> hit = fromBed(spec);
  ASSERT_TRUE(hit->advance(ex, nullptr).ok());  // sample 0, at the start
  const double dt = runWorld(*hit)->timeStep();
  // The fault at 0.125 s comes after both fields (10 and 20 degrees of the
  // shaft at 30 rpm: 1/18 and 1/9 s) and trajectory points every 0.02 s.
  // The snapshots are 1000 steps apart from sample 0 on; the run goes back
  // to the older of the last two, before the 20-degree field and the
  // points at 0.10 and 0.12 s, which it records again.
  const std::int64_t fault = std::llround(0.125 / dt);
  const std::int64_t back_to = (fault / 1000 - 1) * 1000;
  ASSERT_LT(back_to * dt, 0.10);
  ASSERT_GT(back_to * dt, 1.0 / 18.0);
  runStepper(*hit)->injectFault(fault);
  ASSERT_TRUE(hit->advance(ex, nullptr).ok());  // sample 1 at 1/8 rev = 0.25 s
  ASSERT_EQ(hit->phase(), RunPhase::kFinished);
  EXPECT_EQ(hit->samples().back().recoveries, 1);
  EXPECT_EQ(hit->samples().back().pinches, 0) << "a fault at the run's own step is no pinch";
  ASSERT_EQ(hit->fineStretches().size(), 1u);
  const FineStretch f = hit->fineStretches()[0];
  EXPECT_NEAR(f.fault_time_s, fault * dt, 1e-9);
  EXPECT_NEAR(f.start_s, back_to * dt, 1e-9);
  EXPECT_NEAR(f.end_s, (fault + 300) * dt, 1e-9);
  EXPECT_EQ(f.time_step_s, dt / 4);
  EXPECT_NE(f.reason.find("injected fault"), std::string::npos);

  ASSERT_EQ(hit->samples().size(), plain->samples().size());
  for (std::size_t k = 0; k < plain->samples().size(); ++k)
    EXPECT_NEAR(hit->samples()[k].sim_time_s, plain->samples()[k].sim_time_s, 1e-9);
  const auto ta = plain->trajectories(), tb = hit->trajectories();
  ASSERT_EQ(ta.size(), tb.size());
  for (std::size_t i = 0; i < ta.size(); ++i) {
    ASSERT_EQ(tb[i].points.size(), ta[i].points.size()) << "each point once";
    for (std::size_t j = 0; j < ta[i].points.size(); ++j)
      EXPECT_NEAR(tb[i].points[j].t_s, ta[i].points[j].t_s, 1e-9);
  }
  const auto fa = plain->velocityFields(), fb = hit->velocityFields();
  ASSERT_EQ(fb.size(), fa.size());
  ASSERT_EQ(fa.size(), 2u);
  for (std::size_t i = 0; i < fa.size(); ++i) {
    EXPECT_EQ(fb[i].revolution, fa[i].revolution);
    EXPECT_EQ(fb[i].shaft_angle_deg, fa[i].shaft_angle_deg);
  }

  // The same run cancelled just after going back (inside the finer
  // stretch), checkpointed and restored: the same bits and events at the end.
  std::unique_ptr<MixingRun> again = fromBed(spec);
  ASSERT_TRUE(again->advance(ex, nullptr).ok());
  GuardedStepper* g = runStepper(*again);
  g->injectFault(fault);
  std::atomic<bool> stop{false};
  auto drop_events = g->onRollback;  // the run's own: it drops what lies past the snapshot
  g->onRollback = [&stop, drop_events](std::int64_t step) {
    drop_events(step);
    stop = true;
  };
  Result<Sample> cut = again->advance(ex, &stop);
  ASSERT_FALSE(cut.ok());
  ASSERT_EQ(cut.error().kind, Error::Kind::kCancelled);
  ASSERT_TRUE(g->inFineStretch());
  Result<std::unique_ptr<MixingRun>> back = MixingRun::restore(spec, again->checkpoint());
  ASSERT_TRUE(back.ok()) << back.error().message;
  finish(**back);
  EXPECT_EQ(runWorld(**back)->stateHash(), runWorld(*hit)->stateHash());
  EXPECT_EQ((*back)->samples().back().recoveries, 1);
  ASSERT_EQ((*back)->trajectories()[0].points.size(), ta[0].points.size());
  EXPECT_EQ((*back)->trajectories()[0].points.back().x_m, tb[0].points.back().x_m);
  EXPECT_EQ((*back)->velocityFields().size(), 2u);
}

TEST(MixingRun, CheckpointWhileFillingRestoresTheFill) {
  // A fill cancelled in the middle of the pour is checkpointed and resumes
  // in the filling phase with the same state. (Cancelled after 50 ms of
  // stepping rather than before the first step, so that the pour is under
  // way when the checkpoint is taken.)
  Result<std::unique_ptr<MixingRun>> run = MixingRun::create(smallSpec());
  ASSERT_TRUE(run.ok()) << run.error().message;
  ThreadPoolExecutor ex(2);
  std::atomic<bool> cancel{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    cancel = true;
  });
  Result<Sample> c = (*run)->advance(ex, &cancel);
  stopper.join();
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().kind, Error::Kind::kCancelled);
  const std::vector<std::uint8_t> ck = (*run)->checkpoint();
  Result<std::unique_ptr<MixingRun>> back = MixingRun::restore(smallSpec(), ck);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ((*back)->phase(), RunPhase::kFilling);
  EXPECT_EQ(runWorld(**back)->stateHash(), runWorld(**run)->stateHash());
  EXPECT_EQ((*back)->fillProgress().particles_poured, kSmallCount / 2);
  EXPECT_EQ((*back)->checkpoint(), ck);
}

TEST(MixingRun, CancelReturnsCancelledAndResumes) {
  MixingSpec spec = smallSpec();
  spec.revolutions = 0.0625;
  spec.analysis.samples_per_revolution = 16;
  std::unique_ptr<MixingRun> run = fromBed(spec);
  ThreadPoolExecutor ex(2);
  ASSERT_TRUE(run->advance(ex, nullptr).ok());
  std::atomic<bool> cancel{true};
  Result<Sample> c = run->advance(ex, &cancel);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().kind, Error::Kind::kCancelled);
  cancel = false;
  Result<Sample> s = run->advance(ex, &cancel);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->index, 1);
  EXPECT_EQ(run->phase(), RunPhase::kFinished);
}

}  // namespace
}  // namespace ustir::core
