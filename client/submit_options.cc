#include "client/submit_options.h"

#include <ostream>
#include <utility>

#include "client/client.h"

namespace ustir::client {

namespace {

constexpr const char* kTankGroup = "Tank and grid (lengths in mm)";

}  // namespace

SubmitOptions::SubmitOptions(CLI::App& submit, SubmitMode mode) {
  using v1::JobSpec;
  if (mode == SubmitMode::kJob)
    submit.add_option("--rpm", rpm_, "shaft speed [rev/min], > 0")->required();
  o_revs_ = submit.add_option("--revs", revs_, "revolutions to stir [rev]")->default_val(15);
  o_particles_ =
      submit.add_option("--particles", particles_, "number of grains")->default_val(5000);
  o_shape_ = submit
                 .add_option("--shape", shape_,
                             "grain shape: sphere | ellipsoid | multisphere[:N] (N spheres per "
                             "grain; without :N, " +
                                 std::to_string(kMultisphereDefaultSpheres) + ")")
                 ->default_str("ellipsoid");
  o_dt_ = submit
              .add_option("--time-step", time_step_,
                          "time step [s]; 0 = --rayleigh-fraction x the Rayleigh time")
              ->default_val(0);
  o_rayleigh_ = submit
                    .add_option("--rayleigh-fraction", rayleigh_,
                                "time step as a fraction of the Rayleigh time, when --time-step "
                                "is 0")
                    ->default_val(0.2);
  o_seed_ = submit.add_option("--seed", seed_, "random seed")->default_val(1);
  o_fill_ = submit.add_option("--fill", fill_, "layered | all-at-once")->default_str("layered");
  o_lid_ = submit.add_flag("--lid", lid_,
                           "close the open top of the tank with a lid (without it: open)");
  o_spr_ = submit
               .add_option("--samples-per-rev", samples_per_rev_,
                           "separation-index samples per revolution")
               ->default_val(1);
  // Tank geometry and the separation-index grid (eqs. 7-9), in mm on the
  // command line; defaults are the reference tank of Liu et al. (2015).
  auto addMm = [&](const std::string& name, const std::string& help, double default_mm,
                   std::function<void(JobSpec&, double)> set_m) {
    MillimetreOption& o = lengths_.emplace_back();
    o.set_m = std::move(set_m);
    o.option = submit.add_option(name, o.mm, help)->default_val(default_mm)->group(kTankGroup);
  };
  addMm("--tank-length-mm", "tank length B along the axis, z in [0, B] [mm]", 82,
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_length_m(m); });
  addMm("--tank-radius-mm", "radius R of the half-cylinder bottom [mm]", 33,
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_radius_m(m); });
  addMm("--tank-height-mm", "tank height H, bottom to top [mm]", 115,
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_height_m(m); });
  addMm("--shaft-z-min-mm", "start of the shaft along the axis [mm]", 0.5,
        [](JobSpec& s, double m) { s.mutable_tank()->set_shaft_z_min_m(m); });
  addMm("--shaft-z-max-mm", "end of the shaft along the axis [mm]; must be <= the tank length",
        81.5, [](JobSpec& s, double m) { s.mutable_tank()->set_shaft_z_max_m(m); });
  addMm("--shaft-radius-mm", "radius of the shaft [mm]", 5,
        [](JobSpec& s, double m) { s.mutable_tank()->set_shaft_radius_m(m); });
  o_blades_ =
      submit.add_option("--blades", blades_, "number of blades")->default_val(8)->group(kTankGroup);
  addMm("--blade-reach-mm",
        "axis to the blade tip's outermost point [mm]; the tip clearance is the tank radius "
        "less this",
        30, [](JobSpec& s, double m) { s.mutable_tank()->set_blade_reach_m(m); });
  addMm("--blade-arc-radius-mm", "radius of the circular arc each blade is bent to [mm]", 62,
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_arc_radius_m(m); });
  addMm("--blade-width-mm", "width of a blade along the axis [mm]", 10,
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_width_m(m); });
  addMm("--blade-thickness-mm", "thickness of a blade [mm]", 1.5,
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_thickness_m(m); });
  o_stagger_ = submit
                   .add_option("--blade-stagger-deg", stagger_deg_,
                               "angle about the axis from one blade to the next [deg], in [0, "
                               "360): 180 alternates them up and down")
                   ->default_val(180)
                   ->group(kTankGroup);
  addMm("--blade-first-z-mm", "centre of the first blade along the axis [mm]", 6,
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_first_z_m(m); });
  addMm("--blade-pitch-mm", "blade centre-to-centre spacing along the axis [mm]", 10,
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_pitch_m(m); });
  addMm("--slab-z-mm", "centre of the counting slab along the axis [mm]", 41,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_slab_center_z_m(m); });
  addMm("--slab-thickness-mm", "thickness of the counting slab along the axis [mm]", 14,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dz_m(m); });
  o_grid_nx_ = submit.add_option("--grid-nx", grid_nx_, "grid cells across x")
                   ->default_val(5)
                   ->group(kTankGroup);
  o_grid_ny_ = submit.add_option("--grid-ny", grid_ny_, "grid cells up y")
                   ->default_val(8)
                   ->group(kTankGroup);
  addMm("--cell-dx-mm", "grid cell width along x [mm]", 14.3,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dx_m(m); });
  addMm("--cell-dy-mm", "grid cell height along y [mm]", 14.5,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dy_m(m); });
  addMm("--grid-x-min-mm", "x of the grid's left edge [mm]", -35.75,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_grid_x_min_m(m); });
  addMm("--grid-y-min-mm", "y of the grid's bottom edge [mm]", -33,
        [](JobSpec& s, double m) { s.mutable_analysis()->set_grid_y_min_m(m); });
  submit.footer(
      "Not settable from here (the reference values of Liu et al. 2015, Table 1, apply): grain\n"
      "semi-axes, materials and contact parameters. Submit a JobSpec through the gRPC API to\n"
      "change them.");
  submit.add_option("--snapshot-revs", snapshot_revs_,
                    "keep VTK snapshots at these whole revolutions (0 = settled bed; none unless "
                    "given)");
  submit.add_option("--trajectory-particles", trajectory_particles_,
                    "record the XY trajectories of these particle ids (none unless given)");
  o_traj_random_ = submit
                       .add_option("--trajectory-random", trajectory_random_,
                                   "also record this many random particles")
                       ->default_val(0);
  o_interval_ =
      submit.add_option("--trajectory-interval", interval_, "trajectory sampling interval [s]")
          ->default_val(0.01);
  submit.add_option("--velocity-angles", velocity_angles_,
                    "record velocity fields at these shaft angles [deg] (none unless given)");
  if (mode == SubmitMode::kJob)
    submit.add_flag("--follow", follow_, "then watch the job until it ends");
}

std::optional<v1::JobSpec> SubmitOptions::jobSpec(std::ostream& err) const {
  v1::JobSpec spec;
  if (!(rpm_ > 0)) {
    err << "ustir-client: --rpm must be > 0, got " << rpm_ << "\n";
    return std::nullopt;
  }
  spec.set_rpm(rpm_);
  if (o_revs_->count()) spec.set_revolutions(revs_);
  if (o_particles_->count()) spec.set_particle_count(particles_);
  if (o_shape_->count()) {
    const auto parsed = parseShape(shape_);
    if (!parsed) {
      err << "ustir-client: --shape: expected sphere, ellipsoid or multisphere[:N], got '" << shape_
          << "'\n";
      return std::nullopt;
    }
    *spec.mutable_shape() = *parsed;
  }
  if (o_dt_->count()) spec.set_time_step_s(time_step_);
  if (o_rayleigh_->count()) spec.set_rayleigh_fraction(rayleigh_);
  if (o_seed_->count()) spec.set_seed(seed_);
  if (o_fill_->count()) {
    if (fill_ == "layered") {
      spec.set_fill(v1::FILL_MODE_LAYERED);
    } else if (fill_ == "all-at-once") {
      spec.set_fill(v1::FILL_MODE_ALL_AT_ONCE);
    } else {
      err << "ustir-client: --fill: expected layered or all-at-once, got '" << fill_ << "'\n";
      return std::nullopt;
    }
  }
  if (o_lid_->count()) spec.mutable_tank()->set_lid(lid_);
  auto* analysis = spec.mutable_analysis();
  if (o_spr_->count()) analysis->set_samples_per_revolution(samples_per_rev_);
  if (o_blades_->count()) spec.mutable_tank()->set_blade_count(blades_);
  if (o_stagger_->count()) spec.mutable_tank()->set_blade_stagger_deg(stagger_deg_);
  if (o_grid_nx_->count()) analysis->set_grid_nx(grid_nx_);
  if (o_grid_ny_->count()) analysis->set_grid_ny(grid_ny_);
  for (const MillimetreOption& o : lengths_) {
    if (o.option->count()) o.set_m(spec, o.mm * 1e-3);
  }
  for (int r : snapshot_revs_) analysis->add_snapshot_revolutions(r);
  for (int p : trajectory_particles_) analysis->add_trajectory_particles(p);
  if (o_traj_random_->count()) analysis->set_trajectory_random_count(trajectory_random_);
  if (o_interval_->count()) analysis->set_trajectory_interval_s(interval_);
  for (double a : velocity_angles_) analysis->add_velocity_field_angles_deg(a);
  return spec;
}

}  // namespace ustir::client
