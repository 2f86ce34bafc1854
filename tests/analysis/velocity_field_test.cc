// Velocity vector field binning (Figs. 5-7 of Liu et al., Acta Phys. Sin.
// 64, 114501 (2015)): v_c = (1/N_c) sum_{p in c} (v_x, v_y) per XY cell.
#include "core/analysis/velocity_field.h"

#include <gtest/gtest.h>

#include <vector>

namespace ustir::core::analysis {
namespace {

GridSpec twoByTwo() {
  GridSpec g;
  g.nx = 2;
  g.ny = 2;
  g.x_min_m = 0.0;
  g.y_min_m = 0.0;
  g.dx_m = 0.01;
  g.dy_m = 0.01;
  g.z_center_m = 0.0;
  g.dz_m = 0.002;
  return g;
}

// Hand-computed means, all exactly representable: tolerance 0 (EXPECT_EQ).
TEST(VelocityField, MeansPerCellAreExact) {
  const GridSpec g = twoByTwo();
  const std::vector<Eigen::Vector3d> x = {
      {0.002, 0.003, 0.0}, {0.007, 0.008, 0.0},                       // cell (0,0)
      {0.015, 0.005, 0.0},                                            // cell (1,0)
      {0.012, 0.012, 0.0}, {0.018, 0.018, 0.0}, {0.015, 0.011, 0.0},  // cell (1,1)
      {0.025, 0.005, 0.0},                                            // right of the grid
      {0.005, 0.015, 0.5},                                            // cell (0,1), off the slab
  };
  const std::vector<Eigen::Vector3d> v = {
      {1.0, 0.0, 9.0}, {3.0, 2.0, 9.0}, {-1.0, 5.0, 0.0}, {0.0, 0.0, 0.0},
      {0.0, 3.0, 0.0}, {3.0, 0.0, 0.0}, {7.0, 7.0, 7.0},  {0.5, -0.25, 0.0},
  };
  Result<VelocityField> f = binVelocityField(x, v, g, SlabFilter::kSlabOnly);
  ASSERT_TRUE(f.ok()) << f.error().message;
  ASSERT_EQ(f->count.size(), 4u);
  EXPECT_EQ(f->count, (std::vector<int>{2, 1, 0, 3}));
  EXPECT_EQ(f->vx_m_s, (std::vector<double>{2.0, -1.0, 0.0, 1.0}));
  EXPECT_EQ(f->vy_m_s, (std::vector<double>{1.0, 5.0, 0.0, 1.0}));

  // Without the slab filter the off-slab particle fills cell (0,1).
  Result<VelocityField> all = binVelocityField(x, v, g, SlabFilter::kAllZ);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->count[2], 1);
  EXPECT_EQ(all->vx_m_s[2], 0.5);
  EXPECT_EQ(all->vy_m_s[2], -0.25);
}

// A rigid rotation v = omega e_z x r (omega = 3 rad/s) sampled at four
// points placed symmetrically about each cell centre: the field is linear,
// so each cell mean equals the field at the centre, v = omega (-y_c, x_c).
// Tolerance 1e-15 m/s (a few ulp of |v| ~ 0.1 m/s).
TEST(VelocityField, RigidRotationGivesCentreVelocity) {
  const GridSpec g;              // paper grid
  constexpr double omega = 3.0;  // [rad/s]
  std::vector<Eigen::Vector3d> x, v;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const double xc = g.x_min_m + (ix + 0.5) * g.dx_m, yc = g.y_min_m + (iy + 0.5) * g.dy_m;
      for (auto [ox, oy] : {std::pair{0.003, 0.0}, {-0.003, 0.0}, {0.0, 0.004}, {0.0, -0.004}}) {
        x.emplace_back(xc + ox, yc + oy, g.z_center_m);
        v.emplace_back(-omega * (yc + oy), omega * (xc + ox), 0.0);
      }
    }
  }
  Result<VelocityField> f = binVelocityField(x, v, g);
  ASSERT_TRUE(f.ok()) << f.error().message;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const auto c = static_cast<std::size_t>(iy * g.nx + ix);
      EXPECT_EQ(f->count[c], 4);
      EXPECT_NEAR(f->vx_m_s[c], -omega * f->cellCenterY(iy), 1e-15);
      EXPECT_NEAR(f->vy_m_s[c], omega * f->cellCenterX(ix), 1e-15);
    }
  }
}

TEST(VelocityField, RejectsMismatchedSizes) {
  const std::vector<Eigen::Vector3d> x(3, Eigen::Vector3d::Zero()), v(2, Eigen::Vector3d::Zero());
  EXPECT_FALSE(binVelocityField(x, v, GridSpec{}).ok());
}

}  // namespace
}  // namespace ustir::core::analysis
