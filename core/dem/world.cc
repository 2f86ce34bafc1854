#include "core/dem/world.h"

#include "core/dem/state/world_state.h"

namespace ustir::core {

Result<World> World::create(const SceneDef& scene) {
  if (Status s = validate(scene); !s.ok()) return s.error();
  return World(makeEngine(scene));
}

Result<World> World::deserialize(const SceneDef& scene, const std::vector<std::uint8_t>& bytes) {
  SceneDef empty = scene;
  empty.particles.clear();
  if (Status s = validate(empty); !s.ok()) return s.error();
  auto engine = makeEngine(empty);
  if (Status s = engine->deserialize(bytes); !s.ok()) return s.error();
  return World(std::move(engine));
}

World::World(std::unique_ptr<WorldState> engine) : engine_(std::move(engine)) {}
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::~World() = default;

Status World::step(Executor& executor, std::int64_t steps, const std::atomic<bool>* cancel) {
  return engine_->step(executor, steps, cancel);
}

const SceneDef& World::scene() const {
  return engine_->scene;
}
int World::size() const {
  return engine_->bodyCount();
}
// Particle i lives in slot slotOf(i) of the engine's arrays (the engine
// keeps bodies in space-filling-curve order).
Vec3 World::position(int i) const {
  return engine_->bodies.x[engine_->slotOf(i)];
}
Quat World::orientation(int i) const {
  return engine_->bodies.q[engine_->slotOf(i)];
}
Vec3 World::velocity(int i) const {
  return engine_->bodies.v[engine_->slotOf(i)];
}
Vec3 World::angularVelocity(int i) const {
  const auto& e = *engine_;
  const std::size_t k = e.slotOf(i);
  if (e.scene.shape.kind == ShapeKind::kSphere) return e.bodies.L[k] / e.grain.inertia.x();
  const Mat3 Rm = e.bodies.q[k].toRotationMatrix();
  return Rm * (Rm.transpose() * e.bodies.L[k]).cwiseQuotient(e.grain.inertia);
}
int World::tag(int i) const {
  return engine_->bodies.tag[engine_->slotOf(i)];
}
void World::setTag(int i, int tag) {
  engine_->bodies.tag[engine_->slotOf(i)] = tag;
}
bool World::lost(int i) const {
  return engine_->bodies.lost[engine_->slotOf(i)] != 0;
}
int World::lostCount() const {
  return engine_->bodies.lost_count;
}
double World::time() const {
  return engine_->t;
}
std::int64_t World::stepCount() const {
  return engine_->step_count;
}
double World::timeStep() const {
  return engine_->dt;
}
Status World::setOverlapLimit(double fraction) {
  if (!(fraction > 0.0 && fraction < 1.0))
    return invalidArgument("overlap limit must be in (0, 1) of the minor semi-axis, got " +
                           std::to_string(fraction));
  engine_->overlap_limit_fraction = fraction;
  return okStatus();
}
double World::overlapLimit() const {
  return engine_->overlap_limit_fraction;
}

Status World::setTimeStep(double dt_s) {
  const double limit = stableTimeStep(engine_->scene);
  if (!(dt_s > 0.0) || !(dt_s <= limit))
    return invalidArgument("time step must be > 0 and <= the stability limit " +
                           std::to_string(limit) + " s, got " + std::to_string(dt_s) + " s");
  engine_->dt = dt_s;
  return okStatus();
}
double World::wallAngle(int w) const {
  return engine_->walls.angle[static_cast<std::size_t>(w)];
}
double World::wallOmega(int w) const {
  return engine_->walls.omega[static_cast<std::size_t>(w)];
}
void World::setWallOmega(int w, double omega_rad_s) {
  engine_->walls.omega[static_cast<std::size_t>(w)] = omega_rad_s;
}

Status World::setWall(int w, const WallDef& def) {
  if (w < 0 || w >= static_cast<int>(engine_->scene.walls.size()))
    return invalidArgument("setWall: no wall " + std::to_string(w));
  if (Status s = validateWall(def, "walls[" + std::to_string(w) + "]"); !s.ok()) return s;
  engine_->scene.walls[static_cast<std::size_t>(w)] = def;
  engine_->walls.frame[static_cast<std::size_t>(w)] =
      wallFrame(def, engine_->walls.angle[static_cast<std::size_t>(w)]);
  engine_->need_rebuild = true;  // candidate lists depend on the wall's shape
  return okStatus();
}

Status World::addParticles(std::span<const ParticleState> particles) {
  SceneDef check = engine_->scene;
  check.particles.assign(particles.begin(), particles.end());
  if (Status s = validate(check); !s.ok()) return s;
  engine_->addBodies(particles);
  return okStatus();
}

double World::kineticEnergy() const {
  const auto& e = *engine_;
  double ke = 0.0;
  for (int i = 0; i < size(); ++i) {
    const std::size_t k = e.slotOf(i);
    if (e.bodies.lost[k]) continue;
    ke += 0.5 * e.grain.mass * e.bodies.v[k].squaredNorm();
    ke += 0.5 * angularVelocity(i).dot(e.bodies.L[k]);  // 1/2 omega . L
  }
  return ke;
}

Vec3 World::linearMomentum() const {
  Vec3 p = Vec3::Zero();
  for (int i = 0; i < size(); ++i)
    if (!lost(i)) p += engine_->grain.mass * velocity(i);
  return p;
}

Vec3 World::angularMomentum() const {
  Vec3 l = Vec3::Zero();
  for (int i = 0; i < size(); ++i) {
    const std::size_t k = engine_->slotOf(i);
    if (lost(i)) continue;
    l += engine_->bodies.x[k].cross(engine_->grain.mass * engine_->bodies.v[k]) +
         engine_->bodies.L[k];
  }
  return l;
}

double World::particleMass() const {
  return engine_->grain.mass;
}
Vec3 World::principalInertia() const {
  return engine_->grain.inertia;
}
World::Memory World::memory() const {
  return {engine_->bodyBytes(), engine_->pairBytes()};
}

WorldStats World::stats() const {
  return engine_->stats;
}
std::string World::modelDescription() const {
  return engine_->description();
}

std::vector<std::uint8_t> World::serialize() const {
  std::vector<std::uint8_t> out;
  engine_->serialize(out);
  return out;
}

std::uint64_t World::stateHash() const {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= p[i];
      h *= 1099511628211ull;
    }
  };
  // In particle order, whatever the slots.
  const auto& e = *engine_;
  const int n = size();
  for (int i = 0; i < n; ++i) mix(&e.bodies.x[e.slotOf(i)], sizeof(Vec3));
  for (int i = 0; i < n; ++i) mix(&e.bodies.v[e.slotOf(i)], sizeof(Vec3));
  for (int i = 0; i < n; ++i) mix(&e.bodies.q[e.slotOf(i)], sizeof(Quat));
  for (int i = 0; i < n; ++i) mix(&e.bodies.L[e.slotOf(i)], sizeof(Vec3));
  return h;
}

}  // namespace ustir::core
