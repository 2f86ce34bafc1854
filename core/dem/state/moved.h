// What the drift saw of the spheres' displacements since the last rebuild
// of the lists (integrate/kick_drift.h writes it, neighbor/staleness.h
// reads it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace ustir::core {

// The two largest squared displacements (m^2) of spheres of different
// bodies: d1 the largest (body b1), d2 the largest of another body (b2).
// Values independent of the order of the adds.
struct Top2 {
  double d1 = 0.0, d2 = 0.0;
  std::size_t b1 = static_cast<std::size_t>(-1), b2 = static_cast<std::size_t>(-1);
  void add(double d, std::size_t b) {
    if (d > d1) {
      if (b != b1) {
        d2 = d1;
        b2 = b1;
      }
      d1 = d;
      b1 = b;
    } else if (d > d2 && b != b1) {
      d2 = d;
      b2 = b;
    }
  }
};

// The top two, and the spheres that moved more than half the skin, in no
// particular order (the drift's ranges merge theirs).
struct Moved {
  Top2 top;
  std::vector<std::int32_t> fast;
  void merge(const Moved& o) {
    top.add(o.top.d1, o.top.b1);
    top.add(o.top.d2, o.top.b2);
    fast.insert(fast.end(), o.fast.begin(), o.fast.end());
  }
};

}  // namespace ustir::core
