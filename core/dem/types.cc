#include "core/dem/types.h"

#include <cmath>
#include <sstream>

namespace ustir::core {

namespace {
std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

Result<ShapeModel> parseShapeModel(const std::string& text) {
  if (text == "sphere") return ShapeModel{ShapeKind::kSphere, 1};
  if (text == "ellipsoid") return ShapeModel{ShapeKind::kEllipsoid, 1};
  const std::string prefix = "multisphere:";
  if (text.rfind(prefix, 0) == 0) {
    const std::string n = text.substr(prefix.size());
    char* end = nullptr;
    const long v = std::strtol(n.c_str(), &end, 10);
    if (!n.empty() && end && *end == '\0' && v >= 2 && v <= 32) {
      return ShapeModel{ShapeKind::kMultisphere, static_cast<int>(v)};
    }
    return invalidArgument("shape \"" + text + "\": multisphere:N needs N in 2..32");
  }
  return invalidArgument("shape \"" + text +
                         "\" is not one of sphere, ellipsoid, multisphere:N (N in 2..32)");
}

std::string toString(const ShapeModel& shape) {
  switch (shape.kind) {
    case ShapeKind::kSphere:
      return "sphere";
    case ShapeKind::kEllipsoid:
      return "ellipsoid";
    case ShapeKind::kMultisphere:
      return "multisphere:" + std::to_string(shape.spheres);
  }
  return "unknown";
}

Status validateMaterial(const Material& m, const std::string& field) {
  if (!(m.density_kg_m3 > 0) || !std::isfinite(m.density_kg_m3))
    return invalidArgument(field + ".density_kg_m3 must be > 0, got " + fmt(m.density_kg_m3));
  if (!(m.poisson > -1.0 && m.poisson < 0.5))
    return invalidArgument(field + ".poisson must be in (-1, 0.5), got " + fmt(m.poisson));
  if (!(m.shear_modulus_pa > 0) || !std::isfinite(m.shear_modulus_pa))
    return invalidArgument(field + ".shear_modulus_pa must be > 0, got " + fmt(m.shear_modulus_pa));
  return okStatus();
}

Status validateContact(const ContactParams& c, const std::string& field) {
  if (!(c.restitution > 0.0 && c.restitution <= 1.0))
    return invalidArgument(field + ".restitution must be in (0, 1], got " + fmt(c.restitution));
  if (!(c.static_friction >= 0.0) || !std::isfinite(c.static_friction))
    return invalidArgument(field + ".static_friction must be >= 0, got " + fmt(c.static_friction));
  if (!(c.rolling_friction >= 0.0) || !std::isfinite(c.rolling_friction))
    return invalidArgument(field + ".rolling_friction must be >= 0, got " +
                           fmt(c.rolling_friction));
  return okStatus();
}

}  // namespace ustir::core
