// Plain value types shared by the engine and the study: vectors, shape
// model choice, materials and contact parameters. SI units throughout.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <string>

#include "core/common/result.h"

namespace ustir::core {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;  // body -> world rotation; stored (w, x, y, z)

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// How each grain's shape is modelled (docs/design.md, Grains and materials).
enum class ShapeKind {
  kSphere,       // equal-volume sphere
  kMultisphere,  // N overlapping spheres along the long axis, ellipsoid mass/inertia
  kEllipsoid,    // exact ellipsoid contact geometry
};

struct ShapeModel {
  ShapeKind kind = ShapeKind::kEllipsoid;
  int spheres = 5;  // used only by kMultisphere; 2..32
};

// "sphere", "ellipsoid", "multisphere:N". Errors name the text.
Result<ShapeModel> parseShapeModel(const std::string& text);
std::string toString(const ShapeModel& shape);

struct Material {
  double density_kg_m3 = 1538.0;    // Table 1: particle density
  double poisson = 0.4;             // Table 1, in (-1, 0.5)
  double shear_modulus_pa = 1.1e7;  // Table 1, > 0
};

struct ContactParams {
  double restitution = 0.6;        // coefficient of restitution, (0, 1]
  double static_friction = 0.43;   // Coulomb mu_s, >= 0 (0 = frictionless)
  double rolling_friction = 0.01;  // mu_r of eq. (6), >= 0 (0 = no rolling term)
};

// Checks one material / contact parameter set; `field` prefixes messages,
// e.g. "particle_material.poisson must be in (-1, 0.5), got 0.7".
Status validateMaterial(const Material& m, const std::string& field);
Status validateContact(const ContactParams& c, const std::string& field);

}  // namespace ustir::core
