#include "core/dem/step/health.h"

#include <algorithm>
#include <sstream>

#include "core/dem/geometry/ellipsoid.h"

namespace ustir::core {

namespace {

// The step's templates index spheres at compile time; this cold path does
// it by the scene's shape kind.
std::size_t bodyOfSphere(const WorldState& w, std::size_t s) {
  return w.scene.shape.kind == ShapeKind::kMultisphere
             ? static_cast<std::size_t>(w.spheres.sphere_body[s])
             : s;
}
double radiusOfSphere(const WorldState& w, std::size_t s) {
  return w.scene.shape.kind == ShapeKind::kMultisphere ? w.spheres.sphere_radius[s]
                                                       : w.spheres.radius;
}

// The contacts of this step per body (CSR), in pair order. Range r's pass
// wrote its contacts one after another from its first pair's index on;
// they are counted per body, the offsets summed per body, and then each
// range places its contacts at its own cursors, after those of the ranges
// before it.
void placeContacts(Executor& ex, WorldState& w, const std::vector<std::size_t>& pair_split,
                   const std::vector<std::size_t>& range_end) {
  ContactList& cl = w.contacts;
  const std::size_t nb = w.bodies.size();
  const std::size_t parts = pair_split.size() - 1;
  cl.contact_fill.resize(parts * nb);
  for (std::size_t r = 0; r < parts; ++r) {
    std::int32_t* count = cl.contact_fill.data() + r * nb;
    std::fill(count, count + nb, 0);
    for (std::size_t c = pair_split[r]; c < range_end[r]; ++c) {
      const std::size_t p = static_cast<std::size_t>(cl.touching_slots[c]);
      ++count[bodyOfSphere(w, static_cast<std::size_t>(w.pairs.a[p]))];
      ++count[bodyOfSphere(w, static_cast<std::size_t>(w.pairs.b[p]))];
    }
  }
  // Range r's counts become its cursors: body i's slots from range r go
  // after body i's from ranges 0 .. r-1.
  cl.contact_offset.resize(nb + 1);
  std::int32_t at = 0;
  for (std::size_t i = 0; i < nb; ++i) {
    cl.contact_offset[i] = at;
    for (std::size_t r = 0; r < parts; ++r) {
      std::int32_t& c = cl.contact_fill[r * nb + i];
      const std::int32_t n = c;
      c = at;
      at += n;
    }
  }
  cl.contact_offset[nb] = at;
  cl.contact_slot.resize(static_cast<std::size_t>(at));
  ex.parallelFor(parts, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      std::int32_t* cursor = cl.contact_fill.data() + r * nb;
      for (std::size_t c = pair_split[r]; c < range_end[r]; ++c) {
        const std::size_t slot = static_cast<std::size_t>(cl.touching_slots[c]);
        const std::int32_t e = static_cast<std::int32_t>(c);
        cl.contact_slot[static_cast<std::size_t>(
            cursor[bodyOfSphere(w, static_cast<std::size_t>(w.pairs.a[slot]))]++)] = e;
        cl.contact_slot[static_cast<std::size_t>(
            cursor[bodyOfSphere(w, static_cast<std::size_t>(w.pairs.b[slot]))]++)] = -e - 1;
      }
    }
  });
}

// What body i overlaps most, "particle j" or "wall 'name'", from this
// step's contacts and its wall candidates.
std::string deepestContactOf(const WorldState& w, std::size_t i) {
  const ContactList& cl = w.contacts;
  double best = 0.0;
  std::string what = "something";
  for (std::int32_t k = cl.contact_offset[i]; k < cl.contact_offset[i + 1]; ++k) {
    const std::int32_t e = cl.contact_slot[static_cast<std::size_t>(k)];
    const std::size_t c = static_cast<std::size_t>(e >= 0 ? e : -e - 1);
    const std::size_t p = static_cast<std::size_t>(cl.touching_slots[c]);
    if (!(cl.contact_overlap[c] > best)) continue;
    best = cl.contact_overlap[c];
    const std::size_t other =
        bodyOfSphere(w, static_cast<std::size_t>(e >= 0 ? w.pairs.b[p] : w.pairs.a[p]));
    what = "particle " + std::to_string(w.bodies.id_of[other]);
  }
  const std::size_t per = static_cast<std::size_t>(w.spheres.per_body);
  const bool ellipsoid = w.scene.shape.kind == ShapeKind::kEllipsoid;
  for (std::size_t s = i * per; s < (i + 1) * per; ++s)
    for (std::int32_t k = w.cands.offset[s]; k < w.cands.offset[s + 1]; ++k) {
      const std::size_t wi = static_cast<std::size_t>(w.cands.wall[static_cast<std::size_t>(k)]);
      WallContact c;
      if (ellipsoid) {
        c = ellipsoidWallContact(
            w.scene.walls[wi], w.walls.frame[wi],
            EllipsoidShape{w.bodies.x[i], w.bodies.M[i], w.scene.semi_axes.prod()},
            w.grain.bound_radius);
      } else {
        c = sphereWallContact(w.scene.walls[wi], w.walls.frame[wi], w.spheres.sx[s],
                              radiusOfSphere(w, s));
      }
      if (c.valid && c.geometry.overlap > best) {
        best = c.geometry.overlap;
        what = "wall '" + w.scene.walls[wi].name + "'";
      }
    }
  return what;
}

}  // namespace

std::string describeFault(Executor& ex, WorldState& w, const std::vector<std::size_t>& pair_split,
                          const std::vector<std::size_t>& range_end, std::size_t i, Fault f,
                          double overlap) {
  placeContacts(ex, w, pair_split, range_end);
  const Bodies& b = w.bodies;
  const double dt = w.dt;
  const double minor = w.grain.minor_semi_axis;
  std::ostringstream os;
  os.precision(4);
  os << "step " << w.step_count << " (t = " << w.t << " s): particle " << b.id_of[i] << " at ("
     << b.x[i].x() * 1e3 << ", " << b.x[i].y() * 1e3 << ", " << b.x[i].z() * 1e3 << ") mm ";
  switch (f) {
    case Fault::kNotFinite:
      os << "has a non-finite position or velocity; the integration blew up: reduce the time "
            "step (now "
         << dt << " s)";
      break;
    case Fault::kSpeed:
      os << "moves at " << b.v[i].norm()
         << " m/s, beyond health.max_speed_m_s = " << w.scene.health.max_speed_m_s
         << " m/s (runaway): reduce the time step (now " << dt << " s) or the wall speed";
      break;
    case Fault::kOverlap:
      os << "overlaps " << deepestContactOf(w, i) << " by " << overlap * 1e3
         << " mm = " << overlap / minor << " x the minor semi-axis, beyond ";
      if (w.overlap_limit_fraction == w.scene.health.max_overlap_fraction) {
        os << "health.max_overlap_fraction = " << w.overlap_limit_fraction
           << ": the contact is not resolved; reduce the time step (now " << dt
           << " s) or the wall speed, or widen the gap it is squeezed in";
      } else {
        os << "the bound for a pinch, guard.pinch_overlap_fraction = " << w.overlap_limit_fraction
           << " (now " << dt << " s steps)";
      }
      break;
    case Fault::kNone:
      break;
  }
  return os.str();
}

}  // namespace ustir::core
