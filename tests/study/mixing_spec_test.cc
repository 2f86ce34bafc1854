// validate(MixingSpec): one test per bad field; each asserts the error is
// kInvalidArgument and its message names the field and the fix
// (docs/design.md, Errors: bad input).
#include "core/study/mixing_spec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace ustir::core {
namespace {

using ::testing::HasSubstr;

// Expects validate(spec) to fail naming `field`.
void expectRejected(const MixingSpec& spec, const std::string& field) {
  const Status s = validate(spec);
  ASSERT_FALSE(s.ok()) << "expected " << field << " to be rejected";
  EXPECT_EQ(s.error().kind, Error::Kind::kInvalidArgument);
  EXPECT_THAT(s.error().message, HasSubstr(field));
}

TEST(MixingSpecValidate, DefaultsAreValid) {
  const Status s = validate(MixingSpec{});
  EXPECT_TRUE(s.ok()) << s.error().message;
}

TEST(MixingSpecValidate, RejectsZeroOrNegativeParticleCount) {
  MixingSpec s;
  s.particle_count = 0;
  expectRejected(s, "particle_count");
  s.particle_count = -5;
  expectRejected(s, "particle_count");
}

TEST(MixingSpecValidate, RejectsNonPositiveRpm) {
  MixingSpec s;
  s.rpm = 0.0;
  expectRejected(s, "rpm");
  s.rpm = -3.0;
  expectRejected(s, "rpm");
}

TEST(MixingSpecValidate, RejectsNonPositiveRevolutions) {
  MixingSpec s;
  s.revolutions = 0.0;
  expectRejected(s, "revolutions");
}

// The grid's cell count and the run's sample count are ints in the core:
// a product past int's range (65536 x 65536 wraps to 0) must be refused,
// not wrapped.
TEST(MixingSpecValidate, RejectsGridAndSampleCountsPastTheirBounds) {
  MixingSpec s;
  s.analysis.grid_nx = 65536;
  s.analysis.grid_ny = 65536;
  expectRejected(s, "analysis.grid_nx x analysis.grid_ny");
  MixingSpec t;
  t.revolutions = 1e9;
  t.analysis.samples_per_revolution = 1000000000;
  expectRejected(t, "revolutions x analysis.samples_per_revolution");
  MixingSpec u;
  u.revolutions = 1e300;
  expectRejected(u, "revolutions x analysis.samples_per_revolution");
}

TEST(MixingSpecValidate, RejectsRestitutionOutsideUnitInterval) {
  MixingSpec s;
  s.particle_particle.restitution = 1.3;
  expectRejected(s, "particle_particle.restitution");
  s = MixingSpec{};
  s.particle_wall.restitution = 0.0;
  expectRejected(s, "particle_wall.restitution");
}

TEST(MixingSpecValidate, RejectsBadMaterials) {
  MixingSpec s;
  s.particle_material.poisson = 0.7;
  expectRejected(s, "particle_material.poisson");
  s = MixingSpec{};
  s.wall_material.shear_modulus_pa = -1.0;
  expectRejected(s, "wall_material.shear_modulus_pa");
}

TEST(MixingSpecValidate, RejectsBadSemiAxes) {
  MixingSpec s;
  s.semi_axis_short_m = 0.0;
  expectRejected(s, "semi_axis_short_m");
  s = MixingSpec{};
  s.semi_axis_long_m = 0.001;  // shorter than the 1.4 mm short semi-axis
  expectRejected(s, "semi_axis_long_m");
}

TEST(MixingSpecValidate, RejectsTimeStepBeyondStabilityLimit) {
  // Rayleigh time of the Table 1 grain (r = 1.4 mm) is ~5.5e-5 s; 1e-3 s is
  // far beyond it.
  MixingSpec s;
  s.time_step_s = 1e-3;
  expectRejected(s, "stability limit");
  s = MixingSpec{};
  s.rayleigh_fraction = 1.5;
  expectRejected(s, "rayleigh_fraction");
}

TEST(MixingSpecValidate, RejectsBedThatDoesNotFitTheTank) {
  // Tank volume below the top: B (pi R^2 / 2 + 2 R (H - R)) = 5.84e-4 m^3;
  // 20000 grains of 2.87e-8 m^3 at packing 0.6 need 9.6e-4 m^3.
  MixingSpec s;
  s.particle_count = 20000;
  expectRejected(s, "particle_count");
}

TEST(MixingSpecValidate, RejectsBladesReachingThroughTheWall) {
  MixingSpec s;
  s.tank.blade_reach_m = 0.033;  // the tip at the wall (R = 33 mm): no clearance
  expectRejected(s, "blade_reach_m");
  s.tank.blade_reach_m = 0.0329;  // 0.1 mm clearance: allowed
  EXPECT_TRUE(validate(s).ok());
}

TEST(MixingSpecValidate, RejectsShaftAsWideAsTheBlades) {
  MixingSpec s;
  s.tank.shaft_radius_m = 0.030;
  expectRejected(s, "shaft_radius_m");
}

// The pinch bound lies above the overlap limit it raises and below the
// whole minor semi-axis, or is 0 (pinches off).
TEST(MixingSpecValidate, RejectsAPinchBoundOutsideTheOverlapLimitAndOne) {
  for (double bound : {0.3, 0.4, 1.0, std::nan("")}) {
    MixingSpec s;
    s.guard.pinch_overlap_fraction = bound;
    expectRejected(s, "pinch_overlap_fraction");
  }
  for (double bound : {0.0, 0.6, 0.9}) {
    MixingSpec s;
    s.guard.pinch_overlap_fraction = bound;
    EXPECT_TRUE(validate(s).ok()) << bound;
  }
  MixingSpec s;
  s.health.max_overlap_fraction = std::nan("");
  expectRejected(s, "max_overlap_fraction");
}

TEST(MixingSpecValidate, RejectsBladesBeyondTheTankLength) {
  // Eight blades at 12 mm pitch from z = 6 mm end at 6 + 84 + 5 = 95 mm > B = 82 mm.
  MixingSpec s;
  s.tank.blade_pitch_m = 0.012;
  expectRejected(s, "blade_pitch_m");
  s = MixingSpec{};
  s.tank.blade_count = -1;
  expectRejected(s, "blade_count");
  for (double stagger : {-1.0, 360.0, std::nan("")}) {
    s = MixingSpec{};
    s.tank.blade_stagger_deg = stagger;
    expectRejected(s, "blade_stagger_deg");
  }
  s = MixingSpec{};
  s.tank.blade_stagger_deg = 90.0;
  EXPECT_TRUE(validate(s).ok());
}

TEST(MixingSpecValidate, RejectsNonPositiveGridCells) {
  MixingSpec s;
  s.analysis.grid_nx = 0;
  expectRejected(s, "analysis.grid_nx");
  s = MixingSpec{};
  s.analysis.grid_ny = -2;
  expectRejected(s, "analysis.grid_ny");
  s = MixingSpec{};
  s.analysis.cell_dx_m = 0.0;
  expectRejected(s, "analysis.cell_dx_m");
}

TEST(MixingSpecValidate, RejectsZeroSamplesPerRevolution) {
  MixingSpec s;
  s.analysis.samples_per_revolution = 0;
  expectRejected(s, "analysis.samples_per_revolution");
}

TEST(MixingSpecValidate, RejectsTrajectoryParticleOutOfRange) {
  MixingSpec s;
  s.analysis.trajectory_particles = {3, 5000};
  expectRejected(s, "analysis.trajectory_particles[1]");
  s = MixingSpec{};
  s.analysis.trajectory_random_count = -1;
  expectRejected(s, "analysis.trajectory_random_count");
}

TEST(MixingSpecValidate, RejectsVelocityFieldAngleOutOfRange) {
  MixingSpec s;
  s.analysis.velocity_field_angles_deg = {90.0, 360.0};
  expectRejected(s, "analysis.velocity_field_angles_deg[1]");
}

TEST(MixingSpecValidate, RejectsBadMultisphereCount) {
  MixingSpec s;
  s.shape = ShapeModel{ShapeKind::kMultisphere, 1};
  expectRejected(s, "multisphere");
}

}  // namespace
}  // namespace ustir::core
