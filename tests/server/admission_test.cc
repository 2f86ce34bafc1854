// admitJob: the probes that once crashed or stalled the daemon, one by one,
// then a property test over random and boundary JobSpecs.
#include "server/admission.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "server/translate.h"
#include "tests/server/spec_fuzzer.h"

namespace ustir::server {
namespace {

using test_support::SpecFuzzer;

std::optional<Refusal> admit(const v1::JobSpec& spec, const DaemonLimits& limits = {}) {
  auto mixing = toMixingSpec(spec);
  EXPECT_TRUE(mixing.ok());
  return admitJob(*mixing, limits);
}

v1::JobSpec base() {
  v1::JobSpec spec;
  spec.set_rpm(30);
  return spec;
}

// Expects a refusal of this kind naming this field (in .field and in the
// message, which must also carry a number).
void expectRefused(const v1::JobSpec& spec, Refusal::Kind kind, const std::string& field) {
  const auto r = admit(spec);
  ASSERT_TRUE(r.has_value()) << spec.ShortDebugString() << " was admitted";
  EXPECT_EQ(r->kind, kind) << r->message;
  EXPECT_EQ(r->field, field) << r->message;
  EXPECT_NE(r->message.find(field.substr(field.rfind('.') + 1)), std::string::npos) << r->message;
}

TEST(Admission, TheReferenceSceneAndTheE2eScenesAreAdmitted) {
  CostEstimate cost;
  auto mixing = toMixingSpec(base());
  ASSERT_TRUE(mixing.ok());
  const auto r = admitJob(*mixing, DaemonLimits{}, &cost);
  EXPECT_FALSE(r.has_value()) << r->message;
  EXPECT_GT(cost.steps, 1e6);
  EXPECT_LT(cost.steps, 1e7);
  EXPECT_EQ(cost.samples, 16);
  EXPECT_GT(cost.memory_bytes, 5000 * 2048.0);

  v1::JobSpec tiny = base();
  tiny.set_rpm(120);
  tiny.set_revolutions(2.5);
  tiny.set_particle_count(80);
  tiny.mutable_shape()->set_kind(v1::SHAPE_KIND_SPHERE);
  tiny.mutable_analysis()->set_samples_per_revolution(4);
  EXPECT_FALSE(admit(tiny).has_value());
}

TEST(Admission, TheBladeStaggerIsAnAngleOfOneTurn) {
  for (double stagger : {-10.0, 360.0, 1e300}) {
    v1::JobSpec spec = base();
    spec.mutable_tank()->set_blade_stagger_deg(stagger);
    expectRefused(spec, Refusal::Kind::kInvalidArgument, "tank.blade_stagger_deg");
  }
}

TEST(Admission, GridCellsAreCountedIn64Bits) {
  for (const auto& [nx, ny] : std::vector<std::pair<int, int>>{
           {65536, 65536}, {46341, 46341}, {100000, 100000}, {1000, 1001}}) {
    v1::JobSpec spec = base();
    spec.mutable_analysis()->set_grid_nx(nx);
    spec.mutable_analysis()->set_grid_ny(ny);
    expectRefused(spec, Refusal::Kind::kResourceExhausted, "analysis.grid_nx");
  }
  v1::JobSpec wide = base();
  wide.mutable_analysis()->set_grid_nx(2147483647);
  wide.mutable_analysis()->set_grid_ny(1);
  expectRefused(wide, Refusal::Kind::kInvalidArgument, "analysis.grid_nx");
}

TEST(Admission, ParticlesAreBoundedByTheDaemonAndTheTank) {
  v1::JobSpec many = base();
  many.set_particle_count(1'000'000'000);
  many.mutable_tank()->set_tank_radius_m(100);
  expectRefused(many, Refusal::Kind::kInvalidArgument, "particle_count");
  v1::JobSpec over = base();
  over.set_particle_count(500'000);
  expectRefused(over, Refusal::Kind::kResourceExhausted, "particle_count");
  v1::JobSpec big_tank = base();
  big_tank.mutable_tank()->set_tank_radius_m(100);
  expectRefused(big_tank, Refusal::Kind::kInvalidArgument, "tank.tank_radius_m");
  v1::JobSpec crowded = base();
  crowded.set_particle_count(150'000);  // under the cap, over what the tank holds
  const auto r = admit(crowded);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->field, "particle_count") << r->message;
}

TEST(Admission, TrajectoryPointsAndIntervalAreBounded) {
  v1::JobSpec spec = base();
  spec.mutable_analysis()->set_trajectory_random_count(300);
  spec.mutable_analysis()->set_trajectory_interval_s(1e-12);
  expectRefused(spec, Refusal::Kind::kInvalidArgument, "analysis.trajectory_interval_s");
  spec.mutable_analysis()->set_trajectory_interval_s(1e-4);  // above the step, many points
  expectRefused(spec, Refusal::Kind::kResourceExhausted, "analysis.trajectory_interval_s");
  spec.mutable_analysis()->set_trajectory_interval_s(0.01);
  EXPECT_FALSE(admit(spec).has_value());
}

TEST(Admission, RunsThatWouldHoldTheWorkerForEverAreRefused) {
  v1::JobSpec revs = base();
  revs.set_revolutions(1e9);
  expectRefused(revs, Refusal::Kind::kInvalidArgument, "revolutions");
  v1::JobSpec long_run = base();
  long_run.set_revolutions(50000);
  expectRefused(long_run, Refusal::Kind::kResourceExhausted, "revolutions");
  v1::JobSpec dt = base();
  dt.set_time_step_s(1e-300);
  expectRefused(dt, Refusal::Kind::kInvalidArgument, "time_step_s");
  v1::JobSpec rayleigh = base();
  rayleigh.set_rayleigh_fraction(1e-300);
  expectRefused(rayleigh, Refusal::Kind::kInvalidArgument, "rayleigh_fraction");
  v1::JobSpec stiff = base();
  stiff.mutable_particle_material()->set_shear_modulus_pa(1e300);
  expectRefused(stiff, Refusal::Kind::kInvalidArgument, "particle_material.shear_modulus_pa");
  v1::JobSpec stiff_in_range = base();
  stiff_in_range.mutable_particle_material()->set_shear_modulus_pa(1e12);
  stiff_in_range.set_revolutions(100);
  const auto r = admit(stiff_in_range);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->kind, Refusal::Kind::kResourceExhausted) << r->message;
  EXPECT_NE(r->message.find("--max-steps"), std::string::npos) << r->message;
}

TEST(Admission, SampleCountsCannotOverflow) {
  v1::JobSpec a = base();
  a.set_revolutions(1e300);
  expectRefused(a, Refusal::Kind::kInvalidArgument, "revolutions");
  v1::JobSpec b = base();
  b.mutable_analysis()->set_samples_per_revolution(2147483647);
  expectRefused(b, Refusal::Kind::kInvalidArgument, "analysis.samples_per_revolution");
  v1::JobSpec c = base();
  c.set_revolutions(1e9);
  c.mutable_analysis()->set_samples_per_revolution(1000000000);
  expectRefused(c, Refusal::Kind::kInvalidArgument, "revolutions");
  v1::JobSpec d = base();
  d.set_revolutions(10000);
  d.mutable_analysis()->set_samples_per_revolution(100);
  expectRefused(d, Refusal::Kind::kResourceExhausted, "analysis.samples_per_revolution");
}

TEST(Admission, TheShaftMustTurnAndNotFasterThanTheHealthLimitAllows) {
  for (double rpm : {1e300, 1e-300, 0.01, 5000.0}) {
    v1::JobSpec spec = base();
    spec.set_rpm(rpm);
    expectRefused(spec, Refusal::Kind::kInvalidArgument, "rpm");
  }
  v1::JobSpec fast = base();
  fast.set_rpm(3000);  // tip 9.4 m/s: still under a fifth of 50 m/s
  EXPECT_FALSE(admit(fast).has_value());
}

// --- property test ----------------------------------------------------------

constexpr int kPropertyCases = 120'000;

TEST(AdmissionProperty, RandomAndBoundarySpecsNeverCrashAndAreBoundedOrRefusedNamingAField) {
  // The defaults, and limits tight enough that the cost checks refuse often.
  DaemonLimits tight;
  tight.max_particles = 2000;
  tight.max_steps = 2'000'000;
  tight.max_grain_steps = 2e9;
  tight.max_samples = 200;
  tight.max_trajectory_points = 10'000;
  tight.max_grid_cells = 400;
  tight.max_velocity_cells = 10'000;
  tight.max_memory_bytes = 20'000'000;
  const DaemonLimits limits_of[] = {DaemonLimits{}, tight};

  SpecFuzzer fuzz(20261219);
  int admitted = 0, refused_invalid = 0, refused_exhausted = 0;
  for (int i = 0; i < kPropertyCases; ++i) {
    const v1::JobSpec spec = fuzz.next();
    const DaemonLimits& limits = limits_of[i % 2];
    auto mixing = toMixingSpec(spec);
    if (!mixing.ok()) continue;  // only an unknown enum value; the fuzzer makes none
    CostEstimate cost;
    std::optional<Refusal> r;
    ASSERT_NO_THROW(r = admitJob(*mixing, limits, &cost)) << spec.ShortDebugString();
    if (!r) {
      ++admitted;
      // Printed only on a failure: protobuf's printer overflows (and traps)
      // on DBL_MAX.
      const auto what = [&] { return spec.ShortDebugString(); };
      ASSERT_LE(mixing->particle_count, limits.max_particles) << what();
      ASSERT_TRUE(std::isfinite(cost.steps) && cost.steps > 0) << what();
      ASSERT_LE(cost.steps, static_cast<double>(limits.max_steps)) << what();
      ASSERT_LE(cost.grain_steps, limits.max_grain_steps) << what();
      ASSERT_LE(cost.samples, limits.max_samples) << what();
      ASSERT_GE(cost.samples, 1) << what();
      ASSERT_LE(cost.trajectory_points, limits.max_trajectory_points) << what();
      ASSERT_LE(cost.velocity_cells, limits.max_velocity_cells) << what();
      ASSERT_LE(cost.memory_bytes, static_cast<double>(limits.max_memory_bytes)) << what();
      ASSERT_LE(std::int64_t{mixing->analysis.grid_nx} * mixing->analysis.grid_ny,
                limits.max_grid_cells)
          << what();
      ASSERT_GE(cost.time_step_s, 0.01 * cost.rayleigh_time_s * (1 - 1e-12)) << what();
      ASSERT_TRUE(core::validate(*mixing).ok()) << what();
    } else {
      (r->kind == Refusal::Kind::kInvalidArgument ? refused_invalid : refused_exhausted)++;
      ASSERT_FALSE(r->field.empty()) << r->message;
      ASSERT_NE(r->field, "spec") << "a refusal that names no field: " << r->message;
      const std::string leaf = r->field.substr(r->field.rfind('.') + 1);
      ASSERT_NE(r->message.find(leaf), std::string::npos)
          << "field " << r->field << " not in: " << r->message;
    }
  }
  // The property says something only if every outcome happens often.
  EXPECT_GT(admitted, kPropertyCases / 100);
  EXPECT_GT(refused_invalid, kPropertyCases / 10);
  EXPECT_GT(refused_exhausted, kPropertyCases / 100);
  std::printf("admission property: %d specs, %d admitted, %d invalid, %d over a limit\n",
              kPropertyCases, admitted, refused_invalid, refused_exhausted);
}

}  // namespace
}  // namespace ustir::server
