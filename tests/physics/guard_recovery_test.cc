// A run that trips a health guard goes back and carries on finer
// (core/dem/guarded_stepper.h).
//
// The scene: grains fired at 33 m/s into a V-groove of two planes (30
// degrees either side of the vertical), at the largest step the core
// admits (stableTimeStep). At that step the first sample inside the
// contact lands deeper than the continuous impact ever goes, and for some
// onsets within the step deeper than the guard's 0.4 x the minor
// semi-axis; at a quarter of the step the sampled overlap stays within
// about 10% of the continuous peak, below the guard (measured over eight
// onsets for one grain of this scene: 0.444 at the full step, 0.394 at a
// quarter; 0.577 and 0.505 at 45 m/s). Hertz's peak
// overlap for a sphere on a rigid plane, delta = (15 m v^2 / (16 E*
// sqrt(R)))^(2/5), grows as v^(4/5): at 45 m/s it is beyond the guard at
// any step, the case the recovery must not hide: a pinch, let through
// below guard.pinch_overlap_fraction and stopping the run beyond it.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/dem/guarded_stepper.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

constexpr int kGrains = 12;

SceneDef grooveScene(double speed) {
  SceneDef s = testing::emptyScene(Vec3(0.0035, 0.0014, 0.0014), ShapeKind::kSphere);
  s.particle_wall = ContactParams{0.6, 0.3, 0.0};
  const double half = 30.0 * std::numbers::pi / 180.0;
  s.walls.push_back(
      testing::planeWall("left", Vec3::Zero(), Vec3(std::cos(half), std::sin(half), 0)));
  s.walls.push_back(
      testing::planeWall("right", Vec3::Zero(), Vec3(-std::cos(half), std::sin(half), 0)));
  s.time_step_s = stableTimeStep(s);
  // Grains along the groove, 9 mm apart (more than a diameter), each
  // starting a fraction of a step's flight higher than the last: their
  // contacts begin at onsets spread over the step.
  for (int k = 0; k < kGrains; ++k) {
    ParticleState p;
    p.position = Vec3(0, 0.01 + (k / static_cast<double>(kGrains)) * speed * s.time_step_s,
                      -0.05 + 0.009 * k);
    p.velocity = Vec3(0, -speed, 0);
    s.particles.push_back(p);
  }
  return s;
}

// Own steps for the grains to reach the groove (~6 steps at 33 m/s),
// bounce and leave it, and for the finer stretches to be over.
std::int64_t flightSteps(const SceneDef& s, double speed) {
  return static_cast<std::int64_t>(std::ceil(3.0 * 0.01 / speed / s.time_step_s)) + 20;
}

// Scaled to the flight: snapshots every 4 own steps, 8 finer past a fault.
GuardPolicy shortPolicy() {
  GuardPolicy p;
  p.snapshot_interval = 4;
  p.stretch_steps = 8;
  return p;
}

GuardedStepper makeStepper(const SceneDef& s, GuardPolicy policy = shortPolicy()) {
  Result<World> w = World::create(s);
  EXPECT_TRUE(w.ok()) << w.error().message;
  return GuardedStepper(std::move(w).value(), s, policy);
}

// Advances g over the grains' flight at `speed` on one thread; the first
// failure, or OK.
Status runThroughTheFlight(GuardedStepper& g, const SceneDef& s, double speed) {
  SerialExecutor ex;
  Status st = okStatus();
  const std::int64_t target = flightSteps(s, speed);
  while (st.ok() && g.steps() < target) st = g.advance(ex, target - g.steps());
  return st;
}

TEST(GuardRecovery, TheGrooveTripsTheGuardAtTheStabilityLimit) {
  // Without recovery the scene dies: the test below recovers from a real fault.
  const SceneDef s = grooveScene(33.0);
  GuardPolicy off = shortPolicy();
  off.enabled = false;
  GuardedStepper g = makeStepper(s, off);
  SerialExecutor ex;
  const Status st = g.advance(ex, flightSteps(s, 33.0));
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
  EXPECT_NE(st.error().message.find("overlaps wall"), std::string::npos) << st.error().message;
}

TEST(GuardRecovery, AGrainDrivenIntoANarrowingGapRecoversAndFinishes) {
  const SceneDef s = grooveScene(33.0);
  GuardedStepper g = makeStepper(s);
  SerialExecutor ex;
  const World& w = g.world();
  const double ke0 = w.kineticEnergy();
  const std::int64_t target = flightSteps(s, 33.0);
  int rollbacks = 0;
  g.onRollback = [&](std::int64_t) { ++rollbacks; };
  double deepest = 0.0;
  while (g.steps() < target) {
    ASSERT_TRUE(g.advance(ex, 1).ok());
    deepest = std::max(deepest, g.world().stats().max_overlap_ratio);
  }
  EXPECT_GE(g.recoveries(), 1);
  EXPECT_EQ(rollbacks, g.recoveries());
  // What the run kept never went past the guard; the stepper's peak covers
  // every world step, the loop's only the last of each own step.
  EXPECT_LE(deepest, s.health.max_overlap_fraction);
  EXPECT_GE(g.peakOverlapFraction(), deepest);
  EXPECT_LE(g.peakOverlapFraction(), s.health.max_overlap_fraction);
  ASSERT_FALSE(g.stretches().empty());
  for (const FineStretch& f : g.stretches()) {
    EXPECT_LE(f.time_step_s, s.time_step_s / 4 * (1 + 1e-12));
    EXPECT_EQ(f.own_step_s, s.time_step_s);
    EXPECT_LT(f.start_s, f.fault_time_s);
    EXPECT_LE(f.fault_time_s, f.end_s + 1e-12);
    EXPECT_NE(f.reason.find("overlaps wall"), std::string::npos);
  }
  // Back at its own step once the stretches are over.
  EXPECT_FALSE(g.inFineStretch());
  EXPECT_EQ(g.world().timeStep(), s.time_step_s);
  // Every grain bounced out of the groove and none was lost; the dashpot
  // (e = 0.6) took energy, none was made.
  for (int i = 0; i < kGrains; ++i) {
    EXPECT_FALSE(g.world().lost(i));
    EXPECT_GT(g.world().velocity(i).y(), 0.0) << "grain " << i;
  }
  EXPECT_LT(g.world().kineticEnergy(), ke0);
}

TEST(GuardRecovery, RecoveryIsDeterministicAcrossThreadsAndCheckpoints) {
  const SceneDef s = grooveScene(33.0);
  const std::int64_t target = flightSteps(s, 33.0);
  auto finish = [&](GuardedStepper& g, Executor& ex) {
    while (g.steps() < target) ASSERT_TRUE(g.advance(ex, target - g.steps()).ok());
  };
  SerialExecutor serial;
  ThreadPoolExecutor pool(2);
  GuardedStepper one = makeStepper(s);
  finish(one, serial);
  GuardedStepper two = makeStepper(s);
  finish(two, pool);
  ASSERT_GE(one.recoveries(), 1);
  EXPECT_EQ(one.world().stateHash(), two.world().stateHash());
  EXPECT_EQ(one.recoveries(), two.recoveries());

  // Checkpointed inside a finer stretch and restored: the same bits at the
  // end as the run that went on.
  GuardedStepper first = makeStepper(s);
  while (!first.inFineStretch()) {
    ASSERT_LT(first.steps(), target);
    ASSERT_TRUE(first.advance(serial, 1).ok());
  }
  const std::vector<std::uint8_t> bytes = first.serialize();
  Result<GuardedStepper> second = GuardedStepper::restore(s, shortPolicy(), bytes);
  ASSERT_TRUE(second.ok()) << second.error().message;
  EXPECT_TRUE(second->inFineStretch());
  EXPECT_EQ(second->serialize(), bytes);
  finish(first, serial);
  finish(*second, serial);
  EXPECT_EQ(first.world().stateHash(), one.world().stateHash());
  EXPECT_EQ(second->world().stateHash(), one.world().stateHash());
  EXPECT_EQ(second->recoveries(), one.recoveries());
}

TEST(GuardRecovery, AFaultNoFinerStepResolvesStopsTheRunAndSaysSo) {
  // At 45 m/s the impact itself goes past the guard: the recovery tries
  // dt / 4 and dt / 8 (max_factor 8), faults again, and, with pinches
  // not let through, gives up.
  const SceneDef s = grooveScene(45.0);
  GuardPolicy p = shortPolicy();
  p.max_factor = 8;
  p.pinch_overlap_fraction = 0.0;
  GuardedStepper g = makeStepper(s, p);
  const Status st = runThroughTheFlight(g, s, 45.0);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
  EXPECT_NE(st.error().message.find("faulted again at dt / 8"), std::string::npos)
      << st.error().message;
  EXPECT_NE(st.error().message.find("the step is not the cause"), std::string::npos);
  EXPECT_EQ(g.recoveries(), 2);
}

// The same 45 m/s impact with pinches let through below 0.6 of the minor
// semi-axis (the default): the overlap the finest step (dt / 8) trips on
// again is the impact's own (Hertz's peak grows as v^(4/5), about 0.5
// here at any fine step), so the stretch runs again at dt / 8 with the
// limit at 0.6, each such fault counted as a pinch, and the run finishes:
// every grain bounces out, none lost, no energy made, the deepest overlap
// between the guard and the pinch bound; then the run is back at its own
// step and limit. Deterministic across threads and through a checkpoint
// taken inside the pinch's stretch.
TEST(GuardRecovery, AnOverlapTheFinestStepConfirmsIsAPinchAndTheRunGoesOn) {
  const SceneDef s = grooveScene(45.0);
  GuardPolicy p = shortPolicy();
  p.max_factor = 8;
  const std::int64_t target = flightSteps(s, 45.0);
  auto finish = [&](GuardedStepper& g, Executor& ex) {
    while (g.steps() < target) ASSERT_TRUE(g.advance(ex, target - g.steps()).ok());
  };
  SerialExecutor serial;
  GuardedStepper g = makeStepper(s, p);
  const double ke0 = g.world().kineticEnergy();
  finish(g, serial);
  EXPECT_GE(g.pinches(), 1);
  EXPECT_GE(g.recoveries(), g.pinches() + 1);  // dt / 4, dt / 8, then the pinch
  EXPECT_GT(g.peakOverlapFraction(), s.health.max_overlap_fraction);
  EXPECT_LT(g.peakOverlapFraction(), p.pinch_overlap_fraction);
  int pinch_stretches = 0;
  for (const FineStretch& f : g.stretches()) {
    if (f.reason.rfind("pinch: ", 0) != 0) continue;
    ++pinch_stretches;
    EXPECT_NEAR(f.time_step_s, s.time_step_s / 8, 1e-12 * s.time_step_s);
  }
  EXPECT_GE(pinch_stretches, 1);
  EXPECT_FALSE(g.inFineStretch());
  EXPECT_EQ(g.world().timeStep(), s.time_step_s);
  EXPECT_EQ(g.world().overlapLimit(), s.health.max_overlap_fraction);
  for (int i = 0; i < kGrains; ++i) {
    EXPECT_FALSE(g.world().lost(i));
    EXPECT_GT(g.world().velocity(i).y(), 0.0) << "grain " << i;
  }
  EXPECT_LT(g.world().kineticEnergy(), ke0);

  ThreadPoolExecutor pool(2);
  GuardedStepper two = makeStepper(s, p);
  finish(two, pool);
  EXPECT_EQ(two.world().stateHash(), g.world().stateHash());
  EXPECT_EQ(two.pinches(), g.pinches());

  GuardedStepper first = makeStepper(s, p);
  while (first.pinches() == 0) {
    ASSERT_LT(first.steps(), target);
    ASSERT_TRUE(first.advance(serial, 1).ok());
  }
  ASSERT_TRUE(first.inFineStretch());
  EXPECT_EQ(first.world().overlapLimit(), p.pinch_overlap_fraction);
  const std::vector<std::uint8_t> bytes = first.serialize();
  Result<GuardedStepper> second = GuardedStepper::restore(s, p, bytes);
  ASSERT_TRUE(second.ok()) << second.error().message;
  EXPECT_EQ(second->world().overlapLimit(), p.pinch_overlap_fraction);
  EXPECT_EQ(second->serialize(), bytes);
  finish(*second, serial);
  EXPECT_EQ(second->world().stateHash(), g.world().stateHash());
  EXPECT_EQ(second->pinches(), g.pinches());
}

// A pinch bound below what the impact reaches at the finest step (0.45
// against about 0.5): the pinch's stretch faults again and the run stops,
// the message saying it went past the pinch bound and what may help.
TEST(GuardRecovery, BeyondThePinchBoundTheRunStops) {
  const SceneDef s = grooveScene(45.0);
  GuardPolicy p = shortPolicy();
  p.max_factor = 8;
  p.pinch_overlap_fraction = 0.45;
  GuardedStepper g = makeStepper(s, p);
  const Status st = runThroughTheFlight(g, s, 45.0);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
  EXPECT_NE(st.error().message.find("guard.pinch_overlap_fraction = 0.45"), std::string::npos)
      << st.error().message;
  EXPECT_NE(st.error().message.find("past the pinch bound"), std::string::npos)
      << st.error().message;
  EXPECT_EQ(g.pinches(), 1);
}

TEST(GuardRecovery, RecoveriesAreBoundedPerRun) {
  // guard.max_recoveries = 0: the first fault stops the run, saying why.
  const SceneDef s = grooveScene(33.0);
  GuardPolicy p = shortPolicy();
  p.max_recoveries = 0;
  GuardedStepper g = makeStepper(s, p);
  SerialExecutor ex;
  const Status st = g.advance(ex, flightSteps(s, 33.0));
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("guard.max_recoveries"), std::string::npos)
      << st.error().message;
  EXPECT_EQ(g.recoveries(), 0);
}

TEST(GuardRecovery, PinnedStateIsNeverSteppedAgain) {
  // Pinned one step before the fault (a sample taken there), the run goes
  // back to the pin, not to the older rolling snapshot.
  const SceneDef s = grooveScene(33.0);
  GuardPolicy off = shortPolicy();
  off.enabled = false;
  GuardedStepper probe = makeStepper(s, off);
  SerialExecutor ex;
  ASSERT_FALSE(probe.advance(ex, flightSteps(s, 33.0)).ok());
  const std::int64_t fault = probe.world().stepCount();  // the faulting step counts
  ASSERT_GT(fault, 1);

  GuardedStepper g = makeStepper(s);
  ASSERT_TRUE(g.advance(ex, fault - 1).ok());
  ASSERT_EQ(g.recoveries(), 0);
  g.pin();
  std::int64_t back_to = -1;
  g.onRollback = [&](std::int64_t step) {
    if (back_to < 0) back_to = step;
  };
  const std::int64_t target = flightSteps(s, 33.0);
  while (g.steps() < target) ASSERT_TRUE(g.advance(ex, target - g.steps()).ok());
  ASSERT_GE(g.recoveries(), 1);
  EXPECT_EQ(back_to, fault - 1);
}

}  // namespace
}  // namespace ustir::core
