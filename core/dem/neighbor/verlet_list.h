// The Verlet list: every pair of spheres of different bodies whose gap is
// below the skin, found in the cell grid (neighbor/cell_grid.h), sorted by
// (a, b), with each pair's history carried over from the list before by
// its (a, b) key (through Bodies::sphere_was after a reorder).
#pragma once

#include <algorithm>
#include <array>
#include <memory>
#include <mutex>
#include <vector>

#include "core/dem/neighbor/cell_grid.h"
#include "core/dem/state/pair_list.h"
#include "core/dem/state/spheres.h"
#include "core/parallel/executor.h"

namespace ustir::core {

// kHistory: the law keeps a tangential history per pair.
template <typename Shape, bool kHistory>
class VerletList {
 public:
  // Builds the new list into `spare` (whose storage is reused: a rebuild
  // allocates nothing once the lists have reached their size) from the
  // grid over the centres sp.sx, carries the history of `pairs`, records
  // the centres as sp.sx_built, then swaps the two. Returns the pairs.
  std::size_t build(Executor& ex, const CellGrid& gr, Spheres& sp,
                    const std::vector<std::int32_t>& sphere_was, PairList& pairs, PairList& spare) {
    const std::size_t ns = sp.sx.size();
    const Eigen::Array3i& dims = gr.dims;
    // Two passes over spheres: count, then fill at fixed offsets, so the
    // list does not depend on how the range was split among threads. The
    // three cells of a row (dx = -1, 0, 1) are adjacent in cell order, so
    // each of the nine rows is one run of the copies.
    auto visit = [&](std::size_t s, auto&& emit) {
      if (gr.cell_of[s] < 0) return;
      const Eigen::Array3i c = gr.cellOf(sp.sx[s]);
      const Vec3 ps = sp.sx[s];
      const double rs = radiusOf<Shape>(sp, s);
      const std::int32_t bs = static_cast<std::int32_t>(bodyOf<Shape>(sp, s));
      const int cx0 = std::max(c[0] - 1, 0), cx1 = std::min(c[0] + 1, dims[0] - 1);
      for (int dz = -1; dz <= 1; ++dz) {
        const int cz = c[2] + dz;
        if (cz < 0 || cz >= dims[2]) continue;
        for (int dy = -1; dy <= 1; ++dy) {
          const int cy = c[1] + dy;
          if (cy < 0 || cy >= dims[1]) continue;
          const std::size_t row = gr.row(cy, cz);
          const std::size_t k0 =
              static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(cx0)]);
          const std::size_t k1 =
              static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(cx1) + 1]);
          for (std::size_t k = k0; k < k1; ++k) {
            // A body's spheres are consecutive, so "o > s, of another body"
            // is "o's body > s's body". Tested without a branch (most
            // tests fail, unpredictably); emit(o, hit) sees every test.
            const double cut = rs + gr.cell_reach[k];
            const bool hit =
                (gr.cell_body[k] > bs) & ((gr.cell_pos[k] - ps).squaredNorm() < cut * cut);
            emit(gr.items[k], hit);
          }
        }
      }
    };
    // The first pass finds each sphere's neighbours (into a chunk's list:
    // one short branch-free run per sphere, at most kScratch kept, a sphere
    // with more searched again) and counts them; the finds, placed at the
    // counts' offsets, are the new list's b column.
    std::vector<std::int32_t> count(ns + 1, 0);
    chunks_used_ = 0;
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      Chunk* chunk = nullptr;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (chunks_used_ == chunks_.size()) chunks_.push_back(std::make_unique<Chunk>());
        chunk = chunks_[chunks_used_++].get();
      }
      chunk->s0 = s0;
      std::vector<std::int32_t>& found = chunk->found;
      found.clear();
      // One slot more, written by every miss and by the hits past kScratch.
      std::array<std::int32_t, kScratch + 1> keep;
      for (std::size_t s = s0; s < s1; ++s) {
        std::int32_t n = 0;
        visit(s, [&](std::int32_t o, bool hit) {
          keep[static_cast<std::size_t>(std::min(n, static_cast<std::int32_t>(kScratch)))] = o;
          n += hit ? 1 : 0;
        });
        if (n <= static_cast<std::int32_t>(kScratch)) {
          found.insert(found.end(), keep.begin(), keep.begin() + n);
        } else {
          visit(s, [&](std::int32_t o, bool hit) {
            if (hit) found.push_back(o);
          });
        }
        count[s + 1] = n;
      }
    });
    for (std::size_t s = 0; s < ns; ++s) count[s + 1] += count[s];
    const std::size_t np = static_cast<std::size_t>(count[ns]);
    // What the carry below does not read (a and the outputs) moves over
    // from the current list instead of being held twice.
    PairList& nl = spare;
    nl.a = std::move(pairs.a);
    nl.a.resize(np);
    nl.b.resize(np);
    for (std::size_t c = 0; c < chunks_used_; ++c) {
      const Chunk& ch = *chunks_[c];
      std::copy(ch.found.begin(), ch.found.end(),
                nl.b.begin() + static_cast<std::ptrdiff_t>(count[ch.s0]));
    }
    nl.first_offset = count;
    // Sized here, set per sphere below, in parallel.
    if constexpr (kHistory) nl.delta_t.resize(np);
    nl.h_n.resize(np);
    nl.d_n.resize(np);
    if constexpr (Shape::kEllipsoid) {
      nl.warm_n.resize(np);
      nl.warm_ok.resize(np);
      nl.R_used.resize(np);
      nl.apart_until.resize(np);
    }
    nl.touching.resize(np);
    const bool have_old = pairs.first_offset.size() == ns + 1;
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      for (std::size_t s = s0; s < s1; ++s) {
        sp.sx_built[s] = sp.sx[s];
        const std::size_t k0 = static_cast<std::size_t>(count[s]);
        const std::size_t k = static_cast<std::size_t>(count[s + 1]);
        for (std::size_t i = k0; i < k; ++i) {
          if constexpr (kHistory) nl.delta_t[i].setZero();
          nl.h_n[i] = kNewContact;
          nl.d_n[i] = 0.0;
          if constexpr (Shape::kEllipsoid) {
            nl.warm_n[i] = Vec3::UnitX();
            nl.warm_ok[i] = 0;
            nl.R_used[i] = 0.0;
            nl.apart_until[i] = 0.0;
          }
          nl.touching[i] = 0;
        }
        std::fill(nl.a.begin() + static_cast<std::ptrdiff_t>(k0),
                  nl.a.begin() + static_cast<std::ptrdiff_t>(k), static_cast<std::int32_t>(s));
        std::sort(nl.b.begin() + static_cast<std::ptrdiff_t>(k0),
                  nl.b.begin() + static_cast<std::ptrdiff_t>(k));
        if (!have_old) continue;
        if (!sphere_was.empty()) {
          carryMoved(sp, sphere_was, pairs, nl, s, k0, k);
          continue;
        }
        // Carry history: both segments are sorted by b.
        std::size_t j = static_cast<std::size_t>(pairs.first_offset[s]);
        const std::size_t j1 = static_cast<std::size_t>(pairs.first_offset[s + 1]);
        for (std::size_t i = k0; i < k; ++i) {
          while (j < j1 && pairs.b[j] < nl.b[i]) ++j;
          if (j < j1 && pairs.b[j] == nl.b[i]) copyHistory(pairs, j, nl, i, false);
        }
      }
    });
    std::swap(pairs, spare);
    return np;
  }

  std::size_t scratchBytes() const {
    std::size_t bytes = 0;
    for (const auto& ch : chunks_) bytes += ch->found.capacity() * sizeof(std::int32_t);
    return bytes;
  }

 private:
  static constexpr std::size_t kScratch = 255;
  // The count pass's finds, per chunk of spheres in sphere order: in all,
  // the b column of the new list before its runs are sorted (storage kept
  // between rebuilds, about 4 bytes per pair).
  struct Chunk {
    std::size_t s0 = 0;
    std::vector<std::int32_t> found;
  };
  std::vector<std::unique_ptr<Chunk>> chunks_;
  std::size_t chunks_used_ = 0;
  std::mutex mutex_;

  // Pair i of nl takes the history of pair j of `from`; flip: the pair is
  // listed the other way round there (the tangential displacement and the
  // normal change sign; the normal history, an approach speed and an
  // overlap, does not).
  static void copyHistory(const PairList& from, std::size_t j, PairList& nl, std::size_t i,
                          bool flip) {
    nl.touching[i] = from.touching[j];
    if constexpr (kHistory) nl.delta_t[i] = flip ? Vec3(-from.delta_t[j]) : from.delta_t[j];
    nl.h_n[i] = from.h_n[j];
    nl.d_n[i] = from.d_n[j];
    if constexpr (Shape::kEllipsoid) {
      nl.warm_n[i] = flip ? Vec3(-from.warm_n[j]) : from.warm_n[j];
      nl.warm_ok[i] = from.warm_ok[j];
      nl.R_used[i] = from.R_used[j];
      nl.apart_until[i] = from.apart_until[j];
    }
  }

  // The history of sphere s's new pairs [k0, k) of nl, from the current
  // lists, which are in the slots before a reorder: there the pair is
  // listed from its lower body's side, which may be the other sphere's.
  static void carryMoved(const Spheres& sp, const std::vector<std::int32_t>& sphere_was,
                         const PairList& pairs, PairList& nl, std::size_t s, std::size_t k0,
                         std::size_t k) {
    const std::size_t s_was = static_cast<std::size_t>(sphere_was[s]);
    for (std::size_t i = k0; i < k; ++i) {
      std::size_t a = s_was,
                  b = static_cast<std::size_t>(sphere_was[static_cast<std::size_t>(nl.b[i])]);
      const bool flip = bodyOf<Shape>(sp, b) < bodyOf<Shape>(sp, a);
      if (flip) std::swap(a, b);
      const auto first = pairs.b.begin() + pairs.first_offset[a];
      const auto last = pairs.b.begin() + pairs.first_offset[a + 1];
      const auto it = std::lower_bound(first, last, static_cast<std::int32_t>(b));
      if (it == last || *it != static_cast<std::int32_t>(b)) continue;
      copyHistory(pairs, static_cast<std::size_t>(it - pairs.b.begin()), nl, i, flip);
    }
  }
};

}  // namespace ustir::core
