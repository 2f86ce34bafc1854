// Legacy ASCII VTK POLYDATA writer: the output parses back with the
// declared counts and the values round-trip exactly (max_digits10).
#include "core/analysis/vtk_writer.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

namespace ustir::core::analysis {
namespace {

// Reads a keyword line "KEY a b c" and checks the keyword.
std::vector<std::string> readHeader(std::istream& in, const std::string& key) {
  std::string line;
  while (std::getline(in, line) && line.empty()) {
  }
  std::istringstream words(line);
  std::vector<std::string> out;
  for (std::string w; words >> w;) out.push_back(w);
  EXPECT_FALSE(out.empty());
  if (!out.empty()) {
    EXPECT_EQ(out[0], key) << line;
  }
  return out;
}

std::vector<double> readNumbers(std::istream& in, std::size_t count) {
  std::vector<double> v(count);
  for (double& d : v) in >> d;
  EXPECT_TRUE(in.good());
  in.ignore(1, '\n');
  return v;
}

TEST(VtkWriter, ParsesBackWithAllFields) {
  const std::vector<Eigen::Vector3d> x = {{0.001, -0.02, 0.041}, {1.0 / 3.0, 0.0, 0.08}, {0, 0, 0}};
  const std::vector<Eigen::Quaterniond> q = {
      Eigen::Quaterniond(1, 0, 0, 0),
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Quaterniond(0.5, 0.5, 0.5, 0.5)};
  const std::vector<Eigen::Vector3d> v = {{0.1, 0.2, 0.3}, {-1e-3, 2.5, 0}, {0, 0, -9.81}};
  const std::vector<int> layers = {0, 1, 1};
  const std::vector<int> ids = {7, 42, 4999};
  Result<std::string> text = vtkString({x, q, v, layers, ids, 1.25});
  ASSERT_TRUE(text.ok()) << text.error().message;

  std::istringstream in(*text);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "# vtk DataFile Version 3.0");
  std::getline(in, line);
  EXPECT_NE(line.find("t=1.25 s"), std::string::npos);
  EXPECT_LT(line.size(), 256u);  // legacy title line limit
  std::getline(in, line);
  EXPECT_EQ(line, "ASCII");
  std::getline(in, line);
  EXPECT_EQ(line, "DATASET POLYDATA");

  auto h = readHeader(in, "POINTS");
  ASSERT_EQ(h.size(), 3u);
  EXPECT_EQ(h[1], "3");
  const auto pts = readNumbers(in, 9);
  for (std::size_t i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(pts[3 * i + k], x[i][k]);
  }
  h = readHeader(in, "VERTICES");
  EXPECT_EQ(h[1], "3");
  EXPECT_EQ(h[2], "6");
  const auto verts = readNumbers(in, 6);
  EXPECT_EQ(verts[4], 1.0);
  EXPECT_EQ(verts[5], 2.0);
  h = readHeader(in, "POINT_DATA");
  EXPECT_EQ(h[1], "3");
  h = readHeader(in, "SCALARS");
  EXPECT_EQ(h[1], "orientation");
  EXPECT_EQ(h[3], "4");
  readHeader(in, "LOOKUP_TABLE");
  const auto quat = readNumbers(in, 12);
  for (std::size_t i = 0; i < 3; ++i) {  // order w x y z
    EXPECT_EQ(quat[4 * i + 0], q[i].w());
    EXPECT_EQ(quat[4 * i + 1], q[i].x());
    EXPECT_EQ(quat[4 * i + 2], q[i].y());
    EXPECT_EQ(quat[4 * i + 3], q[i].z());
  }
  h = readHeader(in, "VECTORS");
  EXPECT_EQ(h[1], "velocity");
  const auto vel = readNumbers(in, 9);
  EXPECT_EQ(vel[8], -9.81);
  EXPECT_EQ(vel[3], -1e-3);
  h = readHeader(in, "SCALARS");
  EXPECT_EQ(h[1], "layer");
  EXPECT_EQ(h[2], "int");
  readHeader(in, "LOOKUP_TABLE");
  EXPECT_EQ(readNumbers(in, 3), (std::vector<double>{0, 1, 1}));
  h = readHeader(in, "SCALARS");
  EXPECT_EQ(h[1], "id");
  readHeader(in, "LOOKUP_TABLE");
  std::vector<double> id_values(3);
  for (double& d : id_values) in >> d;
  EXPECT_EQ(id_values, (std::vector<double>{7, 42, 4999}));
  std::string rest;
  in >> rest;
  EXPECT_TRUE(rest.empty()) << "trailing text: " << rest;
}

TEST(VtkWriter, DefaultIdsAndSizeChecks) {
  const std::vector<Eigen::Vector3d> x(2, Eigen::Vector3d::Zero()), v(2, Eigen::Vector3d::Zero());
  const std::vector<Eigen::Quaterniond> q(2, Eigen::Quaterniond::Identity());
  const std::vector<int> layers = {0, 1};
  Result<std::string> text = vtkString({x, q, v, layers, {}, 0.0});
  ASSERT_TRUE(text.ok());
  EXPECT_NE(text->find("SCALARS id int 1\nLOOKUP_TABLE default\n0\n1\n"), std::string::npos);
  const std::vector<int> one_layer = {0};
  EXPECT_FALSE(vtkString({x, q, v, one_layer, {}, 0.0}).ok());
}

}  // namespace
}  // namespace ustir::core::analysis
