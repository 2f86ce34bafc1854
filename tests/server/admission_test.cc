// admitJob: the probes that once crashed or stalled the daemon, one by one,
// then a property test over random and boundary JobSpecs.
#include "server/admission.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "server/translate.h"

namespace ustir::server {
namespace {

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

class SpecFuzzer {
 public:
  explicit SpecFuzzer(std::uint64_t seed) : rng_(seed) {}

  v1::JobSpec next() {
    v1::JobSpec s;
    s.set_rpm(pickDouble(30));
    // Each optional field is left unset most of the time, so that a fair
    // share of specs is admitted and the cost checks are exercised.
    if (chance(0.3)) s.set_revolutions(pickDouble(15));
    if (chance(0.3)) s.set_particle_count(pickInt(5000));
    if (chance(0.1)) s.set_semi_axis_long_m(pickDouble(0.0035));
    if (chance(0.1)) s.set_semi_axis_short_m(pickDouble(0.0014));
    if (chance(0.2)) s.mutable_shape()->set_kind(static_cast<v1::ShapeKind>(pickInt(2) % 4));
    if (chance(0.1)) s.mutable_shape()->set_spheres(pickInt(5));
    if (chance(0.1)) s.set_time_step_s(pickDouble(1e-5));
    if (chance(0.1)) s.set_rayleigh_fraction(pickDouble(0.2));
    if (chance(0.1)) s.set_seed(rng_());
    if (chance(0.1)) s.set_fill(static_cast<v1::FillMode>(pickInt(1) % 3));
    for (auto* m : {s.mutable_particle_material(), s.mutable_wall_material()}) {
      if (chance(0.05)) m->set_density_kg_m3(pickDouble(1538));
      if (chance(0.05)) m->set_poisson(pickDouble(0.3));
      if (chance(0.05)) m->set_shear_modulus_pa(pickDouble(1.1e7));
    }
    for (auto* c : {s.mutable_particle_particle(), s.mutable_particle_wall()}) {
      if (chance(0.05)) c->set_restitution(pickDouble(0.6));
      if (chance(0.05)) c->set_static_friction(pickDouble(0.4));
      if (chance(0.05)) c->set_rolling_friction(pickDouble(0.01));
    }
    auto* t = s.mutable_tank();
    if (chance(0.05)) t->set_tank_radius_m(pickDouble(0.033));
    if (chance(0.05)) t->set_tank_height_m(pickDouble(0.115));
    if (chance(0.05)) t->set_tank_length_m(pickDouble(0.082));
    if (chance(0.05)) t->set_lid(chance(0.5));
    if (chance(0.05)) t->set_shaft_radius_m(pickDouble(0.005));
    if (chance(0.05)) t->set_shaft_z_min_m(pickDouble(0.0005));
    if (chance(0.05)) t->set_shaft_z_max_m(pickDouble(0.0815));
    if (chance(0.05)) t->set_blade_count(pickInt(8));
    if (chance(0.05)) t->set_blade_reach_m(pickDouble(0.03));
    if (chance(0.05)) t->set_blade_arc_radius_m(pickDouble(0.062));
    if (chance(0.05)) t->set_blade_width_m(pickDouble(0.01));
    if (chance(0.05)) t->set_blade_thickness_m(pickDouble(0.0015));
    if (chance(0.05)) t->set_blade_first_z_m(pickDouble(0.006));
    if (chance(0.05)) t->set_blade_pitch_m(pickDouble(0.01));
    auto* a = s.mutable_analysis();
    if (chance(0.1)) a->set_grid_nx(pickInt(5));
    if (chance(0.1)) a->set_grid_ny(pickInt(8));
    if (chance(0.05)) a->set_cell_dx_m(pickDouble(0.0143));
    if (chance(0.05)) a->set_cell_dy_m(pickDouble(0.0145));
    if (chance(0.05)) a->set_cell_dz_m(pickDouble(0.014));
    if (chance(0.05)) a->set_grid_x_min_m(pickDouble(-0.03575));
    if (chance(0.05)) a->set_grid_y_min_m(pickDouble(-0.033));
    if (chance(0.05)) a->set_slab_center_z_m(pickDouble(0.041));
    if (chance(0.2)) a->set_samples_per_revolution(pickInt(4));
    if (chance(0.1)) {
      const int n = static_cast<int>(rng_() % 5);
      for (int i = 0; i < n; ++i) a->add_trajectory_particles(pickInt(10));
    }
    if (chance(0.15)) a->set_trajectory_random_count(pickInt(20));
    if (chance(0.15)) a->set_trajectory_interval_s(pickDouble(0.01));
    if (chance(0.1)) {
      const int n = static_cast<int>(rng_() % 6);
      for (int i = 0; i < n; ++i) a->add_velocity_field_angles_deg(pickDouble(90));
    }
    if (chance(0.1)) {
      const int n = static_cast<int>(rng_() % 6);
      for (int i = 0; i < n; ++i) a->add_snapshot_revolutions(pickInt(2));
    }
    return s;
  }

 private:
  bool chance(double p) { return std::uniform_real_distribution<double>(0, 1)(rng_) < p; }

  // The typical value scaled by 10^[-3, 3], or a boundary.
  double pickDouble(double typical) {
    static constexpr double kBoundaries[] = {0.0,
                                             -0.0,
                                             -1.0,
                                             1.0,
                                             1e-300,
                                             -1e-300,
                                             1e300,
                                             -1e300,
                                             std::numeric_limits<double>::denorm_min(),
                                             std::numeric_limits<double>::max(),
                                             std::numeric_limits<double>::lowest(),
                                             std::numeric_limits<double>::infinity(),
                                             -std::numeric_limits<double>::infinity(),
                                             std::numeric_limits<double>::quiet_NaN(),
                                             2147483647.0,
                                             4294967296.0};
    if (chance(0.25)) return kBoundaries[rng_() % std::size(kBoundaries)];
    const double scale = std::pow(10.0, std::uniform_real_distribution<double>(-3, 3)(rng_));
    return (chance(0.05) ? -1 : 1) * typical * (chance(0.5) ? 1.0 : scale);
  }

  int pickInt(int typical) {
    static constexpr int kBoundaries[] = {
        0, -1, 1, 2, 32, 33, 46341, 65536, 2147483647, -2147483647 - 1, 10000, 100000, 1000000};
    if (chance(0.25)) return kBoundaries[rng_() % std::size(kBoundaries)];
    const double scale = std::pow(10.0, std::uniform_real_distribution<double>(-1, 3)(rng_));
    return static_cast<int>(std::lround(typical * (chance(0.5) ? 1.0 : scale)));
  }

  std::mt19937_64 rng_;
};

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
