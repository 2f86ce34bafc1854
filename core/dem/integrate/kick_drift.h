// Stage 1 of the step: the first half kick and the drift (velocity Verlet),
//   v += a dt/2, L += T dt/2; x += v dt;
// free rotation in closed form for a symmetric top (I_y = I_z,
// rigid::kickDriftTop), else by the symmetric splitting of Dullweber,
// Leimkuhler & McLachlan (J. Chem. Phys. 107, 5840, 1997); then the
// quantities derived from (x, q): rotation and shape matrices, angular
// velocity, sphere centres. Bodies leaving the domain are parked and
// counted lost. Clumps that are symmetric tops go four at a time through
// AVX2 lanes, with the same operations as one at a time, so the same bits.
#pragma once

#include <atomic>
#include <cstddef>
#include <mutex>
#include <type_traits>

#include "core/dem/integrate/rigid.h"
#include "core/dem/lanes.h"
#include "core/dem/scene.h"
#include "core/dem/state/bodies.h"
#include "core/dem/state/grain_model.h"
#include "core/dem/state/moved.h"
#include "core/dem/state/spheres.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"

namespace ustir::core {

// Free rotation of a rigid body over dt by the splitting
// x(dt/2) y(dt/2) z(dt) y(dt/2) x(dt/2), each factor an exact rotation
// about one body axis: L_b,k stays, the other two components of the
// body-frame angular momentum L_b (kg m^2/s) turn by -theta, theta =
// tau L_b,k / I_k. It is symplectic and time-reversible: |L| is conserved
// to round-off and the energy error stays bounded, O(dt^2).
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

// Whether p lies outside the box [lo, hi] (a NaN coordinate counts as inside
// here; the health check catches it).
inline bool outside(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  return p.x() < lo.x() || p.y() < lo.y() || p.z() < lo.z() || p.x() > hi.x() || p.y() > hi.y() ||
         p.z() > hi.z();
}

template <typename Shape>
class Integrator {
 public:
  // What the integrator reads besides the bodies and spheres.
  struct Params {
    const SceneDef& scene;
    const GrainModel& grain;
    double dt, skin;
  };

  // Orientation-dependent quantities and sphere centres from (x, q), for
  // every body (at the start and after a restore).
  void updateDerived(Executor& ex, const Params& p, Bodies& b, Spheres& sp) const {
    const std::size_t nb = b.size();
    const std::size_t ns = nb * static_cast<std::size_t>(p.grain.n_sub);
    sp.sx.resize(ns);
    if constexpr (kIsClump<Shape>) {
      // Tables, so the pair loop does no integer division.
      const std::size_t n_sub = static_cast<std::size_t>(p.grain.n_sub);
      sp.sphere_body.resize(ns);
      sp.inv_per_body = 1.0 / static_cast<double>(n_sub);
      sp.sphere_radius.resize(ns);
      for (std::size_t s = 0; s < ns; ++s) {
        sp.sphere_body[s] = static_cast<std::int32_t>(s / n_sub);
        sp.sphere_radius[s] = p.grain.sub_radius[s % n_sub];
      }
    }
    ex.parallelFor(nb, [&](std::size_t b0, std::size_t b1) {
      for (std::size_t i = b0; i < b1; ++i) derivedOf(p, b, sp, i);
    });
  }

  // The first half kick and the drift of every live body; the spheres'
  // displacements since the rebuild go to `moved`. Returns true when a
  // body left the domain (it is parked: the lists must be rebuilt).
  bool kickDrift(Executor& ex, const Params& p, Bodies& b, Spheres& sp, Moved& moved) {
    const double dt = p.dt;
    const double h = 0.5 * dt;
    const Vec3 g = p.scene.gravity;
    const double inv_m = 1.0 / p.grain.mass;
    const Vec3 lo = p.scene.domain_min, hi = p.scene.domain_max;
    const Vec3 inertia = p.grain.inertia;
    const Vec3 inv_inertia = inertia.cwiseInverse();
    const double inv_inertia_sum = inv_inertia.sum();
    const double bound_radius = p.grain.bound_radius;
    const bool symmetric_top = p.grain.symmetric_top;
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
    moved.top = Top2{};
    moved.fast.clear();
    ex.parallelFor(b.size(), [&](std::size_t b0, std::size_t b1) {
      bool local_lost = false;
      Moved seen;
      std::size_t i0 = b0;
      if constexpr (kIsClump<Shape>) {
        if (symmetric_top) {
#if USTIR_HAVE_LANES
          if (contactKernel() == ContactKernel::kAvx2)
            i0 = kickDriftTopsAvx2(p, top, b, sp, b0, b1, lo, hi, local_lost, seen);
#endif
          for (; i0 < b1; ++i0)
            if (!b.lost[i0]) kickDriftTopOf(p, top, b, sp, i0, lo, hi, local_lost, seen);
        }
      }
      for (std::size_t i = i0; i < b1; ++i) {
        if (b.lost[i]) continue;
        b.v[i] += (b.sums[i].F * inv_m + g) * h;
        b.L[i] += b.sums[i].T * h;
        b.x[i] += b.v[i] * dt;
        if constexpr (Shape::kRotates) {
          Vec3 Lb;
          if constexpr (Shape::kEllipsoid) {
            Lb = b.R[i].transpose() * b.L[i];
          } else {
            Lb = clumpRotation(b, i).transpose() * b.L[i];
          }
          if constexpr (Shape::kEllipsoid) {
            // The splitting's five factors turn by at most |L| dt/(2 I_k),
            // |L| dt/(2 I_k), ... : in all at most |L| dt sum_k 1/I_k (rad);
            // the symmetric top's two by |L| dt / I_t and
            // |L_x| |1/I_x - 1/I_t| dt, again at most that.
            b.travel[i] += (b.v[i].norm() + bound_radius * Lb.norm() * inv_inertia_sum) * dt;
          }
          if (symmetric_top) {
            rigid::freeRotationSymmetric(b.q[i].coeffs().data(), Lb.data(), inv_inertia.data(), dt);
          } else {
            freeRotation(b.q[i], Lb, inv_inertia, dt);
          }
        }
        if (outside(b.x[i], lo, hi)) local_lost = true;
        derivedOf(p, b, sp, i);
        noteMoved(p, sp, i, seen);
      }
      if (local_lost) any_lost.store(true, std::memory_order_relaxed);
      // Merging top-2 lists is order-independent: deterministic.
      std::lock_guard<std::mutex> lock(moved_mutex_);
      moved.merge(seen);
    });
    if (!any_lost.load()) return false;
    bool parked = false;
    for (std::size_t i = 0; i < b.size(); ++i) {
      if (b.lost[i]) continue;
      if (outside(b.x[i], lo, hi)) {
        b.lost[i] = 1;
        ++b.lost_count;
        b.v[i].setZero();
        b.L[i].setZero();
        b.omega[i].setZero();
        b.sums[i].F.setZero();
        b.sums[i].T.setZero();
        parked = true;
      }
    }
    return parked;
  }

 private:
  std::mutex moved_mutex_;

  static void derivedOf(const Params& p, Bodies& b, Spheres& sp, std::size_t i) {
    if constexpr (Shape::kEllipsoid) {
      rigid::rotationAndSpin(b.q[i].coeffs().data(), b.L[i].data(), p.grain.inertia.data(),
                             b.R[i].data(), b.omega[i].data());
      b.M[i] = b.R[i] * p.scene.semi_axes.cwiseAbs2().asDiagonal() * b.R[i].transpose();
      sp.sx[i] = b.x[i];
    } else if constexpr (Shape::kRotates) {
      double Rc[9];
      rigid::rotationAndSpin(b.q[i].coeffs().data(), b.L[i].data(), p.grain.inertia.data(), Rc,
                             b.omega[i].data());
      placeSpheres(p, b.x[i].data(), Rc, sp.sx[i * spheresPerBody<Shape>(sp)].data(), 0,
                   [](std::size_t, const double*) {});
    } else {
      b.omega[i] = b.L[i] / p.grain.inertia.x();
      sp.sx[i] = b.x[i];
    }
  }

  // Clump sphere centres from the body's centre x and rotation R (column
  // by column; T = double, one body, or lanes::V, four): the spheres lie on
  // the body x axis (GrainModel), so R times an offset is R's first column
  // times its length, without the zero terms. Sphere k goes to
  // s + k * 3 + l * stride doubles for lane l; seen(k, centre) sees each.
  template <typename T, typename Seen>
  [[gnu::always_inline]] static inline void placeSpheres(const Params& p, const T* xc, const T* Rc,
                                                         double* s, std::size_t stride,
                                                         Seen&& seen) {
    const std::size_t per = static_cast<std::size_t>(p.grain.n_sub);
    for (std::size_t k = 0; k < per; ++k) {
      const double off = p.grain.sub_offset[k].x();
      const T c[3] = {xc[0] + off * Rc[0], xc[1] + off * Rc[1], xc[2] + off * Rc[2]};
      seen(k, c);
      if constexpr (std::is_same_v<T, double>) {
        for (int j = 0; j < 3; ++j) s[3 * k + static_cast<std::size_t>(j)] = c[j];
      } else {
#if USTIR_HAVE_LANES
        lanes::storeRecords<3>(c, s + 3 * k, stride);
#endif
      }
    }
  }

  // Adds the displacements of body i's spheres since the rebuild to m.
  static inline void noteMoved(const Params& p, const Spheres& sp, std::size_t i, Moved& m) {
    const double half_skin2 = 0.25 * p.skin * p.skin;
    const std::size_t per = spheresPerBody<Shape>(sp);
    for (std::size_t s = i * per; s < (i + 1) * per; ++s) {
      const double d2 = (sp.sx[s] - sp.sx_built[s]).squaredNorm();
      m.top.add(d2, i);
      if (d2 > half_skin2) [[unlikely]]
        m.fast.push_back(static_cast<std::int32_t>(s));
    }
  }

  // Clump i's rotation, from its q: the same function of q that derivedOf
  // takes it by, so the same bits (not kept per body: it would be 72 bytes
  // per body read and written each step).
  static inline Mat3 clumpRotation(const Bodies& b, std::size_t i) {
    Mat3 Rc;
    rigid::rotationMatrix(b.q[i].coeffs().data(), Rc.data());
    return Rc;
  }

  // Stage 1 of clump i, a symmetric top (rigid::kickDriftTop).
  static inline void kickDriftTopOf(const Params& p, const rigid::TopStep& top, Bodies& b,
                                    Spheres& sp, std::size_t i, const Vec3& lo, const Vec3& hi,
                                    bool& any_outside, Moved& m) {
    double Rc[9];
    rigid::rotationMatrix(b.q[i].coeffs().data(), Rc);
    rigid::kickDriftTop(top, b.sums[i].F.data(), b.sums[i].T.data(), b.x[i].data(), b.v[i].data(),
                        b.L[i].data(), b.q[i].coeffs().data(), Rc, b.omega[i].data());
    placeSpheres(p, b.x[i].data(), Rc, sp.sx[i * spheresPerBody<Shape>(sp)].data(), 0,
                 [](std::size_t, const double*) {});
    if (outside(b.x[i], lo, hi)) any_outside = true;
    noteMoved(p, sp, i, m);
  }

#if USTIR_HAVE_LANES
  // The same for the clumps of [b0, b1), four at a time, in AVX2 lanes
  // (the same operations as kickDriftTopOf, so the same state bit for
  // bit); four with a lost one among them go one at a time. Returns where
  // it stopped (the last zero to three are the caller's).
  [[gnu::target("avx2")]] static std::size_t kickDriftTopsAvx2(
      const Params& p, const rigid::TopStep& top, Bodies& b, Spheres& sp, std::size_t b0,
      std::size_t b1, const Vec3& lo, const Vec3& hi, bool& any_outside, Moved& m) {
    using lanes::V;
    constexpr std::size_t kW = lanes::kWidth;
    const std::size_t per = spheresPerBody<Shape>(sp), per_s = 3 * per;
    const double half_skin2 = 0.25 * p.skin * p.skin;
    std::size_t i = b0;
    for (; i + kW <= b1; i += kW) {
      if (b.lost[i] | b.lost[i + 1] | b.lost[i + 2] | b.lost[i + 3]) {
        for (std::size_t j = i; j < i + kW; ++j)
          if (!b.lost[j]) kickDriftTopOf(p, top, b, sp, j, lo, hi, any_outside, m);
        continue;
      }
      V f[3], tq[3], xl[3], vl[3], Ll[3], ql[4], Rl[9], wl[3];
      lanes::loadRecords<3>(b.sums[i].F.data(), kSumsStride, f);
      lanes::loadRecords<3>(b.sums[i].T.data(), kSumsStride, tq);
      lanes::loadRecords<3>(b.x[i].data(), 3, xl);
      lanes::loadRecords<3>(b.v[i].data(), 3, vl);
      lanes::loadRecords<3>(b.L[i].data(), 3, Ll);
      lanes::loadRecords<4>(b.q[i].coeffs().data(), 4, ql);
      rigid::rotationMatrix(ql, Rl);
      rigid::kickDriftTop(top, f, tq, xl, vl, Ll, ql, Rl, wl);
      lanes::storeRecords<3>(xl, b.x[i].data(), 3);
      lanes::storeRecords<3>(vl, b.v[i].data(), 3);
      lanes::storeRecords<3>(Ll, b.L[i].data(), 3);
      lanes::storeRecords<4>(ql, b.q[i].coeffs().data(), 4);
      lanes::storeRecords<3>(wl, b.omega[i].data(), 3);
      // noteMoved's tests, on the largest displacement of each body (the
      // top two do not depend on which of a body's spheres is added).
      V worst = V{};
      const double* built = sp.sx_built[i * per].data();
      placeSpheres(
          p, xl, Rl, sp.sx[i * per].data(),
          per_s, [&](std::size_t k, const V* c) __attribute__((always_inline)) {
            V bk[3];
            lanes::loadRecords<3>(built + 3 * k, per_s, bk);
            const V dx = c[0] - bk[0], dy = c[1] - bk[1], dz = c[2] - bk[2];
            const V d2 = (dx * dx + dy * dy) + dz * dz;
            worst = d2 > worst ? d2 : worst;
            if (const int fast = lanes::signMask(d2 > half_skin2)) [[unlikely]]
              for (std::size_t l = 0; l < kW; ++l)
                if ((fast >> l) & 1) m.fast.push_back(static_cast<std::int32_t>((i + l) * per + k));
          });
      for (std::size_t l = 0; l < kW; ++l) m.top.add(worst[l], i + l);
      for (std::size_t j = i; j < i + kW; ++j)
        if (outside(b.x[j], lo, hi)) any_outside = true;
    }
    return i;
  }
#endif
};

}  // namespace ustir::core
