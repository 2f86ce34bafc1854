#include "core/dem/state/world_state.h"

#include <variant>

#include "core/dem/state/capacity.h"

namespace ustir::core {

WorldState::WorldState(const SceneDef& s) : scene(s), grain(makeGrainModel(s)) {
  spheres.radius = grain.sub_radius[0];
  spheres.per_body = grain.n_sub;
  dt = effectiveTimeStep(s);
  overlap_limit_fraction = s.health.max_overlap_fraction;
  // A thin skin lists fewer pairs for a few more rebuilds, and the lists
  // outlive a sphere's passing the skin (neighbor/staleness.h).
  skin = s.skin_m > 0 ? s.skin_m : 0.15 * grain.minor_semi_axis;
  pp = makePairParams(s.particle_material, s.particle_material, s.particle_particle);
  pw = makePairParams(s.particle_material, s.wall_material, s.particle_wall);
  const std::size_t nw = s.walls.size();
  walls.angle.assign(nw, 0.0);
  walls.omega.resize(nw);
  walls.frame.resize(nw);
  walls.turned.assign(nw, 0.0);
  walls.is_blade.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) {
    walls.omega[w] = s.walls[w].motion.omega_rad_s;
    walls.frame[w] = wallFrame(s.walls[w], 0.0);
    walls.is_blade[w] = std::holds_alternative<BladeWall>(s.walls[w].shape) ? 1 : 0;
  }
  addBodies(s.particles);
  scene.particles.clear();  // the World owns the state from here on
}

void WorldState::addBodies(std::span<const ParticleState> ps) {
  // Sized once, so the arrays hold what they need and not up to twice it
  // (as growth by doubling would leave them; memory is reported by capacity).
  Bodies& b = bodies;
  const std::size_t n = b.size() + ps.size();
  const bool ellipsoid = scene.shape.kind == ShapeKind::kEllipsoid;
  b.x.reserve(n);
  b.v.reserve(n);
  b.q.reserve(n);
  if (ellipsoid) b.R.reserve(n);
  if (ellipsoid) b.M.reserve(n);
  b.L.reserve(n);
  b.omega.reserve(n);
  b.sums.reserve(n);
  b.tag.reserve(n);
  b.lost.reserve(n);
  b.id_of.reserve(n);
  b.slot_of.reserve(n);
  b.travel.reserve(n);
  for (const ParticleState& p : ps) {
    b.x.push_back(p.position);
    b.v.push_back(p.velocity);
    const Quat qn = p.orientation.normalized();
    b.q.push_back(qn);
    const Mat3 Rm = qn.toRotationMatrix();
    if (ellipsoid) b.R.push_back(Rm);            // a clump's follows from q
    if (ellipsoid) b.M.push_back(Mat3::Zero());  // the shape matrix, ellipsoids only
    // L = R I R^T omega (world frame).
    b.L.push_back(Rm * grain.inertia.asDiagonal() * Rm.transpose() * p.angular_velocity);
    b.omega.push_back(p.angular_velocity);
    b.sums.push_back(BodySums{});
    b.tag.push_back(p.tag);
    b.lost.push_back(0);
    // Appended in the next slot; the next reorder (at the priming step)
    // places them.
    b.id_of.push_back(static_cast<std::int32_t>(b.id_of.size()));
    b.slot_of.push_back(static_cast<std::int32_t>(b.slot_of.size()));
    b.travel.push_back(0.0);
  }
  spheres.sx_built.assign(b.size() * static_cast<std::size_t>(grain.n_sub), Vec3::Zero());
  pairs = PairList{};
  cands = WallCandidates{};
  primed = false;
  need_rebuild = true;
}

std::size_t WorldState::bodyBytes() const {
  const Bodies& b = bodies;
  const Spheres& s = spheres;
  return bodyScratchBytes() + capacityBytes(b.x, b.v, b.L, b.omega, b.sums, b.q, b.M, b.R, b.travel,
                                            b.tag, b.lost, s.sx, s.sx_built, s.sphere_body,
                                            s.sphere_radius, b.id_of, b.slot_of, b.sphere_was);
}

std::size_t WorldState::pairBytes() const {
  const ContactList& c = contacts;
  return pairScratchBytes() +
         capacityBytes(pairs.a, pairs.b, pairs.first_offset, pairs.delta_t, pairs.h_n, pairs.d_n,
                       pairs.warm_n, pairs.warm_ok, pairs.R_used, pairs.touching, pairs.apart_until,
                       c.contact_overlap, c.contact_offset, c.contact_slot, c.touching_slots,
                       c.contact_fill, cands.offset, cands.wall, cands.touched, spare_pairs.b,
                       spare_pairs.first_offset, spare_pairs.delta_t, spare_pairs.h_n,
                       spare_pairs.d_n, spare_pairs.warm_n, spare_pairs.warm_ok, spare_pairs.R_used,
                       spare_pairs.touching, spare_pairs.apart_until, spare_cands.offset,
                       spare_cands.wall, spare_cands.touched, cands.wake, spare_cands.wake,
                       cands.touching, spare_cands.touching, walls.turned);
}

}  // namespace ustir::core
