// The Verlet pair list over spheres (a body's bounding sphere, or one
// sphere of a clump), built by neighbor/verlet_list.h, with the history
// each pair keeps between steps.
#pragma once

#include <cstdint>
#include <vector>

#include "core/dem/types.h"

namespace ustir::core {

// The normal history of a contact that has none (a new contact): no
// approach speed is near it (contact/contact_law.h, HertzNormal).
inline constexpr double kNewContact = -1e300;

// Sorted by (a, b) with a < b (a's body below b's).
struct PairList {
  std::vector<std::int32_t> a, b;
  std::vector<std::int32_t> first_offset;  // CSR by a: pairs of a are [off[a], off[a+1])
  std::vector<Vec3> delta_t;               // tangential history (m), if the law keeps one
  // Normal history (m/s): the approach speed the contact predicted for
  // itself at the last step, kNewContact for none (contact/contact_law.h,
  // HertzNormal). Kept by every law.
  std::vector<double> h_n;
  std::vector<double> d_n;            // the contact's signed overlap at the last step (m)
  std::vector<Vec3> warm_n;           // ellipsoid: last normal
  std::vector<std::uint8_t> warm_ok;  // ellipsoid: warm_n is valid
  std::vector<double> R_used;         // ellipsoid: R* in use (m), 0 = not touching
  // 1 while the pair's contact acts (its histories and R* may be set; it
  // may act from a gap, contact/contact_law.h); a pair apart and already
  // cleared is not written again.
  std::vector<std::uint8_t> touching;
  // Ellipsoid: the pair is proven apart while travel[a] + travel[b] stays
  // below this (m); see Bodies::travel.
  std::vector<double> apart_until;
};

// The contacts of one step's pair pass, in pair order (each pair range's
// from the index of its first pair on): the pair (touching_slots) and its
// overlap; and, built only for a failing step's message
// (step/health.h), the CSR by body of its contacts.
struct ContactList {
  std::vector<std::int32_t> touching_slots;
  std::vector<double> contact_overlap;  // delta_n (m); <= 0 where the law acts from a gap
  // CSR by body: its contacts in pair order; the contact c, or -c-1 when
  // the body is the pair's b.
  std::vector<std::int32_t> contact_offset, contact_slot;
  // Scratch of the CSR build: per range and body, counts then cursors.
  std::vector<std::int32_t> contact_fill;
};

}  // namespace ustir::core
