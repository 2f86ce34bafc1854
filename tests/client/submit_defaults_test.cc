// client/submit_options.cc prints a default beside each submit option, but
// leaves unset options out of the JobSpec so that ustird applies the
// MixingSpec default: the printed value must be that default, or --help
// lies. Every option is accounted for here, so a new option with a default
// cannot go unchecked.
#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <map>
#include <set>
#include <string>

#include "client/submit_options.h"
#include "core/study/mixing_spec.h"

namespace ustir::client {
namespace {

struct Fixture {
  CLI::App app;
  CLI::App* submit = app.add_subcommand("submit");
  SubmitOptions options{*submit};
};

// The numeric defaults, in the option's unit (mm on the command line for
// the lengths that are metres in the spec).
std::map<std::string, double> numericDefaults() {
  const core::MixingSpec d;
  const core::TankGeometry& t = d.tank;
  const core::AnalysisSpec& a = d.analysis;
  constexpr double kMm = 1e3;
  return {
      {"--revs", d.revolutions},
      {"--particles", static_cast<double>(d.particle_count)},
      {"--time-step", d.time_step_s},
      {"--rayleigh-fraction", d.rayleigh_fraction},
      {"--seed", static_cast<double>(d.seed)},
      {"--samples-per-rev", static_cast<double>(a.samples_per_revolution)},
      {"--tank-length-mm", t.tank_length_m * kMm},
      {"--tank-radius-mm", t.tank_radius_m * kMm},
      {"--tank-height-mm", t.tank_height_m * kMm},
      {"--shaft-z-min-mm", t.shaft_z_min_m * kMm},
      {"--shaft-z-max-mm", t.shaft_z_max_m * kMm},
      {"--shaft-radius-mm", t.shaft_radius_m * kMm},
      {"--blades", static_cast<double>(t.blade_count)},
      {"--blade-reach-mm", t.blade_reach_m * kMm},
      {"--blade-arc-radius-mm", t.blade_arc_radius_m * kMm},
      {"--blade-width-mm", t.blade_width_m * kMm},
      {"--blade-thickness-mm", t.blade_thickness_m * kMm},
      {"--blade-stagger-deg", t.blade_stagger_deg},
      {"--blade-first-z-mm", t.blade_first_z_m * kMm},
      {"--blade-pitch-mm", t.blade_pitch_m * kMm},
      {"--slab-z-mm", a.slab_center_z_m * kMm},
      {"--slab-thickness-mm", a.cell_dz_m * kMm},
      {"--grid-nx", static_cast<double>(a.grid_nx)},
      {"--grid-ny", static_cast<double>(a.grid_ny)},
      {"--cell-dx-mm", a.cell_dx_m * kMm},
      {"--cell-dy-mm", a.cell_dy_m * kMm},
      {"--grid-x-min-mm", a.grid_x_min_m * kMm},
      {"--grid-y-min-mm", a.grid_y_min_m * kMm},
      {"--trajectory-random", static_cast<double>(a.trajectory_random_count)},
      {"--trajectory-interval", a.trajectory_interval_s},
  };
}

// Options that print no default: the required one, the flags (which can
// only turn something on) and the lists (which can only add to an empty one).
const std::set<std::string> kNoPrintedDefault = {
    "--help",           "--rpm", "--lid", "--follow", "--snapshot-revs", "--trajectory-particles",
    "--velocity-angles"};

TEST(SubmitDefaults, EveryPrintedNumberIsTheMixingSpecDefault) {
  Fixture f;
  const auto expected = numericDefaults();
  int checked = 0;
  for (const CLI::Option* opt : f.submit->get_options()) {
    const std::string name = opt->get_name();
    const auto it = expected.find(name);
    if (it == expected.end()) continue;
    ++checked;
    const std::string shown = opt->get_default_str();
    ASSERT_FALSE(shown.empty()) << name << " prints no default";
    double value = 0;
    ASSERT_NO_THROW(value = std::stod(shown)) << name << "=" << shown;
    // The mm values go through one multiplication by 1e3: a few ulps.
    EXPECT_NEAR(value, it->second, 1e-12 * std::max(1.0, std::abs(it->second)))
        << name << " prints " << shown << ", MixingSpec{} has " << it->second;
  }
  EXPECT_EQ(checked, static_cast<int>(expected.size())) << "an expected option is missing";
}

TEST(SubmitDefaults, PrintedShapeAndFillAreTheMixingSpecDefaults) {
  Fixture f;
  const core::MixingSpec d;
  const auto shape = core::parseShapeModel(f.submit->get_option("--shape")->get_default_str());
  ASSERT_TRUE(shape.ok()) << shape.error().message;
  EXPECT_EQ(shape->kind, d.shape.kind);
  // "--shape multisphere" leaves the sphere count to the server, and the
  // help says how many that is.
  EXPECT_EQ(kMultisphereDefaultSpheres, d.shape.spheres);
  const std::map<std::string, core::FillMode> fills = {{"layered", core::FillMode::kLayered},
                                                       {"all-at-once", core::FillMode::kAllAtOnce}};
  const auto fill = fills.find(f.submit->get_option("--fill")->get_default_str());
  ASSERT_NE(fill, fills.end());
  EXPECT_EQ(fill->second, d.fill);
}

TEST(SubmitDefaults, OptionsWithoutAPrintedDefaultRelyOnAnEmptyOrOffDefault) {
  Fixture f;
  const core::MixingSpec d;
  EXPECT_FALSE(d.tank.lid) << "--lid can only close the top";
  EXPECT_TRUE(d.analysis.snapshot_revolutions.empty());
  EXPECT_TRUE(d.analysis.trajectory_particles.empty());
  EXPECT_TRUE(d.analysis.velocity_field_angles_deg.empty());
  const auto numeric = numericDefaults();
  for (const CLI::Option* opt : f.submit->get_options()) {
    const std::string name = opt->get_name();
    if (name == "--shape" || name == "--fill" || numeric.count(name)) continue;
    EXPECT_TRUE(kNoPrintedDefault.count(name)) << name << " is not checked against MixingSpec{}";
    EXPECT_EQ(opt->get_default_str(), "") << name;
  }
}

TEST(SubmitDefaults, UnsetOptionsStayOutOfTheJobSpec) {
  Fixture f;
  ASSERT_NO_THROW(f.app.parse("submit --rpm 30", false));
  const auto spec = f.options.jobSpec(std::cerr);
  ASSERT_TRUE(spec.has_value());
  EXPECT_EQ(spec->rpm(), 30);
  EXPECT_FALSE(spec->has_revolutions());
  EXPECT_FALSE(spec->has_particle_count());
  EXPECT_FALSE(spec->has_shape());
  EXPECT_FALSE(spec->has_tank());
  EXPECT_FALSE(spec->analysis().has_grid_nx());
}

}  // namespace
}  // namespace ustir::client
