// restitution: the normal coefficient of restitution the engine gives back
// against the one it is set to, over the time step. A grain falls onto a
// floor (or two meet head-on) without gravity or friction, at a normal
// impact speed v; e_measured = -v_n(after) / v_n(before) once the contact
// has ended. The continuous force law (Hertz with the damping of eq. (3))
// returns the input e exactly whatever v; what this measures is the time
// integration. Per model and step (a fraction of the Rayleigh time T_R),
// it prints the largest relative error |e_measured / e - 1| over the input
// e, the speeds and the phase of the contact's first step within dt (the
// contact begins anywhere within a step), and the signed error at each e.
//
//   restitution [--models sphere,sphere-sphere,multisphere:5,ellipsoid]
//               [--fractions 0.05,0.1,0.2,0.3,0.4] [--speeds 0.1,1,5]
//               [--restitutions 0.1,0.2,...,0.9] [--phases 4]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/cli.h"
#include "core/dem/world.h"

namespace {

using namespace ustir::core;

struct Case {
  std::string name;
  ShapeKind kind;
  int spheres = 1;
  bool pair = false;  // two grains head-on, else a grain onto a floor
};

WallDef floorWall() {
  WallDef w;
  w.name = "floor";
  PlaneWall p;
  p.point = Vec3::Zero();
  p.normal = Vec3::UnitY();
  p.u_dir = Vec3::UnitX();
  p.v_dir = Vec3::UnitZ();
  w.shape = p;
  return w;
}

// e measured for one impact; NaN if the run failed.
double measure(const Case& c, double e, double v, double fraction, double phase) {
  SceneDef s;
  s.shape.kind = c.kind;
  s.shape.spheres = c.spheres;
  s.semi_axes = Vec3(0.0035, 0.0014, 0.0014);
  s.gravity.setZero();
  s.domain_min = Vec3::Constant(-0.5);
  s.domain_max = Vec3::Constant(0.5);
  s.particle_particle = ContactParams{e, 0.0, 0.0};
  s.particle_wall = ContactParams{e, 0.0, 0.0};
  s.rayleigh_fraction = fraction;
  const double dt = effectiveTimeStep(s);
  // The grain's extent along the normal (y): its long axis along it, so a
  // clump or an ellipsoid lands on its tip, on a constant curvature.
  const double half =
      c.kind == ShapeKind::kSphere ? std::cbrt(s.semi_axes.prod()) : s.semi_axes.x();
  const Quat up = Quat::FromTwoVectors(Vec3::UnitX(), Vec3::UnitY());
  const double gap = (3.0 + phase) * v * dt;
  if (c.pair) {
    ParticleState a, b;
    a.position = Vec3(0, -half - 0.5 * gap, 0);
    a.velocity = Vec3(0, 0.5 * v, 0);
    b.position = Vec3(0, half + 0.5 * gap, 0);
    b.velocity = Vec3(0, -0.5 * v, 0);
    a.orientation = b.orientation = up;
    s.particles = {a, b};
  } else {
    s.walls.push_back(floorWall());
    ParticleState p;
    p.position = Vec3(0, half + gap, 0);
    p.velocity = Vec3(0, -v, 0);
    p.orientation = up;
    s.particles = {p};
  }
  auto world = World::create(s);
  if (!world.ok()) return std::nan("");
  SerialExecutor ex;
  bool touched = false;
  for (long n = 0; n < 1'000'000; ++n) {
    if (!world->step(ex).ok()) return std::nan("");
    const bool contact = world->stats().contacts + world->stats().wall_contacts > 0;
    if (contact) touched = true;
    if (touched && !contact) {
      const double v_after =
          c.pair ? world->velocity(1).y() - world->velocity(0).y() : world->velocity(0).y();
      return v_after / v;
    }
  }
  return std::nan("");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"restitution: measured normal restitution against the input, over the time step"};
  ustir::bench::configure(app);
  std::string models = "sphere,sphere-sphere,multisphere:5,ellipsoid";
  std::string fractions = "0.05,0.1,0.2,0.3,0.4", speeds = "0.1,1,5";
  std::string restitutions = "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9";
  int phases = 4;
  app.add_option("--models", models,
                 "impacts: sphere (onto a floor), sphere-sphere (head-on), multisphere:N and "
                 "ellipsoid (on the tip, onto a floor)")
      ->capture_default_str();
  app.add_option("--fractions", fractions, "time steps, as fractions of the Rayleigh time")
      ->capture_default_str();
  app.add_option("--speeds", speeds, "normal impact speeds (m/s)")->capture_default_str();
  app.add_option("--restitutions", restitutions, "input restitution coefficients")
      ->capture_default_str();
  app.add_option("--phases", phases, "onsets of the contact within a step, evenly spaced")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  ustir::bench::parseOrExit(app, argc, argv);
  const auto numbers = [&](const std::string& flag, const std::string& text) {
    std::vector<double> out;
    for (const std::string& item : ustir::bench::splitList(text)) {
      char* end = nullptr;
      const double x = std::strtod(item.c_str(), &end);
      if (item.empty() || *end != '\0' || !(x > 0.0))
        ustir::bench::failFlag(app, flag, "'" + item + "' is not a positive number");
      out.push_back(x);
    }
    return out;
  };
  const std::vector<double> fr = numbers("--fractions", fractions);
  const std::vector<double> vs = numbers("--speeds", speeds);
  const std::vector<double> es = numbers("--restitutions", restitutions);
  std::vector<Case> cases;
  for (const std::string& m : ustir::bench::splitList(models)) {
    if (m == "sphere") {
      cases.push_back({m, ShapeKind::kSphere, 1, false});
    } else if (m == "sphere-sphere") {
      cases.push_back({m, ShapeKind::kSphere, 1, true});
    } else if (m == "ellipsoid") {
      cases.push_back({m, ShapeKind::kEllipsoid, 1, false});
    } else if (m.rfind("multisphere:", 0) == 0) {
      const int n = std::atoi(m.c_str() + 12);
      if (n < 2 || n > 64) ustir::bench::failFlag(app, "--models", "'" + m + "': 2 to 64 spheres");
      cases.push_back({m, ShapeKind::kMultisphere, n, false});
    } else {
      ustir::bench::failFlag(app, "--models", "unknown model '" + m + "'");
    }
  }
  std::printf("%-14s %6s %9s", "model", "dt/T_R", "worst");
  for (const double e : es) std::printf("  e=%-5.2g", e);
  std::printf("\n");
  for (const Case& c : cases)
    for (const double f : fr) {
      std::vector<double> signed_worst(es.size(), 0.0);
      double worst = 0.0;
      for (std::size_t k = 0; k < es.size(); ++k)
        for (const double v : vs)
          for (int ph = 0; ph < phases; ++ph) {
            const double got = measure(c, es[k], v, f, static_cast<double>(ph) / phases);
            const double err = std::isfinite(got) ? got / es[k] - 1.0 : std::nan("");
            if (!std::isfinite(err) || std::abs(err) > std::abs(signed_worst[k]))
              signed_worst[k] = err;
            worst = std::isfinite(err) ? std::max(worst, std::abs(err)) : err;
          }
      std::printf("%-14s %6.3g %8.2f%%", c.name.c_str(), f, 100.0 * worst);
      for (const double w : signed_worst) std::printf("  %+6.2f%%", 100.0 * w);
      std::printf("\n");
    }
  return 0;
}
