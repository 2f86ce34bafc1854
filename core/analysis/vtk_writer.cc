#include "core/analysis/vtk_writer.h"

#include <ios>
#include <limits>
#include <sstream>

namespace ustir::core::analysis {

Status writeVtk(std::ostream& out, const ParticleSnapshotView& s) {
  const std::size_t n = s.positions_m.size();
  if (s.orientations.size() != n || s.velocities_m_s.size() != n || s.layers.size() != n ||
      (!s.ids.empty() && s.ids.size() != n)) {
    return invalidArgument("VTK snapshot: " + std::to_string(n) + " positions but " +
                           std::to_string(s.orientations.size()) + " orientations, " +
                           std::to_string(s.velocities_m_s.size()) + " velocities, " +
                           std::to_string(s.layers.size()) + " layers and " +
                           std::to_string(s.ids.size()) + " ids");
  }
  const auto old_precision = out.precision(std::numeric_limits<double>::max_digits10);
  out << "# vtk DataFile Version 3.0\n"
      << "ustir particles t=" << s.time_s
      << " s; SI units (m, m/s); frame: axis +z, gravity -y; quaternion w x y z\n"
      << "ASCII\n"
      << "DATASET POLYDATA\n"
      << "POINTS " << n << " double\n";
  for (const Eigen::Vector3d& x : s.positions_m)
    out << x.x() << ' ' << x.y() << ' ' << x.z() << '\n';
  out << "VERTICES " << n << ' ' << 2 * n << '\n';
  for (std::size_t i = 0; i < n; ++i) out << "1 " << i << '\n';
  out << "POINT_DATA " << n << '\n' << "SCALARS orientation double 4\nLOOKUP_TABLE default\n";
  for (const Eigen::Quaterniond& q : s.orientations) {
    out << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << '\n';
  }
  out << "VECTORS velocity double\n";
  for (const Eigen::Vector3d& v : s.velocities_m_s)
    out << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  out << "SCALARS layer int 1\nLOOKUP_TABLE default\n";
  for (int layer : s.layers) out << layer << '\n';
  out << "SCALARS id int 1\nLOOKUP_TABLE default\n";
  for (std::size_t i = 0; i < n; ++i)
    out << (s.ids.empty() ? static_cast<int>(i) : s.ids[i]) << '\n';
  out.precision(old_precision);
  if (!out) return Error{Error::Kind::kInternal, "VTK snapshot: the output stream failed"};
  return okStatus();
}

Result<std::string> vtkString(const ParticleSnapshotView& snapshot) {
  std::ostringstream out;
  if (Status s = writeVtk(out, snapshot); !s.ok()) return s.error();
  return out.str();
}

}  // namespace ustir::core::analysis
