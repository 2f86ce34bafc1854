// MixingSpec: the plain description of one mixing job on the reference
// U-tank of Liu et al., Acta Phys. Sin. 64, 114501 (2015), with the defaults
// of docs/design.md, Reference scene. The gRPC JobSpec maps onto it one to
// one (the translation lives in server/). Every length is in metres, every time in
// seconds, SI throughout; angles in degrees only where a field says _deg.
//
// Frames: the tank axis (and the shaft) runs along +z through the origin;
// gravity is -y; the half-cylinder bottom is y < 0, the flat walls run from
// y = 0 up to y = tank_height_m - tank_radius_m. The shaft turns
// counter-clockwise seen from +z (positive omega_z).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/scene.h"
#include "core/dem/types.h"

namespace ustir::core {

struct TankGeometry {
  double tank_radius_m = 0.033;  // R: half-cylinder inner radius
  double tank_height_m = 0.115;  // H: bottom (y = -R) to top
  double tank_length_m = 0.082;  // B: axial length, z in [0, B]
  bool lid = false;              // close the top with a flat lid at y = H - R
  double shaft_radius_m = 0.005;
  double shaft_z_min_m = 0.0005;
  double shaft_z_max_m = 0.0815;
  int blade_count = 8;
  double blade_reach_m = 0.030;       // axis to the blade tip's outermost point (clearance R - it)
  double blade_arc_radius_m = 0.062;  // radius of the circular arc of a blade
  double blade_width_m = 0.010;       // along z
  double blade_thickness_m = 0.0015;
  double blade_first_z_m = 0.006;  // centre of the first blade
  double blade_pitch_m = 0.010;    // centre-to-centre along z
  // Angle about the axis from blade k to blade k + 1 (deg, in [0, 360)):
  // 180 alternates them up and down (the reference), 90 makes a spiral.
  double blade_stagger_deg = 180.0;
};

enum class FillMode {
  kLayered,    // pour layer 0, settle, pour layer 1 on top (default; S ~ 0.46)
  kAllAtOnce,  // pour all, settle, label the lower half by height (S ~ 0.5)
};

struct AnalysisSpec {
  // Separation index grid, eqs. (7)-(9): nx x ny cells in XY, counted in a
  // slab of thickness cell_dz_m centred at slab_center_z_m.
  int grid_nx = 5;
  int grid_ny = 8;
  double cell_dx_m = 0.0143;
  double cell_dy_m = 0.0145;
  double cell_dz_m = 0.014;
  double grid_x_min_m = -0.03575;
  double grid_y_min_m = -0.033;
  double slab_center_z_m = 0.041;
  int samples_per_revolution = 1;  // S and Lacey this many times per revolution

  // Trajectories (Fig. 4): explicit particle ids, plus k random ones.
  std::vector<int> trajectory_particles;
  int trajectory_random_count = 0;
  double trajectory_interval_s = 0.01;

  // Velocity fields (Figs. 5-7): mean velocity per XY cell at these shaft
  // angles (degrees, in [0, 360)), recorded at every revolution.
  std::vector<double> velocity_field_angles_deg;

  // VTK snapshots at these (whole) revolutions; 0 = the settled bed.
  std::vector<int> snapshot_revolutions;
};

struct MixingSpec {
  TankGeometry tank;
  int particle_count = 5000;
  double semi_axis_long_m = 0.0035;   // prolate spheroid: 7 mm long
  double semi_axis_short_m = 0.0014;  // 2.8 mm diameter
  ShapeModel shape;
  Material particle_material;
  Material wall_material{7800.0, 0.3, 7.0e10};  // Table 1: steel
  ContactParams particle_particle{0.6, 0.43, 0.01};
  ContactParams particle_wall{0.6, 0.3, 0.01};
  double rpm = 30.0;          // shaft speed, > 0
  double revolutions = 15.0;  // how long to stir, > 0
  double time_step_s = 0.0;   // 0 = rayleigh_fraction x Rayleigh time
  double rayleigh_fraction = 0.2;
  std::uint64_t seed = 1;
  FillMode fill = FillMode::kLayered;
  // What stops a step (the fill's and the stirring's), and how a stirred
  // run recovers when one does (core/dem/guarded_stepper.h).
  HealthLimits health;
  GuardPolicy guard;
  AnalysisSpec analysis;
};

// The reference cross-section (R = 33 mm, H = 115 mm) cut to B = 22 mm with
// its first two blades (z = 6 and 16 mm, up and down), the separation grid
// halved (10 x 16 cells of 7.15 x 7.25 mm) in the 14 mm slab centred at
// z = 11 mm. About 800 grains make a bed as deep (~50 mm) as 5000 in the
// full tank: the cheap scene of the tests and of the speed-against-error
// report. Leaves every other field as it is.
void useShortTank(MixingSpec& spec);

// Checks every field; the message names the first bad one and the fix, e.g.
// "rpm must be > 0, got -3".
Status validate(const MixingSpec& spec);

}  // namespace ustir::core
