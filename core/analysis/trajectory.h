// Single-particle trajectories, Liu et al., Acta Phys. Sin. 64, 114501
// (2015), section 3.1, Fig. 4: the XY path of chosen particles while the
// shaft turns. A recording is a list of (t, x, y, z) samples per particle;
// the engine appends one sample per recorded step.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "core/common/result.h"

namespace ustir::core::analysis {

struct TrajectorySample {
  double t_s = 0.0;                        // simulated time since stirring began [s]
  double x_m = 0.0, y_m = 0.0, z_m = 0.0;  // particle centre [m]
};

struct Trajectory {
  int particle = 0;  // index of the particle in the engine's arrays
  std::vector<TrajectorySample> samples;
};

// The XY projection of a trajectory, as plain arrays for plotting [m].
struct XyPath {
  std::vector<double> x_m, y_m;
};

// One empty trajectory per tracked particle.
std::vector<Trajectory> makeTrajectories(std::span<const int> particles);

// Appends the current position of each tracked particle. Errors when a
// tracked index lies outside positions_m (the message names it).
Status recordTrajectories(std::vector<Trajectory>& trajectories, double t_s,
                          std::span<const Eigen::Vector3d> positions_m);

XyPath xyPath(const Trajectory& trajectory);

// Length of the path in 3D, sum |x_{j+1} - x_j| [m].
double pathLength(const Trajectory& trajectory);

}  // namespace ustir::core::analysis
