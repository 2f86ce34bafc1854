// Legacy VTK writer (ASCII, DATASET POLYDATA) of a particle snapshot, for
// ParaView: File > Open, then a Glyph filter (e.g. "Sphere" scaled, or an
// ellipsoid via the orientation quaternion) or plain points.
//
// File layout (VTK "File Formats" 4.2, legacy format):
//   POINTS n double       particle centres [m], world frame
//   VERTICES n 2n         one vertex cell per particle, so points render
//   POINT_DATA n
//   SCALARS orientation double 4   body-to-world unit quaternion, order w x y z
//   VECTORS velocity double        centre velocity [m/s], world frame
//   SCALARS layer int 1            0 grey (below), 1 blue (above)
//   SCALARS id int 1               particle id (index in the engine's arrays)
// World frame (docs/design.md, Frames and units): tank axis along +z through the origin, gravity
// -y, half-cylinder bottom at y < 0; SI units throughout. The body frame
// has the spheroid's long axis along body x.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ostream>
#include <span>
#include <string>

#include "core/common/result.h"

namespace ustir::core::analysis {

struct ParticleSnapshotView {
  std::span<const Eigen::Vector3d> positions_m;
  std::span<const Eigen::Quaterniond> orientations;  // body to world
  std::span<const Eigen::Vector3d> velocities_m_s;
  std::span<const int> layers;
  std::span<const int> ids;  // empty: ids are 0, 1, 2, ...
  double time_s = 0.0;       // written into the title line
};

// Writes the snapshot; errors on mismatched sizes. Non-finite values are
// written as they are ("nan", "inf"), which ParaView reads.
Status writeVtk(std::ostream& out, const ParticleSnapshotView& snapshot);

// The same, as a string.
Result<std::string> vtkString(const ParticleSnapshotView& snapshot);

}  // namespace ustir::core::analysis
