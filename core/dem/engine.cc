// The DEM step, compiled once per combination of shape model (sphere,
// multisphere clump, ellipsoid) and active contact terms (tangential friction
// on/off, rolling friction on/off). See engine.h for the stages.
#include "core/dem/engine.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <sstream>
#include <type_traits>

#include "core/dem/geometry/ellipsoid.h"
#include "core/dem/lanes.h"
#include "core/dem/rigid.h"

// The lanes:: vectors (32 bytes) of the contact kernel live in always
// inlined code and never cross a call; GCC still warns, at each call site
// of the lanes.h helpers, that passing them in a function not compiled for
// AVX changes the ABI.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Bytes held by vectors (their capacity), for the memory report.
template <typename... V>
std::size_t capacityBytes(const V&... v) {
  return ((v.capacity() * sizeof(typename V::value_type)) + ... + 0);
}

// Free rotation of a rigid body over dt by the symmetric splitting
// x(dt/2) y(dt/2) z(dt) y(dt/2) x(dt/2) of Dullweber, Leimkuhler & McLachlan
// (J. Chem. Phys. 107, 5840, 1997), each factor an exact rotation about one
// body axis: L_b,k stays, the other two components of the body-frame angular
// momentum L_b (kg m^2/s) turn by -theta, theta = tau L_b,k / I_k. It is
// symplectic and time-reversible: |L| is conserved to round-off and the
// energy error stays bounded, O(dt^2).
// inv_I: the inverse principal moments (1/(kg m^2)).
inline void freeRotation(Quat& q, Vec3& Lb, const Vec3& inv_I, double dt) {
  double* qc = q.coeffs().data();
  double* lb = Lb.data();
  rigid::turnAbout<0>(qc, lb, inv_I[0], 0.5 * dt);
  rigid::turnAbout<1>(qc, lb, inv_I[1], 0.5 * dt);
  rigid::turnAbout<2>(qc, lb, inv_I[2], dt);
  rigid::turnAbout<1>(qc, lb, inv_I[1], 0.5 * dt);
  rigid::turnAbout<0>(qc, lb, inv_I[0], 0.5 * dt);
  q.normalize();
}

struct SpherePolicy {
  static constexpr bool kRotates = false;  // isotropic: no orientation needed
  static constexpr bool kEllipsoid = false;
  static constexpr const char* kName = "sphere";
};
struct ClumpPolicy {
  static constexpr bool kRotates = true;
  static constexpr bool kEllipsoid = false;
  static constexpr const char* kName = "multisphere";
};
struct EllipsoidPolicy {
  static constexpr bool kRotates = true;
  static constexpr bool kEllipsoid = true;
  static constexpr const char* kName = "ellipsoid";
};

// Every cache line that *p may lie on, not only its first byte's: a
// 3-vector (24 bytes) straddles two lines in a quarter of the slots, and
// the second line then missed as the first would have.
template <int kWrite = 0, typename T>
[[gnu::always_inline]] inline void prefetchLines(const T* p) {
  const char* c = reinterpret_cast<const char*>(p);
  for (std::size_t o = 0; o < sizeof(T); o += 64) __builtin_prefetch(c + o, kWrite);
  __builtin_prefetch(c + sizeof(T) - 1, kWrite);
}

// On an ellipsoid the curvature at the contact changes as the bodies turn,
// and a Hertz force 4/3 E* sqrt(R*) delta^(3/2) with a varying R* is not
// conservative: a tip-to-tip impact whose contact slides off the tip (R*
// growing) came out with 2-4% more energy than it went in with. So R* is
// taken at first touch and held for the life of the contact. The elastic
// normal force is then -dU/d(delta) of U = 8/15 E* sqrt(R*) delta^(5/2),
// and delta (the minimum translation distance) has gradient n with respect
// to a body's position and r_c x n with respect to its rotation (envelope
// theorem on f(n)), so force and torque derive from U: no contact gains
// energy. (Letting R* only decrease is passive too, but a resting pile then
// ratchets softer with every small rocking and sinks: 39 um in 1e5 steps
// against 6.5 um with R* held, tests/physics/rest_test.cc.) Spheres and
// clumps have constant R* anyway.
inline double contactRadius(double& R_used, double R_now) {
  if (!(R_used > 0.0)) R_used = R_now;
  return R_used;
}

// Whether p lies outside the box [lo, hi] (a NaN coordinate counts as inside
// here; the health check catches it).
inline bool outside(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  return p.x() < lo.x() || p.y() < lo.y() || p.z() < lo.z() || p.x() > hi.x() || p.y() > hi.y() ||
         p.z() > hi.z();
}

// Health flags, by priority.
enum class Fault : std::uint8_t { kNone, kNotFinite, kSpeed, kOverlap };

template <typename Shape, typename Law>
class Engine final : public EngineBase {
 public:
  explicit Engine(const SceneDef& s) : EngineBase(s) {}

  std::string description() const override {
    std::string d = std::string(Shape::kName) + " + hertz";
    d += Tangential::kNeedsHistory ? " + mindlin" : "";
    d += Rolling::kActive ? " + rolling" : "";
    return d;
  }

  std::size_t bodyScratchBytes() const override {
    std::size_t bytes =
        capacityBytes(wall_scratch, grid.start, grid.items, cell_of, cell_pos, cell_reach,
                      cell_body, since_rebuild.fast, body_work, body_shared, sphere_far, far_marked,
                      fast_near, fast_unlisted, fast_slot);
    return bytes;
  }
  std::size_t pairScratchBytes() const override {
    std::size_t bytes = 0;
    for (const auto& ch : nb_chunks) bytes += ch->found.capacity() * sizeof(std::int32_t);
    for (const Deferred& d : deferred) bytes += d.capacity() * sizeof(BodySum);
    for (const auto& next : wall_touched_next) bytes += capacityBytes(next);
    return bytes;
  }

  Status step(Executor& ex, std::int64_t steps, const std::atomic<bool>* cancel) override {
    if (restored) {  // checkpoint: same lists, derived quantities anew
      updateDerived(ex);
      // The grid is the rebuild's, a function of the centres then; the
      // wall bins are the walls' (listsStale searches both).
      if (pairs.first_offset.size() == sx.size() + 1) buildGrid(sx_built);
      binWalls(wallBinCut());
      forgetFastNear();
      restored = false;
    }
    if (!primed) {
      reorderBodies();
      updateDerived(ex);
      rebuild(ex);
      if (Status s = computeForces(ex, /*kick=*/false); !s.ok()) return s;
      primed = true;
    }
    for (std::int64_t n = 0; n < steps; ++n) {
      if (cancel && (n & 63) == 0 && cancel->load(std::memory_order_relaxed))
        return Error{Error::Kind::kCancelled, "cancelled"};
      kickDrift(ex);
      t += dt;
      ++step_count;
      for (std::size_t w = 0; w < wall_angle.size(); ++w) {
        wall_angle[w] += wall_omega[w] * dt;
        wall_turned[w] += std::abs(wall_omega[w]) * dt;
        wall_frame[w] = wallFrame(scene.walls[w], wall_angle[w]);
      }
      // On a schedule of steps, not at the rebuilds: the order decides the
      // order of each body's sums, and so must not depend on the skin.
      if (scene.reorder_steps > 0 && step_count % scene.reorder_steps == 0) reorderBodies();
      if (need_rebuild || listsStale()) rebuild(ex);
      if (Status s = computeForces(ex, /*kick=*/true); !s.ok()) return s;
    }
    return okStatus();
  }

 private:
  using Tangential = typename Law::TangentialModel;
  using Rolling = typename Law::RollingModel;

  // A contact's sums for a shared body (addToBody), kept for the body's
  // own range: the force (N), its torque about the body's centre (N m),
  // the elastic normal force (N), the rolling torque's lever (m) and the
  // overlap (m).
  struct BodySum {
    std::int32_t body;
    Vec3 fp, torque;
    double F_n, lever, overlap;
  };
  using Deferred = std::vector<BodySum>;
  std::vector<Deferred> deferred;  // per pair range, in pair order
  // Per body: 1 when the pairs of an earlier range than its own reach it
  // (balanceLoops).
  std::vector<std::uint8_t> body_shared;

  // Rebuild scratch: neighbours and near walls found by the counting pass.
  static constexpr std::size_t kScratch = 255, kWallScratch = 8;
  // The count pass's finds, per chunk of spheres in sphere order: in all,
  // the b column of the new list before its runs are sorted (storage kept
  // between rebuilds, about 4 bytes per pair).
  struct NbChunk {
    std::size_t s0 = 0;
    std::vector<std::int32_t> found;
  };
  std::vector<std::unique_ptr<NbChunk>> nb_chunks;
  std::size_t nb_chunks_used = 0;
  std::mutex nb_mutex;
  std::vector<std::int16_t> wall_scratch;
  // The last rebuild's cell grid over the live spheres (CSR by cell of
  // sphere indices), kept until the next: the staleness test searches it.
  struct Grid {
    Vec3 lo = Vec3::Zero();
    Eigen::Array3d inv_cell = Eigen::Array3d::Zero();
    Eigen::Array3i dims = Eigen::Array3i::Ones();
    std::vector<std::int32_t> start, items;
    // The cell of p, clamped to the grid (spheres beyond it lie in the
    // border cells), so cellOf is monotone in each coordinate.
    Eigen::Array3i cellOf(const Vec3& p) const {
      Eigen::Array3i c = ((p - lo).array() * inv_cell).floor().cast<int>();
      return c.max(0).min(dims - 1);
    }
    std::size_t row(int cy, int cz) const {
      return static_cast<std::size_t>((cz * dims[1] + cy) * dims[0]);
    }
  };
  Grid grid;
  std::vector<std::int32_t> cell_of;  // per sphere: its cell, -1 if lost
  // The live spheres in grid order, as at the rebuild: centre, reach
  // (radius + skin) and body.
  std::vector<Vec3> cell_pos;
  std::vector<double> cell_reach;
  std::vector<std::int32_t> cell_body;
  // The two largest squared displacements (m^2) of spheres of different
  // bodies since the rebuild: d1 the largest (body b1), d2 the largest of
  // another body (b2). Values independent of the order of the adds.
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
  // What kickDrift saw of the spheres' displacements since the rebuild,
  // for listsStale: the top two, and the spheres that moved more than half
  // the skin, in no particular order (kickDrift's ranges merge theirs).
  struct Moved {
    Top2 top;
    std::vector<std::int32_t> fast;
    void merge(const Moved& o) {
      top.add(o.top.d1, o.top.b1);
      top.add(o.top.d2, o.top.b2);
      fast.insert(fast.end(), o.fast.begin(), o.fast.end());
    }
  };
  Moved since_rebuild;
  std::mutex moved_mutex;
  // Per sphere: 1 if it is in since_rebuild.fast (far_marked: those set),
  // so that bladeMayTouch knows a sphere within half the skin of its
  // centre at the rebuild from one byte, without reading that centre (at
  // 50,000 grains, 6 MB a step that the per-body pass read only for this).
  std::vector<std::uint8_t> sphere_far;
  std::vector<std::int32_t> far_marked;
  void markFar() {
    if (sphere_far.size() != sx.size()) {
      sphere_far.assign(sx.size(), 0);
      far_marked.clear();
    }
    for (const std::int32_t s : far_marked) sphere_far[static_cast<std::size_t>(s)] = 0;
    far_marked = since_rebuild.fast;
    for (const std::int32_t s : far_marked) sphere_far[static_cast<std::size_t>(s)] = 1;
  }

  // The pair pass's and the per-body pass's ranges, one per thread, cut
  // to about equal work at each rebuild (see balanceLoops): pair range r is
  // the pairs listed under the spheres of owned range r of the bodies.
  std::vector<std::size_t> pair_split, owned_split, body_split;
  std::vector<std::size_t> range_touching_end;  // per pair range: its touching slots' end
  std::vector<std::int32_t> body_work;

  // What the per-body pass found in each of its ranges: counts, the
  // deepest overlap (m) and the first faulting body.
  struct RangeSummary {
    std::size_t wall_contacts = 0;
    double worst = 0.0;
    Fault fault = Fault::kNone;
    std::size_t fault_body = 0;
    double fault_overlap = 0.0;
  };
  std::vector<RangeSummary> range_summary;

  // Orientation-dependent quantities and sphere centres from (x, q).
  void updateDerived(Executor& ex) {
    const std::size_t nb = x.size();
    const std::size_t ns = nb * static_cast<std::size_t>(n_sub);
    sx.resize(ns);
    if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
      // Tables, so the pair loop does no integer division.
      sphere_body.resize(ns);
      inv_spheres_per_body = 1.0 / static_cast<double>(n_sub);
      sphere_radius.resize(ns);
      for (std::size_t s = 0; s < ns; ++s) {
        sphere_body[s] = static_cast<std::int32_t>(s / static_cast<std::size_t>(n_sub));
        sphere_radius[s] = sub_radius[s % static_cast<std::size_t>(n_sub)];
      }
    }
    ex.parallelFor(nb, [&](std::size_t b0, std::size_t b1) {
      for (std::size_t i = b0; i < b1; ++i) derivedOf(i);
    });
  }

  inline void derivedOf(std::size_t i) {
    if constexpr (Shape::kEllipsoid) {
      rigid::rotationAndSpin(q[i].coeffs().data(), L[i].data(), inertia.data(), R[i].data(),
                             omega[i].data());
      M[i] = R[i] * scene.semi_axes.cwiseAbs2().asDiagonal() * R[i].transpose();
      sx[i] = x[i];
    } else if constexpr (Shape::kRotates) {
      double Rc[9];
      rigid::rotationAndSpin(q[i].coeffs().data(), L[i].data(), inertia.data(), Rc,
                             omega[i].data());
      placeSpheres(x[i].data(), Rc, sx[i * spheresPerBody()].data(), 0,
                   [](std::size_t, const double*) {});
    } else {
      omega[i] = L[i] / inertia.x();
      sx[i] = x[i];
    }
  }

  // Stage 1: first half kick and drift.
  void kickDrift(Executor& ex) {
    const double h = 0.5 * dt;
    const Vec3 g = scene.gravity;
    const double inv_m = 1.0 / mass;
    const Vec3 lo = scene.domain_min, hi = scene.domain_max;
    const Vec3 inv_inertia = inertia.cwiseInverse();
    const double inv_inertia_sum = inv_inertia.sum();
    std::atomic<bool> any_lost{false};
    rigid::TopStep top;
    top.dt = dt;
    top.h = h;
    top.inv_m = inv_m;
    for (int c = 0; c < 3; ++c) {
      top.g[c] = g[c];
      top.I[c] = inertia[c];
      top.inv_I[c] = inv_inertia[c];
    }
    since_rebuild.top = Top2{};
    since_rebuild.fast.clear();
    ex.parallelFor(x.size(), [&](std::size_t b0, std::size_t b1) {
      bool local_lost = false;
      Moved seen;
      std::size_t i0 = b0;
      if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
        if (symmetric_top) {
#if USTIR_HAVE_LANES
          if (contactKernel() == ContactKernel::kAvx2)
            i0 = kickDriftTopsAvx2(top, b0, b1, lo, hi, local_lost, seen);
#endif
          for (; i0 < b1; ++i0)
            if (!lost[i0]) kickDriftTopOf(top, i0, lo, hi, local_lost, seen);
        }
      }
      for (std::size_t i = i0; i < b1; ++i) {
        if (lost[i]) continue;
        v[i] += (sums[i].F * inv_m + g) * h;
        L[i] += sums[i].T * h;
        x[i] += v[i] * dt;
        if constexpr (Shape::kRotates) {
          Vec3 Lb;
          if constexpr (Shape::kEllipsoid) {
            Lb = R[i].transpose() * L[i];
          } else {
            Lb = clumpRotation(i).transpose() * L[i];
          }
          if constexpr (Shape::kEllipsoid) {
            // The splitting's five factors turn by at most |L| dt/(2 I_k),
            // |L| dt/(2 I_k), ... : in all at most |L| dt sum_k 1/I_k (rad);
            // the symmetric top's two by |L| dt / I_t and
            // |L_x| |1/I_x - 1/I_t| dt, again at most that.
            travel[i] += (v[i].norm() + bound_radius * Lb.norm() * inv_inertia_sum) * dt;
          }
          if (symmetric_top) {
            rigid::freeRotationSymmetric(q[i].coeffs().data(), Lb.data(), inv_inertia.data(), dt);
          } else {
            freeRotation(q[i], Lb, inv_inertia, dt);
          }
        }
        if (outside(x[i], lo, hi)) local_lost = true;
        derivedOf(i);
        noteMoved(i, seen);
      }
      if (local_lost) any_lost.store(true, std::memory_order_relaxed);
      // Merging top-2 lists is order-independent: deterministic.
      std::lock_guard<std::mutex> lock(moved_mutex);
      since_rebuild.merge(seen);
    });
    markFar();
    if (any_lost.load()) {
      for (std::size_t i = 0; i < x.size(); ++i) {
        if (lost[i]) continue;
        if (outside(x[i], lo, hi)) {
          lost[i] = 1;
          ++lost_count;
          v[i].setZero();
          L[i].setZero();
          omega[i].setZero();
          sums[i].F.setZero();
          sums[i].T.setZero();
          need_rebuild = true;
        }
      }
    }
  }

  // Clump sphere centres from the body's centre x and rotation R (column
  // by column; T = double, one body, or lanes::V, four): the spheres lie on
  // the body x axis (EngineBase), so R times an offset is R's first column
  // times its length, without the zero terms. Sphere k goes to
  // s + k * 3 + l * stride doubles for lane l; seen(k, centre) sees each.
  template <typename T, typename Seen>
  [[gnu::always_inline]] inline void placeSpheres(const T* xc, const T* Rc, double* s,
                                                  std::size_t stride, Seen&& seen) const {
    for (std::size_t k = 0; k < spheresPerBody(); ++k) {
      const double off = sub_offset[k].x();
      const T p[3] = {xc[0] + off * Rc[0], xc[1] + off * Rc[1], xc[2] + off * Rc[2]};
      seen(k, p);
      if constexpr (std::is_same_v<T, double>) {
        for (int c = 0; c < 3; ++c) s[3 * k + static_cast<std::size_t>(c)] = p[c];
      } else {
#if USTIR_HAVE_LANES
        lanes::storeRecords<3>(p, s + 3 * k, stride);
#endif
      }
    }
  }

  // Adds the displacements of body i's spheres since the rebuild to m.
  inline void noteMoved(std::size_t i, Moved& m) const {
    const double half_skin2 = 0.25 * skin * skin;
    const std::size_t per = spheresPerBody();
    for (std::size_t s = i * per; s < (i + 1) * per; ++s) {
      const double d2 = (sx[s] - sx_built[s]).squaredNorm();
      m.top.add(d2, i);
      if (d2 > half_skin2) [[unlikely]]
        m.fast.push_back(static_cast<std::int32_t>(s));
    }
  }

  // Clump i's rotation, from its q: the same function of q that derivedOf
  // and stage 1 take it by, so the same bits (not kept per body: at 50,000
  // grains 3.6 MB that stage 1 read and wrote each step).
  inline Mat3 clumpRotation(std::size_t i) const {
    Mat3 Rc;
    rigid::rotationMatrix(q[i].coeffs().data(), Rc.data());
    return Rc;
  }

  // Stage 1 of clump i, a symmetric top (rigid::kickDriftTop).
  inline void kickDriftTopOf(const rigid::TopStep& top, std::size_t i, const Vec3& lo,
                             const Vec3& hi, bool& any_outside, Moved& m) {
    double Rc[9];
    rigid::rotationMatrix(q[i].coeffs().data(), Rc);
    rigid::kickDriftTop(top, sums[i].F.data(), sums[i].T.data(), x[i].data(), v[i].data(),
                        L[i].data(), q[i].coeffs().data(), Rc, omega[i].data());
    placeSpheres(x[i].data(), Rc, sx[i * spheresPerBody()].data(), 0,
                 [](std::size_t, const double*) {});
    if (outside(x[i], lo, hi)) any_outside = true;
    noteMoved(i, m);
  }

#if USTIR_HAVE_LANES
  // The same for the clumps of [b0, b1), four at a time, in AVX2 lanes
  // (the same operations as kickDriftTopOf, so the same state bit for
  // bit); four with a lost one among them go one at a time. Returns where
  // it stopped (the last zero to three are the caller's).
  [[gnu::target("avx2")]] std::size_t kickDriftTopsAvx2(const rigid::TopStep& top, std::size_t b0,
                                                        std::size_t b1, const Vec3& lo,
                                                        const Vec3& hi, bool& any_outside,
                                                        Moved& m) {
    using lanes::V;
    constexpr std::size_t kW = lanes::kWidth;
    const std::size_t per = spheresPerBody(), per_s = 3 * per;
    const double half_skin2 = 0.25 * skin * skin;
    std::size_t i = b0;
    for (; i + kW <= b1; i += kW) {
      if (lost[i] | lost[i + 1] | lost[i + 2] | lost[i + 3]) {
        for (std::size_t j = i; j < i + kW; ++j)
          if (!lost[j]) kickDriftTopOf(top, j, lo, hi, any_outside, m);
        continue;
      }
      V f[3], tq[3], xl[3], vl[3], Ll[3], ql[4], Rl[9], wl[3];
      lanes::loadRecords<3>(sums[i].F.data(), kSumsStride, f);
      lanes::loadRecords<3>(sums[i].T.data(), kSumsStride, tq);
      lanes::loadRecords<3>(x[i].data(), 3, xl);
      lanes::loadRecords<3>(v[i].data(), 3, vl);
      lanes::loadRecords<3>(L[i].data(), 3, Ll);
      lanes::loadRecords<4>(q[i].coeffs().data(), 4, ql);
      rigid::rotationMatrix(ql, Rl);
      rigid::kickDriftTop(top, f, tq, xl, vl, Ll, ql, Rl, wl);
      lanes::storeRecords<3>(xl, x[i].data(), 3);
      lanes::storeRecords<3>(vl, v[i].data(), 3);
      lanes::storeRecords<3>(Ll, L[i].data(), 3);
      lanes::storeRecords<4>(ql, q[i].coeffs().data(), 4);
      lanes::storeRecords<3>(wl, omega[i].data(), 3);
      // noteMoved's tests, on the largest displacement of each body (the
      // top two do not depend on which of a body's spheres is added).
      V worst = V{};
      const double* built = sx_built[i * per].data();
      placeSpheres(xl, Rl, sx[i * per].data(), per_s, [&](std::size_t k, const V* p) {
        V b[3];
        lanes::loadRecords<3>(built + 3 * k, per_s, b);
        const V dx = p[0] - b[0], dy = p[1] - b[1], dz = p[2] - b[2];
        const V d2 = (dx * dx + dy * dy) + dz * dz;
        worst = d2 > worst ? d2 : worst;
        if (const int fast = lanes::signMask(d2 > half_skin2)) [[unlikely]]
          for (std::size_t l = 0; l < kW; ++l)
            if ((fast >> l) & 1) m.fast.push_back(static_cast<std::int32_t>((i + l) * per + k));
      });
      for (std::size_t l = 0; l < kW; ++l) m.top.add(worst[l], i + l);
      for (std::size_t j = i; j < i + kW; ++j)
        if (outside(x[j], lo, hi)) any_outside = true;
    }
    return i;
  }
#endif

  // Whether the lists may have gone stale. A pair of spheres of different
  // bodies is listed when its gap at the rebuild was below the skin, and
  // its gap has shrunk since by at most the sum of the two displacements;
  // a sphere's gap to a wall whose candidate it is not, by at most its own.
  // So the lists hold while
  //  - the two largest displacements of spheres of different bodies sum to
  //    less than the skin, or else no unlisted pair of spheres touches now,
  //    and
  //  - every displacement is within the skin, or else no sphere that moved
  //    farther touches a wall whose candidate it is not.
  // The searches look only at the spheres that moved more than half the
  // skin (a pair of two others cannot have closed its gap), and the second
  // only at those beyond the skin: at a stirred bed's rebuilds, the
  // largest displacements are of a few grains thrown by the blades (or
  // spun: a clump's end spheres), through open space, while the bed has
  // moved far less. Rebuilding as soon as one sphere passed the skin came
  // every 36 steps on the reference multisphere:5 bed, 16% of the step
  // (bench/engine_throughput). A pair or wall contact the pair pass would
  // find touching is listed, so forces and state do not depend on when the
  // lists are rebuilt
  // (Invariant.SkinDecidesWhenListsAreRebuiltNotWhichContactsAct). The
  // displacements are taken by kickDrift as it places the spheres
  // (since_rebuild), rather than in a pass of their own over the centres
  // now and at the rebuild (3% of a multisphere:5 step).
  bool listsStale() {
    const double d_max = std::sqrt(since_rebuild.top.d1);
    if (d_max + std::sqrt(since_rebuild.top.d2) <= skin) return false;
    // The pair search widens with d_max (its volume as the cube), and
    // past a few hundred fast spheres it costs about as much as a
    // rebuild's share of the steps in between.
    if (d_max > kOvershootSkins * skin) return true;
    if (since_rebuild.fast.size() > 64 + sx.size() / 64) return true;
    return unlistedPairTouches(d_max) || unlistedWallTouches();
  }
  static constexpr double kOvershootSkins = 4.0;

  // Whether a sphere that has moved more than the skin since the rebuild
  // may touch a wall whose candidate it is not: wallDistanceBound, a lower
  // bound on the distance, below its radius (the rebuild lists a wall
  // while it is below radius + skin). Only the walls of the sphere's z bin
  // (wall_bins, binned with a cut of at least its radius), so a long
  // tank's far blades cost nothing here either.
  bool unlistedWallTouches() const {
    const double skin2 = skin * skin;
    for (const std::int32_t f : since_rebuild.fast) {
      const std::size_t s = static_cast<std::size_t>(f);
      if (cell_of[s] < 0 || !((sx[s] - sx_built[s]).squaredNorm() > skin2)) continue;
      for (const std::int16_t w16 : wall_bins.near(sx[s].z())) {
        const std::size_t w = static_cast<std::size_t>(w16);
        bool listed = false;
        for (std::int32_t k = cands.offset[s]; k < cands.offset[s + 1]; ++k)
          listed |= static_cast<std::size_t>(cands.wall[static_cast<std::size_t>(k)]) == w;
        if (!listed && wallDistanceBound(scene.walls[w], sx[s]) < radiusOf(s)) return true;
      }
    }
    return false;
  }

  // Whether a pair not in the lists, of a sphere in since_rebuild.fast and one of
  // another body, may touch now: the pair pass's own test, on pairs the
  // rebuild's own test did not list. A sphere o that now touches fast
  // sphere s was, at the rebuild, within reach = r_s + r_o + d_s + d_o <=
  // r_s + rmax + d_s + d_max of s, so only the spheres whose centres at
  // the rebuild lie that near s's can.
  //
  // Which spheres those are, and which of them are listed, is a matter of
  // the centres at the rebuild alone, so each fast sphere's unlisted ones
  // within a somewhat wider reach (kSearchMargin skins more) are found in
  // the grid once and kept (fast_near) until s's reach outgrows it or the
  // next rebuild; each step then tests only those. Searching the grid
  // around every fast sphere at every step was 3.4% of the 50,000-grain
  // multisphere:5 step (perf), 2.8x its share at 5000 grains: the lists
  // live longer there, so more spheres are fast.
  bool unlistedPairTouches(double d_max) {
    const double rmax = *std::max_element(sub_radius.begin(), sub_radius.end());
    if (fast_slot.size() != sx.size()) forgetFastNear();
    for (const std::int32_t f : since_rebuild.fast) {
      const std::size_t s = static_cast<std::size_t>(f);
      // Widened by far more than the round-off of the sum.
      const double reach =
          (radiusOf(s) + rmax + (sx[s] - sx_built[s]).norm() + d_max) * (1.0 + 1e-9);
      std::int32_t slot = fast_slot[s];
      if (slot < 0 || fast_near[static_cast<std::size_t>(slot)].reach < reach) {
        slot = static_cast<std::int32_t>(fast_near.size());
        fast_slot[s] = slot;
        fast_near.push_back(nearUnlisted(s, reach + kSearchMargin * skin));
      }
      const FastNear& near = fast_near[static_cast<std::size_t>(slot)];
      for (std::int32_t k = near.begin; k < near.end; ++k) {
        const std::size_t o = static_cast<std::size_t>(fast_unlisted[static_cast<std::size_t>(k)]);
        if (mayTouch(std::min(s, o), std::max(s, o))) return true;
      }
    }
    return false;
  }
  static constexpr double kSearchMargin = 0.5;

  // Fast sphere s's search (unlistedPairTouches): the spheres of other
  // bodies whose centres at the rebuild lie within reach (m) of s's, not
  // listed with s, in fast_unlisted[begin, end).
  struct FastNear {
    double reach;
    std::int32_t sphere, begin, end;
  };
  std::vector<FastNear> fast_near;          // in the order they were made
  std::vector<std::int32_t> fast_unlisted;  // their spheres
  std::vector<std::int32_t> fast_slot;      // per sphere: its latest in fast_near, or -1
  void forgetFastNear() {
    if (fast_slot.size() != sx.size()) {
      fast_slot.assign(sx.size(), -1);
    } else {
      for (const FastNear& n : fast_near) fast_slot[static_cast<std::size_t>(n.sphere)] = -1;
    }
    fast_near.clear();
    fast_unlisted.clear();
  }
  // Finds them in the rebuild's grid (in the cells of the box of
  // half-width reach about s's centre then) and appends them.
  FastNear nearUnlisted(std::size_t s, double reach) {
    const Grid& gr = grid;
    const Vec3 p0 = sx_built[s];
    const double rs = radiusOf(s), rs_skin = rs + skin;
    const std::int32_t bs = static_cast<std::int32_t>(bodyOf(s));
    FastNear out{reach, static_cast<std::int32_t>(s),
                 static_cast<std::int32_t>(fast_unlisted.size()), 0};
    const Eigen::Array3i c0 = gr.cellOf(p0 - Vec3::Constant(reach));
    const Eigen::Array3i c1 = gr.cellOf(p0 + Vec3::Constant(reach));
    for (int cz = c0[2]; cz <= c1[2]; ++cz)
      for (int cy = c0[1]; cy <= c1[1]; ++cy) {
        const std::size_t row = gr.row(cy, cz);
        const std::size_t k0 =
            static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(c0[0])]);
        const std::size_t k1 =
            static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(c1[0]) + 1]);
        for (std::size_t k = k0; k < k1; ++k) {
          const std::int32_t bo = cell_body[k];
          if (bo == bs) continue;
          const double d2 = (cell_pos[k] - p0).squaredNorm();
          if (!(d2 <= reach * reach)) continue;  // cannot touch s (see above)
          const std::size_t o = static_cast<std::size_t>(gr.items[k]);
          // Listed or not, by the rebuild's test from the lower body's side.
          bool listed;
          if (bs < bo) {
            const double cut = rs + cell_reach[k];
            listed = (cell_pos[k] - p0).squaredNorm() < cut * cut;
          } else {
            const double cut = radiusOf(o) + rs_skin;
            listed = (p0 - cell_pos[k]).squaredNorm() < cut * cut;
          }
          if (!listed) fast_unlisted.push_back(static_cast<std::int32_t>(o));
        }
      }
    out.end = static_cast<std::int32_t>(fast_unlisted.size());
    return out;
  }

  // The pair pass's first test: false when spheres sa < sb (or the
  // ellipsoids' bounding spheres) are apart now.
  inline bool mayTouch(std::size_t sa, std::size_t sb) const {
    if constexpr (Shape::kEllipsoid) {
      return (x[sb] - x[sa]).squaredNorm() < 4.0 * bound_radius * bound_radius;
    } else {
      const double rr = radiusOf(sa) + radiusOf(sb);
      return (sx[sb] - sx[sa]).squaredNorm() < rr * rr;
    }
  }

  double inv_spheres_per_body = 1.0;  // clumps: 1 / n_sub (updateDerived)
  inline std::size_t bodyOf(std::size_t s) const {
    if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
      return static_cast<std::size_t>(sphere_body[s]);
    } else {
      return s;
    }
  }
  // Spheres per body: body i's are [i * per, (i + 1) * per).
  inline std::size_t spheresPerBody() const {
    return static_cast<std::size_t>(Shape::kRotates && !Shape::kEllipsoid ? n_sub : 1);
  }
  inline double radiusOf(std::size_t s) const {
    if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
      return sphere_radius[s];
    } else {
      return sub_radius[0];
    }
  }

  // The cell grid over the live spheres centred at pos (ns of them): it
  // spans their bounding box (not the domain, which may be far larger),
  // with cells of at least 2 rmax + skin and at most about 2 cells per
  // sphere; fills grid, cell_of and the copies in grid order.
  void buildGrid(const std::vector<Vec3>& pos) {
    const std::size_t ns = pos.size();
    const double rmax = *std::max_element(sub_radius.begin(), sub_radius.end());
    Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
    for (std::size_t s = 0; s < ns; ++s) {
      if (lost[bodyOf(s)]) continue;
      lo = lo.cwiseMin(pos[s]);
      hi = hi.cwiseMax(pos[s]);
    }
    if (!(lo.array() <= hi.array()).all()) lo = hi = Vec3::Zero();
    double cell = 2.0 * rmax + skin;
    const Vec3 extent = (hi - lo).cwiseMax(cell);
    while ((extent / cell).prod() > 2.0 * static_cast<double>(ns) + 64.0) cell *= 1.26;
    Grid& gr = grid;
    gr.lo = lo;
    for (int k = 0; k < 3; ++k)
      gr.dims[k] = std::max(1, static_cast<int>(std::floor(extent[k] / cell)));
    gr.inv_cell = gr.dims.template cast<double>() / extent.array();
    const std::size_t ncell = static_cast<std::size_t>(gr.dims.prod());
    gr.start.assign(ncell + 1, 0);
    gr.items.resize(ns);
    cell_of.resize(ns);
    for (std::size_t s = 0; s < ns; ++s) {
      if (lost[bodyOf(s)]) {
        cell_of[s] = -1;
        continue;
      }
      const Eigen::Array3i c = gr.cellOf(pos[s]);
      cell_of[s] = static_cast<std::int32_t>(gr.row(c[1], c[2])) + c[0];
      ++gr.start[static_cast<std::size_t>(cell_of[s]) + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) gr.start[c + 1] += gr.start[c];
    {
      std::vector<std::int32_t> fill(gr.start.begin(), gr.start.end() - 1);
      for (std::size_t s = 0; s < ns; ++s)
        if (cell_of[s] >= 0)
          gr.items[static_cast<std::size_t>(fill[cell_of[s]]++)] = static_cast<std::int32_t>(s);
    }
    // What the search reads of each sphere, copied in cell order so that a
    // row of cells is read front to back: centre, reach (radius + skin) and
    // body.
    const std::size_t n_live = static_cast<std::size_t>(gr.start[ncell]);
    cell_pos.resize(n_live);
    cell_reach.resize(n_live);
    cell_body.resize(n_live);
    for (std::size_t k = 0; k < n_live; ++k) {
      const std::size_t o = static_cast<std::size_t>(gr.items[k]);
      cell_pos[k] = pos[o];
      cell_reach[k] = radiusOf(o) + skin;
      cell_body[k] = static_cast<std::int32_t>(bodyOf(o));
    }
  }

  // The low 21 bits of v, spread to every third bit.
  static std::uint64_t spreadBits(std::uint64_t v) {
    v &= 0x1fffffULL;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  }

  // v[k * per + j] = old v[from[k] * per + j]; vectors not (yet) sized for
  // the bodies are left alone.
  template <typename T>
  static void permute(std::vector<T>& v, const std::vector<std::int32_t>& from, std::size_t per) {
    if (v.size() != from.size() * per) return;
    std::vector<T> out(v.size());
    for (std::size_t k = 0; k < from.size(); ++k)
      std::copy_n(v.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(from[k]) * per),
                  per, out.begin() + static_cast<std::ptrdiff_t>(k * per));
    v.swap(out);
  }

  // Bodies sorted along a Morton (Z-order) curve through their centres, so
  // that a body's neighbours sit near it in memory: the pair pass and the
  // per-body pass then read a few nearby stretches of the arrays rather than all
  // of them (a stirred bed loses the pour's order within a few
  // revolutions, and at 50,000 grains the arrays outgrow the caches). Ties
  // and lost bodies (last) in slot order: a function of the state alone.
  // The lists stay in the old slots until the rebuild this forces
  // (sphere_was maps them). At the first step and every
  // scene.reorder_steps steps.
  void reorderBodies() {
    const std::size_t nb = x.size();
    Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
    for (std::size_t i = 0; i < nb; ++i) {
      if (lost[i]) continue;
      lo = lo.cwiseMin(x[i]);
      hi = hi.cwiseMax(x[i]);
    }
    if (nb < 2 || !(lo.array() <= hi.array()).all()) return;
    const double extent = (hi - lo).maxCoeff();
    const double scale = extent > 0.0 ? static_cast<double>((1 << 21) - 1) / extent : 0.0;
    std::vector<std::pair<std::uint64_t, std::int32_t>> key(nb);
    for (std::size_t i = 0; i < nb; ++i) {
      std::uint64_t code = ~std::uint64_t{0};
      if (!lost[i]) {
        code = 0;
        for (int k = 0; k < 3; ++k)
          code |= spreadBits(static_cast<std::uint64_t>((x[i][k] - lo[k]) * scale)) << k;
      }
      key[i] = {code, static_cast<std::int32_t>(i)};
    }
    std::sort(key.begin(), key.end());
    std::vector<std::int32_t> from(nb);
    bool moved = false;
    for (std::size_t k = 0; k < nb; ++k) {
      from[k] = key[k].second;
      moved = moved || from[k] != static_cast<std::int32_t>(k);
    }
    if (!moved) return;
    // Every per-body array, then the per-sphere ones.
    const auto each = [&](std::size_t per, auto&... arrays) { (permute(arrays, from, per), ...); };
    each(1, x, v, L, omega, sums, q, R, M, travel, tag, lost, id_of);
    const std::size_t per = spheresPerBody();
    each(per, sx, sx_built);
    for (std::size_t k = 0; k < nb; ++k)
      slot_of[static_cast<std::size_t>(id_of[k])] = static_cast<std::int32_t>(k);
    // The lists (if any) are the old slots' until the next rebuild.
    if (pairs.first_offset.size() == nb * per + 1 || cands.offset.size() == nb * per + 1) {
      sphere_was.resize(nb * per);
      for (std::size_t k = 0; k < nb; ++k)
        for (std::size_t j = 0; j < per; ++j)
          sphere_was[k * per + j] =
              static_cast<std::int32_t>(static_cast<std::size_t>(from[k]) * per + j);
    }
    need_rebuild = true;
  }

  // The history of sphere s's new pairs [k0, k) of nl, from the current
  // lists, which are in the slots before a reorder: there the pair is
  // listed from its lower body's side, which may be the other sphere's (its
  // history is then the other way round: the tangential displacement and
  // the normal change sign).
  void carryMoved(PairList& nl, std::size_t s, std::size_t k0, std::size_t k) const {
    const std::size_t s_was = static_cast<std::size_t>(sphere_was[s]);
    for (std::size_t i = k0; i < k; ++i) {
      std::size_t a = s_was,
                  b = static_cast<std::size_t>(sphere_was[static_cast<std::size_t>(nl.b[i])]);
      const bool flip = bodyOf(b) < bodyOf(a);
      if (flip) std::swap(a, b);
      const auto first = pairs.b.begin() + pairs.first_offset[a];
      const auto last = pairs.b.begin() + pairs.first_offset[a + 1];
      const auto it = std::lower_bound(first, last, static_cast<std::int32_t>(b));
      if (it == last || *it != static_cast<std::int32_t>(b)) continue;
      const std::size_t j = static_cast<std::size_t>(it - pairs.b.begin());
      nl.touching[i] = pairs.touching[j];
      if constexpr (Tangential::kNeedsHistory)
        nl.delta_t[i] = flip ? Vec3(-pairs.delta_t[j]) : pairs.delta_t[j];
      if constexpr (Shape::kEllipsoid) {
        nl.warm_n[i] = flip ? Vec3(-pairs.warm_n[j]) : pairs.warm_n[j];
        nl.warm_ok[i] = pairs.warm_ok[j];
        nl.R_used[i] = pairs.R_used[j];
        nl.apart_until[i] = pairs.apart_until[j];
      }
    }
  }

  // Stage 2: cell list + Verlet list, wall candidates, history carried over.
  void rebuild(Executor& ex) {
    ++stats.rebuilds;
    need_rebuild = false;
    const std::size_t ns = sx.size();
    buildGrid(sx);
    const Grid& gr = grid;
    const Eigen::Array3i& dims = gr.dims;
    // Two passes over spheres: count, then fill at fixed offsets, so the
    // list does not depend on how the range was split among threads. The
    // three cells of a row (dx = -1, 0, 1) are adjacent in cell order, so
    // each of the nine rows is one run of the copies.
    auto visit = [&](std::size_t s, auto&& emit) {
      if (cell_of[s] < 0) return;
      const Eigen::Array3i c = gr.cellOf(sx[s]);
      const Vec3 ps = sx[s];
      const double rs = radiusOf(s);
      const std::int32_t bs = static_cast<std::int32_t>(bodyOf(s));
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
            const double cut = rs + cell_reach[k];
            const bool hit = (cell_body[k] > bs) & ((cell_pos[k] - ps).squaredNorm() < cut * cut);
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
    nb_chunks_used = 0;
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      NbChunk* chunk = nullptr;
      {
        std::lock_guard<std::mutex> lock(nb_mutex);
        if (nb_chunks_used == nb_chunks.size()) nb_chunks.push_back(std::make_unique<NbChunk>());
        chunk = nb_chunks[nb_chunks_used++].get();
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
    // The new list is written into the spare one (the list before last),
    // whose storage is reused, so a rebuild allocates nothing once the
    // lists have reached their size (at 50,000 grains the fresh 20 MB arrays
    // of every rebuild cost ~10% of the step in page faults and fills).
    // What the carry below does not read (a and the outputs) moves over
    // from the current list instead of being held twice.
    PairList& nl = spare_pairs;
    nl.a = std::move(pairs.a);
    nl.a.resize(np);
    nl.b.resize(np);
    for (std::size_t c = 0; c < nb_chunks_used; ++c) {
      const NbChunk& ch = *nb_chunks[c];
      std::copy(ch.found.begin(), ch.found.end(),
                nl.b.begin() + static_cast<std::ptrdiff_t>(count[ch.s0]));
    }
    nl.first_offset = count;
    // Sized here, set per sphere below, in parallel (the serial fills cost
    // 1-2% of the step at 2 threads).
    if constexpr (Tangential::kNeedsHistory) nl.delta_t.resize(np);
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
        sx_built[s] = sx[s];
        const std::size_t k0 = static_cast<std::size_t>(count[s]);
        const std::size_t k = static_cast<std::size_t>(count[s + 1]);
        for (std::size_t i = k0; i < k; ++i) {
          if constexpr (Tangential::kNeedsHistory) nl.delta_t[i].setZero();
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
          carryMoved(nl, s, k0, k);
          continue;
        }
        // Carry history: both segments are sorted by b.
        std::size_t j = static_cast<std::size_t>(pairs.first_offset[s]);
        const std::size_t j1 = static_cast<std::size_t>(pairs.first_offset[s + 1]);
        for (std::size_t i = k0; i < k; ++i) {
          while (j < j1 && pairs.b[j] < nl.b[i]) ++j;
          if (j < j1 && pairs.b[j] == nl.b[i]) {
            nl.touching[i] = pairs.touching[j];
            if constexpr (Tangential::kNeedsHistory) nl.delta_t[i] = pairs.delta_t[j];
            if constexpr (Shape::kEllipsoid) {
              nl.warm_n[i] = pairs.warm_n[j];
              nl.warm_ok[i] = pairs.warm_ok[j];
              nl.R_used[i] = pairs.R_used[j];
              nl.apart_until[i] = pairs.apart_until[j];
            }
          }
        }
      }
    });
    std::swap(pairs, spare_pairs);
    sphere_far.assign(sx.size(), 0);  // all at their centres now
    far_marked.clear();
    forgetFastNear();
    buildWallCandidates(ex);
    std::vector<std::int32_t>().swap(sphere_was);  // till the next reorder
    stats.pairs = np;
    prefetch = (np + ns) * sizeof(Vec3) > kPrefetchBytes;
    balanceLoops(ex.workShares());
  }

  // For a failing step's message (deepestContactOf): the contacts of this
  // step per body (CSR), in pair order. Range r's pass wrote its contacts
  // one after another from index p0 (its first pair) on, the pair of each
  // in touching_slots and its overlap in contact_overlap; they are counted
  // per body (contactsOfRange, nc the range's end), the offsets summed per
  // body (placeContacts), and then each range places its contacts at its
  // own cursors, after those of the ranges before it.
  void contactsOfRange(std::size_t r, std::size_t p0, std::size_t nc) {
    const std::size_t nb = x.size();
    range_touching_end[r] = nc;
    std::int32_t* count = contact_fill.data() + r * nb;
    std::fill(count, count + nb, 0);
    for (std::size_t c = p0; c < nc; ++c) {
      const std::size_t p = static_cast<std::size_t>(touching_slots[c]);
      ++count[bodyOf(static_cast<std::size_t>(pairs.a[p]))];
      ++count[bodyOf(static_cast<std::size_t>(pairs.b[p]))];
    }
  }

  void placeContacts(Executor& ex) {
    const std::size_t nb = x.size();
    const std::size_t parts = pair_split.size() - 1;
    // Range r's counts become its cursors: body i's slots from range r go
    // after body i's from ranges 0 .. r-1.
    contact_offset.resize(nb + 1);
    std::int32_t at = 0;
    for (std::size_t i = 0; i < nb; ++i) {
      contact_offset[i] = at;
      for (std::size_t r = 0; r < parts; ++r) {
        std::int32_t& c = contact_fill[r * nb + i];
        const std::int32_t n = c;
        c = at;
        at += n;
      }
    }
    contact_offset[nb] = at;
    contact_slot.resize(static_cast<std::size_t>(at));
    parallelRanges(ex, pair_split, [&](std::size_t r, std::size_t p0, std::size_t) {
      std::int32_t* cursor = contact_fill.data() + r * nb;
      for (std::size_t c = p0; c < range_touching_end[r]; ++c) {
        const std::size_t slot = static_cast<std::size_t>(touching_slots[c]);
        const std::int32_t e = static_cast<std::int32_t>(c);
        contact_slot[static_cast<std::size_t>(
            cursor[bodyOf(static_cast<std::size_t>(pairs.a[slot]))]++)] = e;
        contact_slot[static_cast<std::size_t>(
            cursor[bodyOf(static_cast<std::size_t>(pairs.b[slot]))]++)] = -e - 1;
      }
    });
  }

  // Walls by z bin, for the candidate search: bin k covers [z0 + k w,
  // z0 + (k+1) w) and lists, in ascending order, the walls whose z range
  // (wallZRange) widened by `cut` meets it; the last list (z outside all
  // bins) holds the walls unbounded in z. A wall not listed for a sphere's
  // bin is more than cut away in z, so wallDistanceBound rules it out too:
  // the search finds exactly what testing every wall finds, in the same
  // order, while a long tank's far blades cost nothing.
  struct WallBins {
    double z0 = 0.0, inv_w = 0.0;
    std::size_t n = 0;  // bins; list n is "outside"
    std::vector<std::int32_t> start;
    std::vector<std::int16_t> wall;
    std::span<const std::int16_t> near(double z) const {
      std::size_t b = n;
      if (n > 0) {
        const double k = std::floor((z - z0) * inv_w);
        if (k >= 0.0 && k < static_cast<double>(n)) b = static_cast<std::size_t>(k);
      }
      return {wall.data() + start[b], static_cast<std::size_t>(start[b + 1] - start[b])};
    }
  };
  WallBins wall_bins;

  double wallBinCut() const {
    return *std::max_element(sub_radius.begin(), sub_radius.end()) + skin;
  }
  void binWalls(double cut) {
    const std::size_t nw = scene.walls.size();
    std::vector<ZRange> range(nw);
    double lo = kInf, hi = -kInf;
    for (std::size_t w = 0; w < nw; ++w) {
      range[w] = wallZRange(scene.walls[w]);
      if (std::isfinite(range[w].lo) && std::isfinite(range[w].hi)) {
        lo = std::min(lo, range[w].lo - cut);
        hi = std::max(hi, range[w].hi + cut);
      }
    }
    WallBins& wb = wall_bins;
    wb.n = lo < hi ? static_cast<std::size_t>(std::clamp((hi - lo) / cut, 1.0, 4096.0)) : 0;
    const double width = wb.n > 0 ? (hi - lo) / static_cast<double>(wb.n) : 0.0;
    wb.z0 = wb.n > 0 ? lo : 0.0;
    wb.inv_w = wb.n > 0 ? 1.0 / width : 0.0;
    wb.start.assign(1, 0);
    wb.wall.clear();
    // A margin far above the round-off of z, of the bin edges and of a
    // plate's unit normal.
    const double margin = cut + 1e-9;
    for (std::size_t b = 0; b <= wb.n; ++b) {
      const double b_lo = wb.z0 + static_cast<double>(b) * width, b_hi = b_lo + width;
      for (std::size_t w = 0; w < nw; ++w) {
        const bool unbounded = !std::isfinite(range[w].lo) || !std::isfinite(range[w].hi);
        if (unbounded || (b < wb.n && range[w].lo - margin <= b_hi && range[w].hi + margin >= b_lo))
          wb.wall.push_back(static_cast<std::int16_t>(w));
      }
      wb.start.push_back(static_cast<std::int32_t>(wb.wall.size()));
    }
  }

  // Wall candidates per sphere, history carried by wall id.
  void buildWallCandidates(Executor& ex) {
    const std::size_t ns = sx.size();
    WallCandidates& nc = spare_cands;  // storage reused, as for the pairs
    nc.offset.assign(ns + 1, 0);
    auto wallNear = [&](std::size_t s, std::size_t w) {
      return wallDistanceBound(scene.walls[w], sx[s]) < radiusOf(s) + skin;
    };
    binWalls(wallBinCut());
    // As for the pairs: the count pass keeps up to kWallScratch near walls.
    wall_scratch.resize(ns * kWallScratch);
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      for (std::size_t s = s0; s < s1; ++s) {
        std::int32_t n = 0;
        std::int16_t* keep = wall_scratch.data() + s * kWallScratch;
        if (cell_of[s] >= 0)
          for (const std::int16_t w16 : wall_bins.near(sx[s].z()))
            if (const std::size_t w = static_cast<std::size_t>(w16); wallNear(s, w)) {
              if (n < static_cast<std::int32_t>(kWallScratch))
                keep[n] = static_cast<std::int16_t>(w);
              ++n;
            }
        nc.offset[s + 1] = n;
      }
    });
    for (std::size_t s = 0; s < ns; ++s) nc.offset[s + 1] += nc.offset[s];
    nc.wall.resize(static_cast<std::size_t>(nc.offset[ns]));
    nc.wake.assign(nc.wall.size(), 0.0);
    nc.touching.assign(nc.wall.size(), 0);
    const bool have_old_c = cands.offset.size() == ns + 1;
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      for (std::size_t s = s0; s < s1; ++s) {
        if (cell_of[s] < 0) continue;
        std::size_t k = static_cast<std::size_t>(nc.offset[s]);
        const std::size_t n = static_cast<std::size_t>(nc.offset[s + 1]) - k;
        const std::int16_t* keep = wall_scratch.data() + s * kWallScratch;
        const std::size_t was = oldSphere(s);
        auto add = [&](std::size_t w) {
          nc.wall[k] = static_cast<std::int16_t>(w);
          if (have_old_c) {
            const std::int32_t j = oldCandidate(was, w);
            if (j >= 0) nc.touching[k] = cands.touching[static_cast<std::size_t>(j)];
          }
          ++k;
        };
        if (n <= kWallScratch) {
          for (std::size_t m = 0; m < n; ++m) add(static_cast<std::size_t>(keep[m]));
        } else {
          for (const std::int16_t w : wall_bins.near(sx[s].z()))
            if (wallNear(s, static_cast<std::size_t>(w))) add(static_cast<std::size_t>(w));
        }
      }
    });
    // The histories of those carried in contact, in the new order (a
    // few in a hundred candidates: a serial pass).
    nc.touched.clear();
    for (std::size_t s = 0; s < ns; ++s)
      for (std::int32_t k = nc.offset[s]; k < nc.offset[s + 1]; ++k) {
        const std::size_t kk = static_cast<std::size_t>(k);
        if (!nc.touching[kk]) continue;
        const std::int32_t j = oldCandidate(oldSphere(s), static_cast<std::size_t>(nc.wall[kk]));
        // Touching: listed (checked all the same; a default is no history).
        const auto it = firstTouchedFrom(j);
        WallCandidates::History e;
        if (it != cands.touched.end() && it->candidate == j) e = *it;
        e.candidate = k;
        nc.touched.push_back(e);
      }
    std::swap(cands, spare_cands);
    stats.wall_candidates = cands.wall.size();
  }
  // The first entry of cands.touched at or after candidate k.
  std::vector<WallCandidates::History>::const_iterator firstTouchedFrom(std::int32_t k) const {
    return std::lower_bound(
        cands.touched.begin(), cands.touched.end(), k,
        [](const WallCandidates::History& e, std::int32_t c) { return e.candidate < c; });
  }
  // The slot a sphere's candidates were listed under at the last rebuild
  // (they are in the slots before a reorder).
  std::size_t oldSphere(std::size_t s) const {
    return sphere_was.empty() ? s : static_cast<std::size_t>(sphere_was[s]);
  }
  // The last rebuild's candidate of sphere slot `was` and wall w, or -1.
  std::int32_t oldCandidate(std::size_t was, std::size_t w) const {
    for (std::int32_t j = cands.offset[was]; j < cands.offset[was + 1]; ++j)
      if (cands.wall[static_cast<std::size_t>(j)] == static_cast<std::int16_t>(w)) return j;
    return -1;
  }

  // Velocity of body i's material point at p (m/s).
  inline Vec3 pointVelocity(std::size_t i, const Vec3& p) const {
    const Vec3 r = p - x[i];  // a plain vector: Eigen's cross of an expression is not inlined
    return v[i] + omega[i].cross(r);
  }

  // Cuts [0, n) into shares.size() ranges, range k of about shares[k] of
  // the total weight w(i) > 0: split gets shares.size() + 1 bounds.
  template <typename W>
  static void cutByWeight(std::size_t n, const std::vector<double>& shares, W&& w,
                          std::vector<std::size_t>& split) {
    const std::size_t parts = shares.size();
    double total = 0.0;
    for (std::size_t i = 0; i < n; ++i) total += w(i);
    split.assign(parts + 1, n);
    split[0] = 0;
    double acc = 0.0, target = shares[0] * total;
    std::size_t k = 1;
    for (std::size_t i = 0; i < n && k < parts; ++i) {
      acc += w(i);
      while (k < parts && acc >= target) {
        split[k] = i + 1;
        target += shares[k++] * total;
      }
    }
  }

  // Grains deep in the bed have more contacts than those at its surface,
  // and index order follows the pour, so ranges of equal length are not of
  // equal work (a per-thread profile at 2 threads showed one thread's pair
  // pass and per-body pass at up to 1.5x the other's). The pair pass and the
  // per-body pass run instead on ranges of about equal work, estimated at
  // each rebuild from the contacts carried over (a touching pair costs
  // about ten apart ones in the pair pass) and the wall candidates, and
  // given to the threads in proportion to the executor's work shares (its
  // measure of their speeds). The pair ranges are whole bodies' (owned
  // range r: pair range r is the pairs listed under its spheres); a body
  // that pairs of an earlier range reach too (as their b body) is marked
  // shared: its sums wait for the pair pass's end (computeForces). Each
  // index is still done by one thread alone, so the state does not depend
  // on the cuts.
  void balanceLoops(const std::vector<double>& shares) {
    const std::size_t np = pairs.a.size(), nb = x.size(), per = spheresPerBody();
    body_work.assign(nb, 0);
    std::vector<std::int32_t> rows_touching(nb, 0);
    for (std::size_t p = 0; p < np; ++p) {
      if (!pairs.touching[p]) continue;
      const std::size_t ia = bodyOf(static_cast<std::size_t>(pairs.a[p]));
      ++rows_touching[ia];
      ++body_work[ia];
      ++body_work[bodyOf(static_cast<std::size_t>(pairs.b[p]))];
    }
    cutByWeight(
        nb, shares,
        [&](std::size_t i) {
          const double rows = pairs.first_offset[(i + 1) * per] - pairs.first_offset[i * per];
          return 1.0 + rows + 10.0 * rows_touching[i];
        },
        owned_split);
    const std::size_t parts = owned_split.size() - 1;
    pair_split.assign(parts + 1, np);
    for (std::size_t r = 0; r <= parts; ++r)
      pair_split[r] = static_cast<std::size_t>(pairs.first_offset[owned_split[r] * per]);
    body_shared.assign(nb, 0);
    for (std::size_t r = 0; r < parts; ++r)
      for (std::size_t p = pair_split[r]; p < pair_split[r + 1]; ++p) {
        const std::size_t ib = bodyOf(static_cast<std::size_t>(pairs.b[p]));
        if (ib >= owned_split[r + 1]) body_shared[ib] = 1;
      }
    cutByWeight(
        nb, shares,
        [&](std::size_t i) {
          const double walls = cands.offset[(i + 1) * per] - cands.offset[i * per];
          return 4.0 + body_work[i] + 0.5 * walls;
        },
        body_split);
  }

  // Runs f(k, begin, end) on each range k of split (empty ones too), one
  // range per chunk.
  template <typename F>
  void parallelRanges(Executor& ex, const std::vector<std::size_t>& split, F&& f) {
    ex.parallelFor(split.size() - 1, [&](std::size_t k0, std::size_t k1) {
      for (std::size_t k = k0; k < k1; ++k) f(k, split[k], split[k + 1]);
    });
  }

  // Stage 3 (pairs) and stage 4 (shared bodies' sums, walls, second half
  // kick, health).
  Status computeForces(Executor& ex, bool kick) {
    const double dt_hist = kick ? dt : 0.0;  // priming pass adds no history
    const double m_eff_pp = 0.5 * mass;
    const std::size_t np = pairs.a.size();
    const std::size_t parts = static_cast<std::size_t>(ex.concurrency());
    if (pair_split.size() != parts + 1 || pair_split.back() != np ||
        body_split.back() != x.size() || owned_split.back() != x.size())
      balanceLoops(ex.workShares());  // another executor, or restored from a checkpoint
    // Pair range r holds the pairs listed under the spheres of owned range
    // r of the bodies (balanceLoops), and the pair pass adds each contact
    // at once to its two bodies' F, T, in pair order: so each body's sums are taken term
    // by term in pair order at any thread count (bit for bit the same;
    // Determinism.SameStateAtOneTwoAndThreeThreads), without lists of the
    // contacts or a second pass over them. A body that the pairs of an
    // earlier range reach too (a few near each cut: body_shared) has its
    // sums kept instead, in pair order, by each range that reaches it
    // (deferred), and added after the pass, the ranges in order, by the
    // per-body pass's range that holds it.
    const std::size_t nb = x.size();
    touching_slots.resize(np);
    contact_overlap.resize(np);
    range_touching_end.resize(parts);
    deferred.resize(parts);
    parallelRanges(ex, pair_split, [&](std::size_t r, std::size_t p0, std::size_t p1) {
      for (std::size_t i = owned_split[r]; i < owned_split[r + 1]; ++i) {
        BodySums& b = sums[i];
        b.F.setZero();
        b.T.setZero();
        b.overlap = 0.0;
        if constexpr (Rolling::kActive) b.spin = Rolling::direction(omega[i]);
      }
      deferred[r].clear();
      range_touching_end[r] = pairPass(p0, p1, m_eff_pp, dt_hist, deferred[r]);
    });
    range_summary.assign(parts, RangeSummary{});
    const double h = 0.5 * dt;
    const double inv_m = 1.0 / mass;
    const Vec3 g = scene.gravity;
    const double vmax2 = scene.health.max_speed_m_s * scene.health.max_speed_m_s;
    const double overlap_limit = scene.health.max_overlap_fraction * minor_semi_axis;
    const std::size_t per = spheresPerBody();
    wall_touched_next.resize(parts);
    parallelRanges(ex, body_split, [&](std::size_t range, std::size_t b0, std::size_t b1) {
      // The shared bodies' sums: range by range, each range's in pair
      // order (a body's come from its owned range and earlier ones).
      for (std::size_t r = 0; r < deferred.size(); ++r)
        for (const BodySum& e : deferred[r]) {
          const std::size_t i = static_cast<std::size_t>(e.body);
          if (i >= b0 && i < b1) addSum(i, e.fp, e.torque, e.F_n, e.lever, e.overlap);
        }
      // This range's candidates' histories: read from the first of its
      // candidates in cands.touched on, written to its own list.
      std::vector<WallCandidates::History>& next = wall_touched_next[range];
      next.clear();
      std::size_t hc = static_cast<std::size_t>(firstTouchedFrom(cands.offset[b0 * per]) -
                                                cands.touched.begin());
      RangeSummary sum;
      for (std::size_t i = b0; i < b1; ++i) {
        // Since bladeMayTouch reads the sphere centres only for spheres
        // far from their centres at the rebuild, the walls' reads of the
        // centres, the centres at the rebuild (a wake run out) and the
        // radii are too sparse for the hardware to foresee
        // (sphereWallContact's load of its centre: 22% of it at 50,000
        // grains, perf annotate): fetched kWallAhead bodies ahead too.
        if (prefetch && i + kWallAhead < b1) {
          const std::size_t s0 = (i + kWallAhead) * per, s1 = s0 + per - 1;
          __builtin_prefetch(&sx[s0]);
          __builtin_prefetch(&sx[s1]);
          __builtin_prefetch(&sx_built[s0]);
          __builtin_prefetch(&sx_built[s1]);
          if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
            __builtin_prefetch(&sphere_radius[s0]);
            __builtin_prefetch(&sphere_radius[s1]);
          }
        }
        if (lost[i]) {  // its histories kept as they are
          for (; hc < cands.touched.size() &&
                 cands.touched[hc].candidate < cands.offset[(i + 1) * per];
               ++hc)
            next.push_back(cands.touched[hc]);
          continue;
        }
        Vec3 f = sums[i].F, tq = sums[i].T;
        double max_overlap = sums[i].overlap;
        // Rolling torques oppose it (spin: set by the pair pass).
        const Vec3 spin = Rolling::kActive ? sums[i].spin : Rolling::direction(omega[i]);
        sum.wall_contacts +=
            static_cast<std::size_t>(wallForces(i, spin, f, tq, max_overlap, dt_hist, hc, next));
        sums[i].F = f;
        sums[i].T = tq;
        // The second half kick. omega is left as it was: stage 1 sets it
        // anew from L before anything reads it (the next step's, or the
        // next call's; a checkpoint's restore recomputes it). Setting it
        // here, with its divisions, was 15% of this pass (perf annotate).
        if (kick) {
          v[i] += (f * inv_m + g) * h;
          L[i] += tq * h;
        }
        sum.worst = std::max(sum.worst, max_overlap);
        // One test for all nine numbers: a NaN or an infinity makes the sum
        // non-finite (inf - inf is NaN).
        Fault fault = Fault::kNone;
        if (!std::isfinite(x[i].sum() + v[i].sum() + L[i].sum())) {
          fault = Fault::kNotFinite;
        } else if (v[i].squaredNorm() > vmax2) {
          fault = Fault::kSpeed;
        } else if (max_overlap > overlap_limit) {
          fault = Fault::kOverlap;
        }
        if (fault != Fault::kNone && sum.fault == Fault::kNone) {
          sum.fault = fault;
          sum.fault_body = i;
          sum.fault_overlap = max_overlap;
        }
      }
      range_summary[range] = sum;
    });
    // The ranges' histories in order: in candidate order.
    if (parts == 1) {
      std::swap(cands.touched, wall_touched_next[0]);
    } else {
      cands.touched.clear();
      for (const auto& next : wall_touched_next)
        cands.touched.insert(cands.touched.end(), next.begin(), next.end());
    }
    // Ranges in body order: the first range's first fault is the lowest
    // body's, as a serial loop would report it.
    RangeSummary all;
    for (const RangeSummary& sum : range_summary) {
      all.wall_contacts += sum.wall_contacts;
      all.worst = std::max(all.worst, sum.worst);
      if (all.fault == Fault::kNone && sum.fault != Fault::kNone) {
        all.fault = sum.fault;
        all.fault_body = sum.fault_body;
        all.fault_overlap = sum.fault_overlap;
      }
    }
    // Each contact once.
    stats.contacts = 0;
    for (std::size_t r = 0; r < parts; ++r) stats.contacts += range_touching_end[r] - pair_split[r];
    stats.wall_contacts = all.wall_contacts;
    stats.max_overlap_ratio = all.worst / minor_semi_axis;
    if (all.fault != Fault::kNone) {
      // The per-body contact lists, for the message.
      contact_fill.resize(parts * nb);
      for (std::size_t r = 0; r < parts; ++r)
        contactsOfRange(r, pair_split[r], range_touching_end[r]);
      placeContacts(ex);
      return physicsError(describeFault(all.fault_body, all.fault, all.fault_overlap));
    }
    return okStatus();
  }

  // Cold path (a failing step): what body i overlaps most, "particle j" or
  // "wall 'name'", from this step's pair slots and its wall candidates.
  std::string deepestContactOf(std::size_t i) const {
    double best = 0.0;
    std::string what = "something";
    for (std::int32_t k = contact_offset[i]; k < contact_offset[i + 1]; ++k) {
      const std::int32_t e = contact_slot[static_cast<std::size_t>(k)];
      const std::size_t c = static_cast<std::size_t>(e >= 0 ? e : -e - 1);
      const std::size_t p = static_cast<std::size_t>(touching_slots[c]);
      if (!(contact_overlap[c] > best)) continue;
      best = contact_overlap[c];
      const std::size_t other = bodyOf(static_cast<std::size_t>(e >= 0 ? pairs.b[p] : pairs.a[p]));
      what = "particle " + std::to_string(id_of[other]);
    }
    const std::size_t per = spheresPerBody();
    for (std::size_t s = i * per; s < (i + 1) * per; ++s)
      for (std::int32_t k = cands.offset[s]; k < cands.offset[s + 1]; ++k) {
        const std::size_t w = static_cast<std::size_t>(cands.wall[static_cast<std::size_t>(k)]);
        WallContact c;
        if constexpr (Shape::kEllipsoid) {
          c = ellipsoidWallContact(scene.walls[w], wall_frame[w],
                                   EllipsoidShape{x[i], M[i], scene.semi_axes.prod()},
                                   bound_radius);
        } else {
          c = sphereWallContact(scene.walls[w], wall_frame[w], sx[s], radiusOf(s));
        }
        if (c.valid && c.geometry.overlap > best) {
          best = c.geometry.overlap;
          what = "wall '" + scene.walls[w].name + "'";
        }
      }
    return what;
  }

  std::string describeFault(std::size_t i, Fault f, double overlap) const {
    std::ostringstream os;
    os.precision(4);
    os << "step " << step_count << " (t = " << t << " s): particle " << id_of[i] << " at ("
       << x[i].x() * 1e3 << ", " << x[i].y() * 1e3 << ", " << x[i].z() * 1e3 << ") mm ";
    switch (f) {
      case Fault::kNotFinite:
        os << "has a non-finite position or velocity; the integration blew up: reduce the time "
              "step (now "
           << dt << " s)";
        break;
      case Fault::kSpeed:
        os << "moves at " << v[i].norm()
           << " m/s, beyond health.max_speed_m_s = " << scene.health.max_speed_m_s
           << " m/s (runaway): reduce the time step (now " << dt << " s) or the wall speed";
        break;
      case Fault::kOverlap:
        os << "overlaps " << deepestContactOf(i) << " by " << overlap * 1e3
           << " mm = " << overlap / minor_semi_axis
           << " x the minor semi-axis, beyond health.max_overlap_fraction = "
           << scene.health.max_overlap_fraction
           << ": the contact is not resolved; reduce the time step (now " << dt
           << " s) or the wall speed, or widen the gap it is squeezed in";
        break;
      case Fault::kNone:
        break;
    }
    return os.str();
  }

  // The pair pass over pairs [p0, p1): adds each contact to its bodies'
  // F, T, or to out for a shared body (addToBody), writes the contacts'
  // pairs and overlaps from index p0 on and returns their end.
  std::size_t pairPass(std::size_t p0, std::size_t p1, double m_eff, double dt_hist,
                       Deferred& out) {
    if constexpr (Shape::kEllipsoid) {
      std::size_t nc = p0;  // the range's next contact
      for (std::size_t p = p0; p < p1; ++p) {
        // The cheap outcomes of pairForce, here in the loop rather than
        // in a call per pair: bounding spheres apart, or still proven
        // apart by the last separating plane.
        const std::size_t ia = static_cast<std::size_t>(pairs.a[p]);
        const std::size_t ib = static_cast<std::size_t>(pairs.b[p]);
        if (!mayTouch(ia, ib)) {
          noContact(p);
          pairs.warm_ok[p] = 0;
          continue;
        }
        if (pairs.warm_ok[p] && travel[ia] + travel[ib] < pairs.apart_until[p]) continue;
        touching_slots[nc] = static_cast<std::int32_t>(p);
        nc += pairForce(p, nc, m_eff, dt_hist, out) ? 1 : 0;
      }
      return nc;
    } else {
      return spherePairs(p0, p1, m_eff, dt_hist, out);
    }
  }

  // The pair pass over pairs [p0, p1) of spheres, with the contact kernel
  // in use (ContactKernel, world.h). Returns the end of the range's
  // contacts (from p0).
  std::size_t spherePairs(std::size_t p0, std::size_t p1, double m_eff, double dt_hist,
                          Deferred& out) {
#if USTIR_HAVE_LANES
    if (contactKernel() == ContactKernel::kAvx2)
      return spherePairsAvx2(p0, p1, m_eff, dt_hist, out);
#endif
    return spherePairsWith<false>(p0, p1, m_eff, dt_hist, out);
  }

#if USTIR_HAVE_LANES
  // The same loop compiled for AVX2 (and so, inlined, all it calls).
  [[gnu::target("avx2")]] std::size_t spherePairsAvx2(std::size_t p0, std::size_t p1, double m_eff,
                                                      double dt_hist, Deferred& out) {
    return spherePairsWith<true>(p0, p1, m_eff, dt_hist, out);
  }
#endif

  // In batches, first the cheap test of every pair, branch-free, picking
  // out those that touch (about 1 in 6; the rest are cleared if they
  // touched at the last step; kLanes: four pairs at once, testLanes), then
  // the contacts of the batch in one straight loop: one at a time, or four
  // at once (kLanes, contactLanes)
  // with the last one to three carried over to the next batch and the
  // range's last few one at a time. Unlike one loop with a hard-to-predict
  // branch per pair, the second loop lets the processor overlap the long
  // chains of dependent square roots and divisions of consecutive
  // contacts. Each pair updates only its own history, and the contacts are
  // written (and added to their bodies) in pair order, as one
  // loop would: the split into passes changes no result.
  template <bool kLanes>
  [[gnu::always_inline]] inline std::size_t spherePairsWith(std::size_t p0, std::size_t p1,
                                                            double m_eff, double dt_hist,
                                                            Deferred& out) {
    constexpr std::size_t kBatch = 256;
    constexpr std::size_t kW = kLanes ? kLaneWidth : 1;
    std::array<std::int32_t, kBatch + kW - 1> near;
    std::size_t nc = p0, n = 0;
    for (std::size_t q0 = p0; q0 < p1; q0 += kBatch) {
      const std::size_t q1 = std::min(p1, q0 + kBatch);
      const std::size_t carried = n;
      std::size_t p = q0;
#if USTIR_HAVE_LANES
      if constexpr (kLanes) {
        for (; p + kLaneWidth <= q1; p += kLaneWidth) {
          if (prefetch)
            for (std::size_t j = p + kTestAhead; j < std::min(p1, p + kTestAhead + kLaneWidth); ++j)
              prefetchTest(j);
          n = testLanes(p, near.data(), n);
        }
      }
#endif
      for (; p < q1; ++p) {
        if (prefetch && p + kTestAhead < p1) prefetchTest(p + kTestAhead);
        const bool may =
            mayTouch(static_cast<std::size_t>(pairs.a[p]), static_cast<std::size_t>(pairs.b[p]));
        near[n] = static_cast<std::int32_t>(p);
        n += may ? 1 : 0;
        // Rarely true (a pair that has just come apart): a predictable branch.
        if ((!may) & (pairs.touching[p] != 0)) noContact(p);
      }
      if (prefetch)
        for (std::size_t k = carried; k < std::min(n, kAhead); ++k)
          prefetchContact(static_cast<std::size_t>(near[k]));
      std::size_t k = 0;
      for (; k + kW <= n; k += kW) {
        if (prefetch)
          for (std::size_t j = k + kAhead; j < std::min(n, k + kAhead + kW); ++j)
            prefetchContact(static_cast<std::size_t>(near[j]));
        if constexpr (kW == 1) {
          touching_slots[nc] = near[k];
          nc += pairForce(static_cast<std::size_t>(near[k]), nc, m_eff, dt_hist, out) ? 1 : 0;
        } else {
#if USTIR_HAVE_LANES
          nc = contactLanes(&near[k], nc, m_eff, dt_hist, out);
#endif
        }
      }
      std::copy(near.begin() + static_cast<std::ptrdiff_t>(k),
                near.begin() + static_cast<std::ptrdiff_t>(n), near.begin());
      n -= k;
    }
    for (std::size_t k = 0; k < n; ++k) {
      touching_slots[nc] = near[k];
      const std::size_t p = static_cast<std::size_t>(near[k]);
      if constexpr (kLanes) {
        nc += pairForceOutOfLine(p, nc, m_eff, dt_hist, out) ? 1 : 0;
      } else {
        nc += pairForce(p, nc, m_eff, dt_hist, out) ? 1 : 0;
      }
    }
    return nc;
  }

  // pairForce, called: the lanes' loop takes only the range's last one to
  // three contacts one at a time, and inlining the scalar contact law there
  // as well doubled the sanitizer build's compile time of this file.
  [[gnu::noinline]] bool pairForceOutOfLine(std::size_t p, std::size_t c, double m_eff,
                                            double dt_hist, Deferred& out) {
    return pairForce(p, c, m_eff, dt_hist, out);
  }

#if USTIR_HAVE_LANES
  static constexpr std::size_t kLaneWidth = lanes::kWidth;
#else
  static constexpr std::size_t kLaneWidth = 1;
#endif

#if USTIR_HAVE_LANES
  // Pairs pk[0..3], which touch by the cheap test, as pairForce would take
  // them one after the other, in four lanes: pairForce's geometry, the
  // contact law and addContact's products written out on lanes:: vectors,
  // operation for operation in the scalar code's order (lanes.h), so each
  // lane's numbers are the scalar code's bit for bit. Then, one lane after
  // the other, what pairForce writes. Inlined in spherePairsAvx2 only.
  // Returns the next contact index.
  [[gnu::always_inline]] inline std::size_t contactLanes(const std::int32_t* pk, std::size_t nc,
                                                         double m_eff, double dt_hist,
                                                         Deferred& out) {
    using lanes::V;
    using lanes::V3;
    constexpr int W = lanes::kWidth;
    std::size_t p[W], sa[W], sb[W], ia[W], ib[W];
    for (int l = 0; l < W; ++l) {
      p[l] = static_cast<std::size_t>(pk[l]);
      sa[l] = static_cast<std::size_t>(pairs.a[p[l]]);
      sb[l] = static_cast<std::size_t>(pairs.b[p[l]]);
      ia[l] = bodyOf(sa[l]);
      ib[l] = bodyOf(sb[l]);
    }
    const auto of_sa = [&](int l) { return sa[l]; };
    const auto of_sb = [&](int l) { return sb[l]; };
    const auto of_ia = [&](int l) { return ia[l]; };
    const auto of_ib = [&](int l) { return ib[l]; };
    // Geometry (pairForce).
    const V ra = lanes::gather([&](int l) { return radiusOf(sa[l]); });
    const V rb = lanes::gather([&](int l) { return radiusOf(sb[l]); });
    const V3 ca = lanes::gather3(sx.data(), of_sa);
    const V3 d = lanes::gather3(sx.data(), of_sb) - ca;
    const V dist = lanes::sqrt(lanes::squaredNorm(d));
    const V3 normal = d / dist;
    const V overlap = ra + rb - dist;
    const V3 point = ca + (ra - 0.5 * overlap) * normal;
    const V R_eff = ra * rb / (ra + rb);
    // The relative velocity (pointVelocity).
    const V3 r_a = point - lanes::gather3(x.data(), of_ia);
    const V3 r_b = point - lanes::gather3(x.data(), of_ib);
    const V3 v_rel =
        (lanes::gather3(v.data(), of_ia) + lanes::cross(lanes::gather3(omega.data(), of_ia), r_a)) -
        (lanes::gather3(v.data(), of_ib) + lanes::cross(lanes::gather3(omega.data(), of_ib), r_b));
    // HertzNormal. A lane apart after all (overlap <= 0: pairForce stops
    // there; rare) goes on with overlap 1 m, and its results are dropped:
    // no lane may raise a floating-point exception that the scalar code
    // would not (the tests trap them, tests/test_main.cc).
    const V delta_n = overlap <= 0.0 ? V{} + 1.0 : overlap;
    const V a = lanes::sqrt(R_eff * delta_n);
    const V S_n = 2.0 * pp.E_star * a;
    const V F_n = (4.0 / 3.0) * pp.E_star * a * delta_n;
    const V c_n = pp.damping_n * lanes::sqrt(S_n * m_eff);
    // ContactLaw::evaluate.
    const V v_n = lanes::dot(v_rel, normal);
    V3 force = -(F_n + c_n * v_n) * normal;
    const V3 v_t = v_rel - v_n * normal;
    V3 delta{};
    if constexpr (Tangential::kNeedsHistory) {
      // MindlinTangential::force.
      delta = lanes::gather3(pairs.delta_t.data(), [&](int l) { return p[l]; });
      const V dn = lanes::dot(delta, normal);
      const V len2_old = lanes::squaredNorm(delta);
      V3 turned = delta - dn * normal;
      const V len2_new = lanes::squaredNorm(turned);
      // Divided by 1 where the scalar code does not divide (len2_new = 0,
      // as for every new contact): 0 / 0 would raise FE_INVALID.
      const auto turns = len2_new > 0.0;
      const V ratio = len2_old / (turns ? len2_new : V{} + 1.0);
      turned = lanes::select(turns, turned * lanes::sqrt(ratio), turned);
      delta = lanes::select(dn != 0.0, turned, delta);
      delta = delta + v_t * (V{} + dt_hist);
      const V S_t = 8.0 * pp.G_star * a;
      V3 F_t = -S_t * delta - (c_n * pp.t_over_n_damping) * v_t;
      const V cap = pp.mu_s * F_n;
      const V mag2 = lanes::squaredNorm(F_t);
      const auto slides = mag2 > cap * cap;
      const V scale = cap / lanes::sqrt(mag2 < 1e-300 ? V{} + 1e-300 : mag2);
      F_t = F_t * (slides ? scale : V{} + 1.0);
      delta = lanes::select(slides, -F_t / S_t, delta);
      force = force + F_t;
    } else {
      force = force + V3{};  // NoTangential's zero, added as the scalar code adds it
    }
    // addContact's products: the torques r x fp and the levers |r|.
    const V3 minus = -force;
    const V3 torque_a = lanes::cross(r_a, force), torque_b = lanes::cross(r_b, minus);
    V lever_a{}, lever_b{};
    if constexpr (Rolling::kActive) {
      lever_a = lanes::sqrt(lanes::squaredNorm(r_a));
      lever_b = lanes::sqrt(lanes::squaredNorm(r_b));
    }
    const auto at = [](const V3& u, int l) { return Vec3(u.x[l], u.y[l], u.z[l]); };
    for (int l = 0; l < W; ++l) {
      if (overlap[l] <= 0.0) {
        noContact(p[l]);
        continue;
      }
      touching_slots[nc] = static_cast<std::int32_t>(p[l]);
      pairs.touching[p[l]] = 1;
      contact_overlap[nc] = overlap[l];
      if constexpr (Tangential::kNeedsHistory) pairs.delta_t[p[l]] = at(delta, l);
      addToBody(ia[l], at(force, l), at(torque_a, l), F_n[l], lever_a[l], overlap[l], out);
      addToBody(ib[l], at(minus, l), at(torque_b, l), F_n[l], lever_b[l], overlap[l], out);
      ++nc;
    }
    return nc;
  }

  // The cheap test (mayTouch) of pairs p .. p + 3 in four lanes, the same
  // operations in the same order: appends those that may touch to near
  // (from index n on, in pair order) and clears those that touched at the
  // last step and do not now. Returns the new count. Inlined in
  // spherePairsAvx2 only.
  [[gnu::always_inline]] inline std::size_t testLanes(std::size_t p, std::int32_t* near,
                                                      std::size_t n) {
    using lanes::V;
    using lanes::V3;
    constexpr int W = lanes::kWidth;
    std::size_t sa[W], sb[W];
    for (int l = 0; l < W; ++l) {
      sa[l] = static_cast<std::size_t>(pairs.a[p + static_cast<std::size_t>(l)]);
      sb[l] = static_cast<std::size_t>(pairs.b[p + static_cast<std::size_t>(l)]);
    }
    const V rr = lanes::gather([&](int l) { return radiusOf(sa[l]); }) +
                 lanes::gather([&](int l) { return radiusOf(sb[l]); });
    const V3 d = lanes::gather3(sx.data(), [&](int l) { return sb[l]; }) -
                 lanes::gather3(sx.data(), [&](int l) { return sa[l]; });
    const int may = lanes::signMask(lanes::squaredNorm(d) < rr * rr);
    for (int l = 0; l < W; ++l) {
      near[n] = static_cast<std::int32_t>(p + static_cast<std::size_t>(l));
      n += static_cast<std::size_t>((may >> l) & 1);
    }
    // Rarely true (a pair that has just come apart): a predictable branch.
    std::uint32_t touching;
    std::memcpy(&touching, &pairs.touching[p], sizeof touching);
    if (touching & lanes::kApartBytes[may]) [[unlikely]]
      for (int l = 0; l < W; ++l)
        if (!((may >> l) & 1)) noContact(p + static_cast<std::size_t>(l));
    return n;
  }
#endif

  // Past a few MB the pair pass waits on memory: at 50,000 multisphere:5
  // grains (6 MB of sphere centres, 20 MB of pair history) the loads of
  // the b sphere's centre and radius in the cheap test and of a contact's
  // history stalled the most (perf annotate). Those are fetched kTestAhead
  // pairs and kAhead contacts ahead; below that size (all in cache) the
  // prefetches only cost instructions (engine_throughput, 5000 grains:
  // no gain). Set at each rebuild (a restored run: at its first). The cheap
  // test takes about a nanosecond a pair, so 64 pairs ahead is about one
  // memory latency (engine_throughput at 50,000 grains: 1.03x over 32
  // ahead; 128 ahead no better than 64).
  static constexpr std::size_t kTestAhead = 64, kAhead = 8;
  static constexpr std::size_t kPrefetchBytes = std::size_t{4} << 20;
  bool prefetch = false;  // set at each rebuild
  // The per-body pass fetches the sphere centres kWallAhead bodies ahead.
  static constexpr std::size_t kWallAhead = 8;
  // Per body range, the wall candidates in contact after this step's pass,
  // in order, with their histories (WallCandidates::touched).
  std::vector<std::vector<WallCandidates::History>> wall_touched_next;
  // What the cheap test of pair p reads of its b sphere (the a spheres
  // come in order).
  inline void prefetchTest(std::size_t p) const {
    const std::size_t sb = static_cast<std::size_t>(pairs.b[p]);
    prefetchLines(&sx[sb]);
    if constexpr (Shape::kRotates) __builtin_prefetch(&sphere_radius[sb]);
  }
  // What the contact of pair p reads: its history and its b body's state.
  inline void prefetchContact(std::size_t p) const {
    if constexpr (Tangential::kNeedsHistory) prefetchLines<1>(&pairs.delta_t[p]);
    // The b body's state, which the contact reads and adds to (the a
    // bodies come in order). Its index by arithmetic, not from the
    // sphere_body table: a load there missed the cache about as often as
    // the state itself and held up the prefetches behind it (perf
    // annotate at 50,000 grains: 11% of the pair pass on that one load).
    const std::size_t sb = static_cast<std::size_t>(pairs.b[p]);
    // Its centre again: the cheap test read it up to a batch of pairs
    // before, about an L1's worth of lines ago.
    prefetchLines(&sx[sb]);
    std::size_t ib = sb;
    if constexpr (Shape::kRotates && !Shape::kEllipsoid) {
      __builtin_prefetch(&sphere_body[sb]);
      // s / per exactly: (s + 1/2) / per lies at least 1/(2 per) from an
      // integer, far beyond the product's rounding (s < 2^31).
      ib = static_cast<std::size_t>((static_cast<double>(sb) + 0.5) * inv_spheres_per_body);
    }
    prefetchLines(&x[ib]);
    prefetchLines(&v[ib]);
    prefetchLines(&omega[ib]);
    // And its sums, which addSum reads and writes (80 bytes: two lines or
    // three).
    prefetchLines<1>(&sums[ib]);
  }

  // Pair p's contact, if it touches: its force and torques are added to
  // the two bodies (addToBody), its overlap kept at contact index c, for a
  // fault's message (returns true), and its history is updated; else it
  // is cleared.
  inline bool pairForce(std::size_t p, std::size_t c, double m_eff, double dt_hist, Deferred& out) {
    const std::size_t sa = static_cast<std::size_t>(pairs.a[p]);
    const std::size_t sb = static_cast<std::size_t>(pairs.b[p]);
    const std::size_t ia = bodyOf(sa), ib = bodyOf(sb);
    ContactGeometry g;
    if constexpr (Shape::kEllipsoid) {
      const Vec3 d = x[ib] - x[ia];
      if (d.squaredNorm() >= 4.0 * bound_radius * bound_radius) {
        noContact(p);
        pairs.warm_ok[p] = 0;
        return false;
      }
      // Still proven apart by the last separating plane (see travel): the
      // test below would reject the pair again, with the same outcome.
      const double moved = travel[ia] + travel[ib];
      if (pairs.warm_ok[p] && moved < pairs.apart_until[p]) return false;
      const EllipsoidShape A{x[ia], M[ia], scene.semi_axes.prod()};
      const EllipsoidShape B{x[ib], M[ib], scene.semi_axes.prod()};
      Vec3 n0 = pairs.warm_ok[p] ? pairs.warm_n[p] : Vec3(d.normalized());
      const double bound = supportOverlapBound(A, B, n0);
      if (bound < 0.0) {  // proof of separation, with gap -bound (m)
        pairs.warm_n[p] = n0;
        pairs.warm_ok[p] = 1;
        // Less a round-off margin on the gap.
        pairs.apart_until[p] = moved - bound - 1e-9 * bound_radius;
        noContact(p);
        return false;
      }
      EllipsoidSolve sol = pairs.warm_ok[p] ? solveEllipsoidPair(A, B, n0)
                                            : solveEllipsoidPairCold(A, B, R[ia], R[ib]);
      g = sol.geometry;
      pairs.warm_n[p] = g.normal;
      pairs.warm_ok[p] = 1;
      if (g.overlap < 0.0) pairs.apart_until[p] = moved - g.overlap - 1e-9 * bound_radius;
    } else {
      const Vec3 d = sx[sb] - sx[sa];
      const double ra = radiusOf(sa), rb = radiusOf(sb);
      const double d2 = d.squaredNorm();
      if (d2 >= (ra + rb) * (ra + rb)) {
        noContact(p);
        return false;
      }
      const double dist = std::sqrt(d2);
      g.normal = d / dist;
      g.overlap = ra + rb - dist;
      g.point = sx[sa] + (ra - 0.5 * g.overlap) * g.normal;
      g.R_eff = ra * rb / (ra + rb);
    }
    if (g.overlap <= 0.0) {
      noContact(p);
      return false;
    }
    if constexpr (Shape::kEllipsoid) g.R_eff = contactRadius(pairs.R_used[p], g.R_eff);
    const Vec3 v_rel = pointVelocity(ia, g.point) - pointVelocity(ib, g.point);
    Vec3 unused = Vec3::Zero();
    const ContactForce cf =
        Law::evaluate(pp, g, v_rel, m_eff, dt_hist, historySlot(pairs.delta_t, p, unused));
    pairs.touching[p] = 1;
    contact_overlap[c] = g.overlap;
    // For body a with the force and for body b with its opposite.
    addContact(ia, cf.force, g.point, cf.F_n, g.overlap, out);
    addContact(ib, Vec3(-cf.force), g.point, cf.F_n, g.overlap, out);
    return true;
  }

  // A contact's force fp (N) at point (m) on body i, with its elastic
  // normal force F_n (N) and overlap (m): added to its sums.
  inline void addContact(std::size_t i, const Vec3& fp, const Vec3& point, double F_n,
                         double overlap, Deferred& out) {
    const Vec3 r = point - x[i];
    addToBody(i, fp, r.cross(fp), F_n, Rolling::kActive ? r.norm() : 0.0, overlap, out);
  }
  // The sums of addContact, from its products: the torque r x fp (N m) and
  // the lever |r| (m) of the rolling torque (contactLanes computes these
  // four contacts at a time). Added at once to a body whose contacts all
  // come from this pair range; kept in out, in pair order, for one that
  // others reach too (see computeForces).
  inline void addToBody(std::size_t i, const Vec3& fp, const Vec3& torque, double F_n, double lever,
                        double overlap, Deferred& out) {
    if (body_shared[i]) [[unlikely]] {
      out.push_back(BodySum{static_cast<std::int32_t>(i), fp, torque, F_n, lever, overlap});
      return;
    }
    addSum(i, fp, torque, F_n, lever, overlap);
  }
  inline void addSum(std::size_t i, const Vec3& fp, const Vec3& torque, double F_n, double lever,
                     double overlap) {
    BodySums& b = sums[i];
    b.F += fp;
    b.T += torque;
    if constexpr (Rolling::kActive) b.T += Rolling::torque(pp.mu_r, F_n, lever, b.spin);
    b.overlap = std::max(b.overlap, overlap);
  }

  // The tangential history of slot k, or a scratch value when the law
  // keeps none (and allocated none).
  static inline Vec3& historySlot(std::vector<Vec3>& history, std::size_t k, Vec3& unused) {
    if constexpr (Tangential::kNeedsHistory) {
      return history[k];
    } else {
      return unused;
    }
  }

  [[gnu::always_inline]] inline void noContact(std::size_t p) {
    if (!pairs.touching[p]) return;  // cleared already
    pairs.touching[p] = 0;
    if constexpr (Shape::kEllipsoid) pairs.R_used[p] = 0.0;
    if constexpr (Tangential::kNeedsHistory) pairs.delta_t[p].setZero();
  }

  // Whether blade candidate kk (sphere s, or the ellipsoid's bounding
  // sphere, and blade w) may touch at this step: false when it is proven
  // apart. Most blade candidates are grains the blade sweeps past a few
  // times per revolution, far from it most of the time. A grain that clears
  // the blade's box by G now is, at a later step where it lies within the
  // skin of its centre at the rebuild, at most D + dphi rho nearer to it
  // in the blade's frame: D = skin + its displacement since the rebuild
  // now, dphi the angle the blade turns, rho its distance from the shaft
  // axis. So it stays apart while the blade turns by less than
  // (G - D) / rho, and is not tested again until then (its history is
  // zero: it was apart). A sphere may pass the skin before the next
  // rebuild (listsStale); while it is beyond it, its wake is neither
  // trusted nor set.
  // bladeApart: the wake still holds (so the candidate has no history:
  // its history was dropped as the wake was set, and it has not been
  // tested since). bladeMayTouch: the rest, after that.
  inline bool bladeApart(std::size_t s, std::size_t w, std::size_t kk) const {
    return wall_turned[w] < cands.wake[kk] &&
           (!sphere_far[s] || (sx[s] - sx_built[s]).squaredNorm() <= skin * skin);
  }
  inline bool bladeMayTouch(std::size_t s, std::size_t w, std::size_t kk) {
    const double skin2 = skin * skin;
    double rho = 0.0;
    const double r = Shape::kEllipsoid ? bound_radius : radiusOf(s);
    const double G = bladeClearance(scene.walls[w], wall_frame[w], sx[s], r, &rho);
    if (!(G > 0.0)) return true;
    // Less a round-off margin far above that of wall_turned and the frame.
    const double moved2 = (sx[s] - sx_built[s]).squaredNorm();
    const double slack = G - (skin + std::sqrt(moved2)) - 1e-9;
    if (slack > 0.0 && moved2 <= skin2)
      cands.wake[kk] = wall_turned[w] + slack / std::max(rho, 1e-12);
    return false;
  }

  // Wall contacts of body i's spheres; adds to f, tq. hc: the next entry
  // of cands.touched, histories read from there on (and hc moved past
  // them); those in contact now go to next. Returns the count.
  inline std::int32_t wallForces(std::size_t i, const Vec3& spin, Vec3& f, Vec3& tq,
                                 double& max_overlap, double dt_hist, std::size_t& hc,
                                 std::vector<WallCandidates::History>& next) {
    std::int32_t n = 0;
    const std::size_t per = spheresPerBody();
    for (std::size_t s = i * per; s < (i + 1) * per; ++s) {
      for (std::int32_t k = cands.offset[s]; k < cands.offset[s + 1]; ++k) {
        const std::size_t kk = static_cast<std::size_t>(k);
        const std::size_t w = static_cast<std::size_t>(cands.wall[kk]);
        const WallDef& wall = scene.walls[w];
        const bool blade = wall_is_blade[w] != 0;
        if (blade && bladeApart(s, w, kk)) continue;
        // Its history and R*, zero unless it touched at the last step; an
        // apart one is dropped (its flag cleared, not carried to next).
        const bool had = cands.touching[kk] != 0;
        WallCandidates::History e;
        if (had) e = cands.touched[hc++];
        if (blade && !bladeMayTouch(s, w, kk)) {
          if (had) cands.touching[kk] = 0;
          continue;
        }
        WallContact c;
        if constexpr (Shape::kEllipsoid) {
          const EllipsoidShape E{x[i], M[i], scene.semi_axes.prod()};
          c = ellipsoidWallContact(wall, wall_frame[w], E, bound_radius);
        } else {
          c = sphereWallContact(wall, wall_frame[w], sx[s], radiusOf(s));
        }
        if (!c.valid || c.geometry.overlap <= 0.0) {
          if (had) cands.touching[kk] = 0;
          continue;
        }
        if (!had) cands.touching[kk] = 1;
        ContactGeometry& g = c.geometry;
        if constexpr (Shape::kEllipsoid) g.R_eff = contactRadius(e.R_used, g.R_eff);
        Vec3 v_wall = Vec3::Zero();
        if (wall_omega[w] != 0.0)
          v_wall = (wall_omega[w] * wall.motion.axis).cross(g.point - wall.motion.axis_point);
        const Vec3 v_rel = pointVelocity(i, g.point) - v_wall;
        Vec3 unused = Vec3::Zero();
        const ContactForce cf = Law::evaluate(pw, g, v_rel, mass, dt_hist,
                                              Tangential::kNeedsHistory ? e.delta_t : unused);
        e.candidate = k;
        next.push_back(e);
        const Vec3 r = g.point - x[i];
        f += cf.force;
        tq += r.cross(cf.force);
        if constexpr (Rolling::kActive) tq += Rolling::torque(pw.mu_r, cf.F_n, r.norm(), spin);
        max_overlap = std::max(max_overlap, g.overlap);
        ++n;
      }
    }
    return n;
  }
};

template <typename Shape>
std::unique_ptr<EngineBase> makeForShape(const SceneDef& s) {
  const bool friction =
      s.particle_particle.static_friction > 0 || s.particle_wall.static_friction > 0;
  const bool rolling =
      s.particle_particle.rolling_friction > 0 || s.particle_wall.rolling_friction > 0;
  if (friction && rolling)
    return std::make_unique<
        Engine<Shape, ContactLaw<MindlinTangential, ConstantDirectionalRolling>>>(s);
  if (friction) return std::make_unique<Engine<Shape, ContactLaw<MindlinTangential, NoRolling>>>(s);
  if (rolling)
    return std::make_unique<Engine<Shape, ContactLaw<NoTangential, ConstantDirectionalRolling>>>(s);
  return std::make_unique<Engine<Shape, ContactLaw<NoTangential, NoRolling>>>(s);
}

}  // namespace

namespace {
// -1 until set: bestContactKernel().
std::atomic<int> g_contact_kernel{-1};
}  // namespace

bool contactKernelSupported(ContactKernel k) {
  switch (k) {
    case ContactKernel::kScalar:
      return true;
    case ContactKernel::kAvx2:
#if USTIR_HAVE_LANES
      return __builtin_cpu_supports("avx2") != 0;
#else
      return false;
#endif
  }
  return false;
}

ContactKernel bestContactKernel() {
  return contactKernelSupported(ContactKernel::kAvx2) ? ContactKernel::kAvx2
                                                      : ContactKernel::kScalar;
}

bool setContactKernel(ContactKernel k) {
  if (!contactKernelSupported(k)) return false;
  g_contact_kernel.store(static_cast<int>(k), std::memory_order_relaxed);
  return true;
}

ContactKernel contactKernel() {
  const int k = g_contact_kernel.load(std::memory_order_relaxed);
  return k < 0 ? bestContactKernel() : static_cast<ContactKernel>(k);
}

const char* contactKernelName(ContactKernel k) {
  switch (k) {
    case ContactKernel::kScalar:
      return "scalar";
    case ContactKernel::kAvx2:
      return "avx2";
  }
  return "?";
}

std::unique_ptr<EngineBase> makeEngine(const SceneDef& scene) {
  switch (scene.shape.kind) {
    case ShapeKind::kSphere:
      return makeForShape<SpherePolicy>(scene);
    case ShapeKind::kMultisphere:
      return makeForShape<ClumpPolicy>(scene);
    case ShapeKind::kEllipsoid:
      return makeForShape<EllipsoidPolicy>(scene);
  }
  return nullptr;
}

// --- EngineBase: set-up, bodies, serialisation ---------------------------

EngineBase::EngineBase(const SceneDef& s) : scene(s) {
  const Vec3 ax = s.semi_axes;
  const double a = ax.x(), b = ax.y(), c = ax.z();
  const double volume = 4.0 / 3.0 * kPi * a * b * c;
  mass = s.particle_material.density_kg_m3 * volume;
  minor_semi_axis = ax.minCoeff();
  switch (s.shape.kind) {
    case ShapeKind::kSphere: {
      const double r = std::cbrt(a * b * c);  // equal volume
      inertia = Vec3::Constant(0.4 * mass * r * r);
      sub_offset = {Vec3::Zero()};
      sub_radius = {r};
      bound_radius = r;
      n_sub = 1;
      break;
    }
    case ShapeKind::kMultisphere:
    case ShapeKind::kEllipsoid: {
      inertia = Vec3(mass * (b * b + c * c) / 5.0, mass * (a * a + c * c) / 5.0,
                     mass * (a * a + b * b) / 5.0);
      if (s.shape.kind == ShapeKind::kEllipsoid) {
        sub_offset = {Vec3::Zero()};
        bound_radius = ax.maxCoeff();
        sub_radius = {bound_radius};
        n_sub = 1;
      } else {
        // N spheres along the long (x) axis, centres evenly spaced over
        // [-(a - c_min), a - c_min], each the largest sphere inscribed in the
        // ellipsoid at its centre: r(x) = c_min sqrt(1 - x^2 / (a^2 - c_min^2)).
        const int N = s.shape.spheres;
        const double cm = std::min(b, c);
        const double span = a - cm;
        n_sub = N;
        sub_offset.clear();
        sub_radius.clear();
        for (int k = 0; k < N; ++k) {
          const double xk = -span + 2.0 * span * k / (N - 1);
          const double r =
              a > cm ? cm * std::sqrt(std::max(0.0, 1.0 - xk * xk / (a * a - cm * cm))) : cm;
          sub_offset.emplace_back(xk, 0.0, 0.0);
          sub_radius.push_back(r);
        }
        bound_radius = a;
      }
      break;
    }
  }
  // Exact equality: the spheroid's and the clump's I_y and I_z are the
  // same expression of b = c.
  symmetric_top = inertia.y() == inertia.z();
  dt = effectiveTimeStep(s);
  // Since the lists outlive a sphere's passing the skin (listsStale), a
  // thinner skin than the 0.3 minor semi-axes of before lists fewer pairs
  // for a few more rebuilds: multisphere:5 on the reference bed lists
  // 46,000 sphere pairs instead of 81,000 and rebuilds every 75 steps
  // instead of 129: 6.7% fewer instructions a step (callgrind), and
  // 868 -> 964 steps/s on one thread, 1420 -> 1523 on two, 64 -> 72 at
  // 50,000 grains (medians of interleaved rounds, bench/compare_builds.sh).
  skin = s.skin_m > 0 ? s.skin_m : 0.15 * minor_semi_axis;
  pp = makePairParams(s.particle_material, s.particle_material, s.particle_particle);
  pw = makePairParams(s.particle_material, s.wall_material, s.particle_wall);
  const std::size_t nw = s.walls.size();
  wall_angle.assign(nw, 0.0);
  wall_omega.resize(nw);
  wall_frame.resize(nw);
  wall_turned.assign(nw, 0.0);
  wall_is_blade.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) {
    wall_omega[w] = s.walls[w].motion.omega_rad_s;
    wall_frame[w] = wallFrame(s.walls[w], 0.0);
    wall_is_blade[w] = std::holds_alternative<BladeWall>(s.walls[w].shape) ? 1 : 0;
  }
  addBodies(s.particles);
  scene.particles.clear();  // the World owns the state from here on
}

void EngineBase::addBodies(std::span<const ParticleState> ps) {
  // Sized once, so the arrays hold what they need and not up to twice it
  // (as growth by doubling would leave them; memory is reported by capacity).
  const std::size_t n = x.size() + ps.size();
  const bool ellipsoid = scene.shape.kind == ShapeKind::kEllipsoid;
  x.reserve(n);
  v.reserve(n);
  q.reserve(n);
  if (ellipsoid) R.reserve(n);
  if (ellipsoid) M.reserve(n);
  L.reserve(n);
  omega.reserve(n);
  sums.reserve(n);
  tag.reserve(n);
  lost.reserve(n);
  id_of.reserve(n);
  slot_of.reserve(n);
  travel.reserve(n);
  for (const ParticleState& p : ps) {
    x.push_back(p.position);
    v.push_back(p.velocity);
    const Quat qn = p.orientation.normalized();
    q.push_back(qn);
    const Mat3 Rm = qn.toRotationMatrix();
    if (ellipsoid) R.push_back(Rm);            // a clump's follows from q (clumpRotation)
    if (ellipsoid) M.push_back(Mat3::Zero());  // the shape matrix, ellipsoids only
    // L = R I R^T omega (world frame).
    L.push_back(Rm * inertia.asDiagonal() * Rm.transpose() * p.angular_velocity);
    omega.push_back(p.angular_velocity);
    sums.push_back(BodySums{});
    tag.push_back(p.tag);
    lost.push_back(0);
    // Appended in the next slot; the next reorder (at the priming step)
    // places them.
    id_of.push_back(static_cast<std::int32_t>(id_of.size()));
    slot_of.push_back(static_cast<std::int32_t>(slot_of.size()));
    travel.push_back(0.0);
  }
  sx_built.assign(x.size() * static_cast<std::size_t>(n_sub), Vec3::Zero());
  pairs = PairList{};
  cands = WallCandidates{};
  primed = false;
  need_rebuild = true;
}

std::size_t EngineBase::bodyBytes() const {
  return bodyScratchBytes() + capacityBytes(x, v, L, omega, sums, q, M, R, travel, tag, lost, sx,
                                            sx_built, sphere_body, sphere_radius, id_of, slot_of,
                                            sphere_was);
}

std::size_t EngineBase::pairBytes() const {
  return pairScratchBytes() +
         capacityBytes(
             pairs.a, pairs.b, pairs.first_offset, pairs.delta_t, pairs.warm_n, pairs.warm_ok,
             pairs.R_used, pairs.touching, pairs.apart_until, contact_overlap, contact_offset,
             contact_slot, touching_slots, contact_fill, cands.offset, cands.wall, cands.touched,
             spare_pairs.b, spare_pairs.first_offset, spare_pairs.delta_t, spare_pairs.warm_n,
             spare_pairs.warm_ok, spare_pairs.R_used, spare_pairs.touching, spare_pairs.apart_until,
             spare_cands.offset, spare_cands.wall, spare_cands.touched, cands.wake,
             spare_cands.wake, cands.touching, spare_cands.touching, wall_turned);
}

// --- Checkpoint format ---------------------------------------------------
// "USTIRWD1", then u32 version, then the fields in the order written below,
// little-endian doubles and integers as in memory (x86-64). Version 2 adds
// id_of (the particle in each slot) at the end; version 1 (bodies in id
// order) is still read.

namespace {
constexpr char kMagic[8] = {'U', 'S', 'T', 'I', 'R', 'W', 'D', '1'};
constexpr std::uint32_t kVersion = 2;

struct Writer {
  std::vector<std::uint8_t>& out;
  template <typename T>
  void pod(const T& v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    out.insert(out.end(), p, p + sizeof(T));
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    pod(static_cast<std::uint64_t>(v.size()));
    if (v.empty()) return;
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    out.insert(out.end(), p, p + sizeof(T) * v.size());
  }
};

struct Reader {
  const std::vector<std::uint8_t>& in;
  std::size_t pos = 0;
  bool ok = true;
  template <typename T>
  void pod(T& v) {
    if (pos + sizeof(T) > in.size()) {
      ok = false;
      return;
    }
    std::memcpy(static_cast<void*>(&v), in.data() + pos, sizeof(T));
    pos += sizeof(T);
  }
  template <typename T>
  void vec(std::vector<T>& v) {
    std::uint64_t n = 0;
    pod(n);
    if (!ok || n > (in.size() - pos) / sizeof(T)) {
      ok = false;
      return;
    }
    v.resize(n);
    if (n > 0) std::memcpy(static_cast<void*>(v.data()), in.data() + pos, sizeof(T) * n);
    pos += sizeof(T) * n;
  }
};
}  // namespace

void EngineBase::serialize(std::vector<std::uint8_t>& out) const {
  out.insert(out.end(), kMagic, kMagic + 8);
  Writer w{out};
  w.pod(kVersion);
  w.pod(static_cast<std::int32_t>(scene.shape.kind));
  w.pod(static_cast<std::int32_t>(n_sub));
  w.pod(t);
  w.pod(step_count);
  w.pod(static_cast<std::uint8_t>(primed));
  w.pod(lost_count);
  w.vec(x);
  w.vec(v);
  w.vec(L);
  {  // the sums' F and T, as two arrays of 3-vectors
    std::vector<Vec3> F(sums.size()), T(sums.size());
    for (std::size_t i = 0; i < sums.size(); ++i) {
      F[i] = sums[i].F;
      T[i] = sums[i].T;
    }
    w.vec(F);
    w.vec(T);
  }
  w.vec(q);
  w.vec(tag);
  w.vec(lost);
  w.vec(sx_built);
  w.vec(wall_angle);
  w.vec(wall_omega);
  w.vec(pairs.a);
  w.vec(pairs.b);
  w.vec(pairs.first_offset);
  w.vec(pairs.delta_t);
  w.vec(pairs.warm_n);
  w.vec(pairs.warm_ok);
  w.vec(pairs.R_used);
  w.vec(cands.offset);
  w.vec(cands.wall);
  {  // the candidates' histories and R*, one per candidate (zero if apart)
    const std::size_t nw = cands.wall.size();
    std::vector<Vec3> delta_t(nw, Vec3::Zero());
    std::vector<double> R_used(scene.shape.kind == ShapeKind::kEllipsoid ? nw : 0, 0.0);
    for (const WallCandidates::History& e : cands.touched) {
      const std::size_t k = static_cast<std::size_t>(e.candidate);
      delta_t[k] = e.delta_t;
      if (!R_used.empty()) R_used[k] = e.R_used;
    }
    w.vec(delta_t);
    w.vec(R_used);
  }
  w.vec(id_of);
}

Status EngineBase::deserialize(const std::vector<std::uint8_t>& in) {
  if (in.size() < 8 || std::memcmp(in.data(), kMagic, 8) != 0)
    return Error{Error::Kind::kInternal, "checkpoint: not a ustir world (bad magic)"};
  Reader r{in, 8};
  std::uint32_t version = 0;
  std::int32_t kind = 0, nsub = 0;
  std::uint8_t prim = 0;
  r.pod(version);
  if (version != kVersion && version != 1)
    return Error{Error::Kind::kInternal,
                 "checkpoint: version " + std::to_string(version) + " is not supported"};
  r.pod(kind);
  r.pod(nsub);
  if (kind != static_cast<std::int32_t>(scene.shape.kind) || nsub != n_sub)
    return Error{Error::Kind::kInternal, "checkpoint: made with another shape model"};
  r.pod(t);
  r.pod(step_count);
  r.pod(prim);
  r.pod(lost_count);
  r.vec(x);
  r.vec(v);
  r.vec(L);
  std::vector<Vec3> F, T;
  r.vec(F);
  r.vec(T);
  r.vec(q);
  r.vec(tag);
  r.vec(lost);
  r.vec(sx_built);
  r.vec(wall_angle);
  r.vec(wall_omega);
  r.vec(pairs.a);
  r.vec(pairs.b);
  r.vec(pairs.first_offset);
  r.vec(pairs.delta_t);
  r.vec(pairs.warm_n);
  r.vec(pairs.warm_ok);
  r.vec(pairs.R_used);
  r.vec(cands.offset);
  r.vec(cands.wall);
  std::vector<Vec3> cand_delta_t;  // one per candidate: all count as touched (below)
  std::vector<double> cand_R_used;
  r.vec(cand_delta_t);
  r.vec(cand_R_used);
  const std::size_t nb = x.size();
  if (version >= 2) {
    r.vec(id_of);
  } else {
    id_of.resize(nb);
    for (std::size_t k = 0; k < nb; ++k) id_of[k] = static_cast<std::int32_t>(k);
  }
  if (!r.ok || r.pos != in.size() || v.size() != nb || L.size() != nb || F.size() != nb ||
      T.size() != nb || q.size() != nb || tag.size() != nb || lost.size() != nb ||
      id_of.size() != nb || wall_angle.size() != scene.walls.size() ||
      cand_delta_t.size() != cands.wall.size() ||
      cand_R_used.size() !=
          (scene.shape.kind == ShapeKind::kEllipsoid ? cands.wall.size() : std::size_t{0}))
    return Error{Error::Kind::kInternal, "checkpoint: truncated or inconsistent"};
  slot_of.assign(nb, -1);
  for (std::size_t k = 0; k < nb; ++k) {
    const std::int32_t id = id_of[k];
    if (id < 0 || static_cast<std::size_t>(id) >= nb || slot_of[static_cast<std::size_t>(id)] >= 0)
      return Error{Error::Kind::kInternal, "checkpoint: the slots are not a permutation"};
    slot_of[static_cast<std::size_t>(id)] = static_cast<std::int32_t>(k);
  }
  sphere_was.clear();
  primed = prim != 0;
  R.assign(scene.shape.kind == ShapeKind::kEllipsoid ? nb : 0, Mat3::Identity());
  M.assign(scene.shape.kind == ShapeKind::kEllipsoid ? nb : 0, Mat3::Zero());
  omega.assign(nb, Vec3::Zero());
  sums.assign(nb, BodySums{});
  for (std::size_t i = 0; i < nb; ++i) {
    sums[i].F = F[i];
    sums[i].T = T[i];
  }
  for (std::size_t w = 0; w < wall_angle.size(); ++w)
    wall_frame[w] = wallFrame(scene.walls[w], wall_angle[w]);
  // Derived per-body quantities are recomputed by the engine before use.
  const std::size_t np = pairs.a.size();
  pairs.touching.assign(np, 1);  // unknown: the first step clears those apart
  pairs.apart_until.assign(scene.shape.kind == ShapeKind::kEllipsoid ? np : 0, 0.0);
  travel.assign(nb, 0.0);
  cands.wake.assign(cands.wall.size(), 0.0);    // with wall_turned from 0: all tested anew
  cands.touching.assign(cands.wall.size(), 1);  // unknown, as for the pairs
  cands.touched.resize(cands.wall.size());
  for (std::size_t k = 0; k < cands.touched.size(); ++k) {
    cands.touched[k].delta_t = cand_delta_t[k];
    cands.touched[k].R_used = cand_R_used.empty() ? 0.0 : cand_R_used[k];
    cands.touched[k].candidate = static_cast<std::int32_t>(k);
  }
  wall_turned.assign(wall_angle.size(), 0.0);
  // The body incidence lists and R, M, omega, sphere centres follow from
  // the restored state at the first step (the pair list itself is kept, so
  // the run continues bit for bit).
  need_rebuild = false;
  restored = true;
  return okStatus();
}

}  // namespace ustir::core
