// SpecFuzzer: random JobSpecs with boundary values (NaN, infinities,
// 1e+-300, INT_MIN / INT_MAX, 46341, 65536, ...), shared by the admission
// property test (tests/server/admission_test.cc) and its live sample against
// a real ustird (tests/server/e2e_property_test.cc). A seed gives the same
// sequence everywhere.
#pragma once

#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <random>

#include "ustir/v1/jobs.pb.h"

namespace ustir::test_support {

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
    if (chance(0.05)) t->set_blade_stagger_deg(pickDouble(180.0));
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

}  // namespace ustir::test_support
