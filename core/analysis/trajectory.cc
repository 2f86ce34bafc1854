#include "core/analysis/trajectory.h"

#include <cmath>
#include <string>

namespace ustir::core::analysis {

std::vector<Trajectory> makeTrajectories(std::span<const int> particles) {
  std::vector<Trajectory> out;
  out.reserve(particles.size());
  for (int p : particles) out.push_back(Trajectory{p, {}});
  return out;
}

Status recordTrajectories(std::vector<Trajectory>& trajectories, double t_s,
                          std::span<const Eigen::Vector3d> positions_m) {
  for (const Trajectory& tr : trajectories) {
    if (tr.particle < 0 || static_cast<std::size_t>(tr.particle) >= positions_m.size()) {
      return invalidArgument("tracked particle " + std::to_string(tr.particle) +
                             " is outside the " + std::to_string(positions_m.size()) +
                             " particles");
    }
  }
  for (Trajectory& tr : trajectories) {
    const Eigen::Vector3d& x = positions_m[static_cast<std::size_t>(tr.particle)];
    tr.samples.push_back(TrajectorySample{t_s, x.x(), x.y(), x.z()});
  }
  return okStatus();
}

XyPath xyPath(const Trajectory& trajectory) {
  XyPath path;
  path.x_m.reserve(trajectory.samples.size());
  path.y_m.reserve(trajectory.samples.size());
  for (const TrajectorySample& s : trajectory.samples) {
    path.x_m.push_back(s.x_m);
    path.y_m.push_back(s.y_m);
  }
  return path;
}

double pathLength(const Trajectory& trajectory) {
  double length = 0.0;
  for (std::size_t j = 1; j < trajectory.samples.size(); ++j) {
    const TrajectorySample& p = trajectory.samples[j - 1];
    const TrajectorySample& q = trajectory.samples[j];
    length += std::hypot(q.x_m - p.x_m, q.y_m - p.y_m, q.z_m - p.z_m);
  }
  return length;
}

}  // namespace ustir::core::analysis
