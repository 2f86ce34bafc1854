// Trajectory recording for the single-particle paths of Fig. 4 of Liu et
// al., Acta Phys. Sin. 64, 114501 (2015).
#include "core/analysis/trajectory.h"

#include <gtest/gtest.h>

#include <vector>

namespace ustir::core::analysis {
namespace {

// Particle 1 moves (0,0,0) -> (3,4,0) mm -> (3,4,12) mm: path length
// 5 + 12 = 17 mm; tolerance 1e-15 m.
TEST(Trajectory, RecordsSamplesAndMeasuresThePath) {
  const std::vector<int> tracked = {1, 0};
  std::vector<Trajectory> tr = makeTrajectories(tracked);
  std::vector<Eigen::Vector3d> x = {{9, 9, 9}, {0, 0, 0}};
  ASSERT_TRUE(recordTrajectories(tr, 0.0, x).ok());
  x[1] = {0.003, 0.004, 0.0};
  ASSERT_TRUE(recordTrajectories(tr, 0.1, x).ok());
  x[1] = {0.003, 0.004, 0.012};
  ASSERT_TRUE(recordTrajectories(tr, 0.2, x).ok());
  ASSERT_EQ(tr.size(), 2u);
  EXPECT_EQ(tr[0].particle, 1);
  ASSERT_EQ(tr[0].samples.size(), 3u);
  EXPECT_EQ(tr[0].samples[2].t_s, 0.2);
  EXPECT_EQ(tr[0].samples[2].z_m, 0.012);
  EXPECT_NEAR(pathLength(tr[0]), 0.017, 1e-15);
  EXPECT_EQ(pathLength(tr[1]), 0.0);
  const XyPath p = xyPath(tr[0]);
  EXPECT_EQ(p.x_m, (std::vector<double>{0.0, 0.003, 0.003}));
  EXPECT_EQ(p.y_m, (std::vector<double>{0.0, 0.004, 0.004}));
}

TEST(Trajectory, RejectsAnIndexOutOfRange) {
  const std::vector<int> tracked = {5};
  std::vector<Trajectory> tr = makeTrajectories(tracked);
  const std::vector<Eigen::Vector3d> x(2, Eigen::Vector3d::Zero());
  EXPECT_FALSE(recordTrajectories(tr, 0.0, x).ok());
  EXPECT_TRUE(tr[0].samples.empty());
}

}  // namespace
}  // namespace ustir::core::analysis
