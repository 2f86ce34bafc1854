// The world's checkpoint format: "USTIRWD1", then u32 version, i32 shape
// kind, i32 spheres per body, then the fields of checkpointFields in order,
// little-endian doubles and integers as in memory (x86-64). Version 2 adds
// id_of (the particle in each slot) at the end; version 3 adds the normal
// contact histories after id_of (pairs.h_n, pairs.d_n, then per wall
// candidate the same two).
// Versions 1 (bodies in id order) and 2 are still read: their contacts
// have no normal history and continue as new contacts (kNewContact). What the state derives
// (rotation matrices, shape matrices, sphere centres, the contact lists) is not stored: the first
// step after a restore recomputes it from the stored fields, and the pair
// list itself is stored, so the run continues bit for bit.
#include <cstring>

#include "core/common/byte_io.h"
#include "core/dem/state/world_state.h"

namespace ustir::core {

namespace {

constexpr char kMagic[9] = "USTIRWD1";
constexpr std::uint32_t kVersion = 3;

// The stored fields that the state holds in another form.
struct Stored {
  std::uint8_t primed = 0;
  std::vector<Vec3> F, T;           // the sums' F (N) and T (N m), as two arrays
  std::vector<Vec3> cand_delta_t;   // per wall candidate: its history (m), zero if apart
  std::vector<double> cand_h_n;     // per wall candidate: its normal history (m/s)
  std::vector<double> cand_d_n;     // per wall candidate: its overlap at the last step (m)
  std::vector<double> cand_R_used;  // per wall candidate, ellipsoids: its R* (m)
};

// The one field list, for writing (S = const WorldState) and reading.
template <typename IO, typename S>
void checkpointFields(IO& io, S& s, Stored& st, std::uint32_t version) {
  io.pod(s.t);
  io.pod(s.step_count);
  io.pod(st.primed);
  io.pod(s.bodies.lost_count);
  io.vec(s.bodies.x);
  io.vec(s.bodies.v);
  io.vec(s.bodies.L);
  io.vec(st.F);
  io.vec(st.T);
  io.vec(s.bodies.q);
  io.vec(s.bodies.tag);
  io.vec(s.bodies.lost);
  io.vec(s.spheres.sx_built);
  io.vec(s.walls.angle);
  io.vec(s.walls.omega);
  io.vec(s.pairs.a);
  io.vec(s.pairs.b);
  io.vec(s.pairs.first_offset);
  io.vec(s.pairs.delta_t);
  io.vec(s.pairs.warm_n);
  io.vec(s.pairs.warm_ok);
  io.vec(s.pairs.R_used);
  io.vec(s.cands.offset);
  io.vec(s.cands.wall);
  io.vec(st.cand_delta_t);
  io.vec(st.cand_R_used);
  if (version >= 2) io.vec(s.bodies.id_of);
  if (version >= 3) {
    io.vec(s.pairs.h_n);
    io.vec(s.pairs.d_n);
    io.vec(st.cand_h_n);
    io.vec(st.cand_d_n);
  }
}

Status corrupt(const std::string& what) {
  return Error{Error::Kind::kInternal, "checkpoint: " + what};
}

}  // namespace

void WorldState::serialize(std::vector<std::uint8_t>& out) const {
  byte_io::ByteWriter w(out);
  w.magic(kMagic);
  w.pod(kVersion);
  w.pod(static_cast<std::int32_t>(scene.shape.kind));
  w.pod(static_cast<std::int32_t>(grain.n_sub));
  Stored st;
  st.primed = static_cast<std::uint8_t>(primed);
  st.F.resize(bodies.sums.size());
  st.T.resize(bodies.sums.size());
  for (std::size_t i = 0; i < bodies.sums.size(); ++i) {
    st.F[i] = bodies.sums[i].F;
    st.T[i] = bodies.sums[i].T;
  }
  const std::size_t nw = cands.wall.size();
  st.cand_delta_t.assign(nw, Vec3::Zero());
  st.cand_h_n.assign(nw, kNewContact);
  st.cand_d_n.assign(nw, 0.0);
  st.cand_R_used.assign(scene.shape.kind == ShapeKind::kEllipsoid ? nw : 0, 0.0);
  for (const WallCandidates::History& e : cands.touched) {
    const std::size_t k = static_cast<std::size_t>(e.candidate);
    st.cand_delta_t[k] = e.delta_t;
    st.cand_h_n[k] = e.h_n;
    st.cand_d_n[k] = e.d_n;
    if (!st.cand_R_used.empty()) st.cand_R_used[k] = e.R_used;
  }
  checkpointFields(w, *this, st, kVersion);
}

Status WorldState::deserialize(const std::vector<std::uint8_t>& in) {
  byte_io::ByteReader r(in);
  if (!r.magic(kMagic)) return corrupt("not a ustir world (bad magic)");
  std::uint32_t version = 0;
  std::int32_t kind = 0, nsub = 0;
  r.pod(version);
  if (version < 1 || version > kVersion)
    return corrupt("version " + std::to_string(version) + " is not supported");
  r.pod(kind);
  r.pod(nsub);
  if (kind != static_cast<std::int32_t>(scene.shape.kind) || nsub != grain.n_sub)
    return corrupt("made with another shape model");
  Stored st;
  checkpointFields(r, *this, st, version);
  Bodies& b = bodies;
  const std::size_t nb = b.size();
  if (version < 2) {
    b.id_of.resize(nb);
    for (std::size_t k = 0; k < nb; ++k) b.id_of[k] = static_cast<std::int32_t>(k);
  }
  if (version < 3) {
    pairs.h_n.assign(pairs.a.size(), kNewContact);
    pairs.d_n.assign(pairs.a.size(), 0.0);
    st.cand_h_n.assign(cands.wall.size(), kNewContact);
    st.cand_d_n.assign(cands.wall.size(), 0.0);
  }
  if (!r.ok() || r.pos() != in.size() || b.v.size() != nb || b.L.size() != nb ||
      st.F.size() != nb || st.T.size() != nb || b.q.size() != nb || b.tag.size() != nb ||
      b.lost.size() != nb || b.id_of.size() != nb || walls.angle.size() != scene.walls.size() ||
      st.cand_delta_t.size() != cands.wall.size() || st.cand_h_n.size() != cands.wall.size() ||
      st.cand_d_n.size() != cands.wall.size() || pairs.h_n.size() != pairs.a.size() ||
      pairs.d_n.size() != pairs.a.size() ||
      st.cand_R_used.size() !=
          (scene.shape.kind == ShapeKind::kEllipsoid ? cands.wall.size() : std::size_t{0}))
    return corrupt("truncated or inconsistent");
  b.slot_of.assign(nb, -1);
  for (std::size_t k = 0; k < nb; ++k) {
    const std::int32_t id = b.id_of[k];
    if (id < 0 || static_cast<std::size_t>(id) >= nb ||
        b.slot_of[static_cast<std::size_t>(id)] >= 0)
      return corrupt("the slots are not a permutation");
    b.slot_of[static_cast<std::size_t>(id)] = static_cast<std::int32_t>(k);
  }
  b.sphere_was.clear();
  primed = st.primed != 0;
  const bool ellipsoid = scene.shape.kind == ShapeKind::kEllipsoid;
  b.R.assign(ellipsoid ? nb : 0, Mat3::Identity());
  b.M.assign(ellipsoid ? nb : 0, Mat3::Zero());
  b.omega.assign(nb, Vec3::Zero());
  b.sums.assign(nb, BodySums{});
  for (std::size_t i = 0; i < nb; ++i) {
    b.sums[i].F = st.F[i];
    b.sums[i].T = st.T[i];
  }
  for (std::size_t w = 0; w < walls.size(); ++w)
    walls.frame[w] = wallFrame(scene.walls[w], walls.angle[w]);
  const std::size_t np = pairs.a.size();
  pairs.touching.assign(np, 1);  // unknown: the first step clears those apart
  pairs.apart_until.assign(ellipsoid ? np : 0, 0.0);
  b.travel.assign(nb, 0.0);
  cands.wake.assign(cands.wall.size(), 0.0);    // with turned from 0: all tested anew
  cands.touching.assign(cands.wall.size(), 1);  // unknown, as for the pairs
  cands.touched.resize(cands.wall.size());
  for (std::size_t k = 0; k < cands.touched.size(); ++k) {
    cands.touched[k].delta_t = st.cand_delta_t[k];
    cands.touched[k].h_n = st.cand_h_n[k];
    cands.touched[k].d_n = st.cand_d_n[k];
    cands.touched[k].R_used = st.cand_R_used.empty() ? 0.0 : st.cand_R_used[k];
    cands.touched[k].candidate = static_cast<std::int32_t>(k);
  }
  walls.turned.assign(walls.size(), 0.0);
  need_rebuild = false;
  restored = true;
  return okStatus();
}

}  // namespace ustir::core
