// Pictures of the mixing study (Liu et al., Acta Phys. Sin. 64, 114501
// (2015): Fig. 3 cross-section, Fig. 4 trajectories, Figs. 5-7 velocity
// field, Fig. 9 / eq. (10) mixing curve). Structural checks only, no
// pixels: the files exist and are non-empty, a PNG has the PNG signature
// and the requested size in its IHDR chunk, an SVG is well-formed XML and
// holds the expected number of data marks, counted by their colour.
#include "plot/plot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/svg_check.h"

namespace ustir::plot {
namespace {

namespace fs = std::filesystem;
using core::Result;
using ::testing::HasSubstr;

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Cairo and fontconfig keep process-wide font caches; free them after the
// last test so that LeakSanitizer (CI sanitizer build) reports no leak.
class PlotCachesEnvironment : public ::testing::Environment {
 public:
  void TearDown() override { releaseProcessCaches(); }
};
[[maybe_unused]] ::testing::Environment* const kPlotCaches =
    ::testing::AddGlobalTestEnvironment(new PlotCachesEnvironment);

fs::path outDir() {
  const fs::path dir = fs::path(::testing::TempDir()) / "ustir_plot_test";
  fs::create_directories(dir);
  return dir;
}

using test_support::countColored;
using test_support::countDashed;
using test_support::parseSvg;
using test_support::SvgElement;

std::vector<SvgElement> parseSvgFile(const fs::path& p) {
  const std::string text = readFile(p);
  EXPECT_THAT(text, HasSubstr("<svg"));
  std::string why;
  std::optional<std::vector<SvgElement>> drawn = parseSvg(text, &why);
  EXPECT_TRUE(drawn.has_value()) << p << ": " << why;
  return drawn.value_or(std::vector<SvgElement>{});
}

// PNG: 8-byte signature, then the IHDR chunk with width and height as
// big-endian 32-bit integers at bytes 16..23 (PNG spec, ISO/IEC 15948).
void expectPng(const fs::path& p, int width, int height) {
  const std::string b = readFile(p);
  ASSERT_GT(b.size(), 33u) << p;
  EXPECT_EQ(b.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(b.substr(12, 4), "IHDR");
  auto be32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
    return static_cast<int>(v);
  };
  EXPECT_EQ(be32(16), width);
  EXPECT_EQ(be32(20), height);
}

std::vector<SeparationSeries> twoRuns() {
  // Eq. (10) with Table 2's 30 rpm coefficients, 11 points, fitted; and a
  // second run of 8 points without a fit.
  SeparationSeries fitted{"30 rpm", {}, {}, std::nullopt, std::nullopt, ""};
  for (int N = 0; N <= 10; ++N) {
    fitted.revolutions.push_back(N);
    fitted.separation_index.push_back(0.0740 + 0.3894 * std::exp(-0.2368 * N));
  }
  core::analysis::ExponentialFit fit;
  fit.s0 = 0.0740;
  fit.a = 0.3894;
  fit.b = 0.2368;
  fit.r_squared = 0.9912;
  fitted.fit = fit;
  SeparationSeries plain{"10 rpm", {}, {}, std::nullopt, std::nullopt, ""};
  for (int N = 0; N < 8; ++N) {
    plain.revolutions.push_back(N);
    plain.separation_index.push_back(0.45 - 0.04 * N);
  }
  return {fitted, plain};
}

TEST(Plot, SeparationCurveSvgHasOneMarkPerPoint) {
  const fs::path p = outDir() / "separation.svg";
  fs::remove(p);
  const auto runs = twoRuns();
  Result<PlotInfo> info = plotSeparationCurve(p.string(), runs, {800, 600, ""});
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 19);
  ASSERT_TRUE(fs::exists(p));
  EXPECT_GT(fs::file_size(p), 0u);
  const auto drawn = parseSvgFile(p);
  // 11 (resp. 8) point markers + 1 legend marker, in the series colour.
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[0]), 11 + 1);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[1]), 8 + 1);
  // The fit curve and its legend swatch are strokes; the unfitted run has none.
  EXPECT_EQ(countColored(drawn, "stroke", kSeriesColors[0]), 2);
  EXPECT_EQ(countColored(drawn, "stroke", kSeriesColors[1]), 0);
}

TEST(Plot, AReferenceCurveIsDashedInItsSeriesColour) {
  const fs::path p = outDir() / "separation-reference.svg";
  fs::remove(p);
  auto runs = twoRuns();
  // The paper's curve beside the unfitted run: one dashed curve and one
  // dashed legend swatch, in that run's colour; nothing else gains a dash.
  core::analysis::ExponentialFit paper;
  paper.s0 = 0.0756;
  paper.a = 0.3857;
  paper.b = 0.2311;
  runs[1].reference = paper;
  runs[1].reference_label = "paper";
  Result<PlotInfo> info = plotSeparationCurve(p.string(), runs, {800, 600, ""});
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 19);
  const auto drawn = parseSvgFile(p);
  EXPECT_EQ(countColored(drawn, "stroke", kSeriesColors[1]), 2);
  EXPECT_EQ(countDashed(drawn), 2);
}

TEST(Plot, SeparationCurvePngHasTheRequestedSize) {
  const fs::path p = outDir() / "separation.png";
  fs::remove(p);
  const auto runs = twoRuns();
  Result<PlotInfo> info = plotSeparationCurve(p.string(), runs, {640, 480, "Fig. 9"});
  ASSERT_TRUE(info.ok()) << info.error().message;
  expectPng(p, 640, 480);
}

std::vector<TrajectoryPath> twoPaths() {
  std::vector<TrajectoryPath> paths(2);
  for (int j = 0; j < 100; ++j) {
    const double t = 0.1 * j;  // [rad]
    paths[0].x_m.push_back(0.02 * std::cos(t));
    paths[0].y_m.push_back(0.02 * std::sin(t) - 0.01);
    paths[1].x_m.push_back(0.01 * std::cos(1.3 * t));
    paths[1].y_m.push_back(0.025 * std::sin(1.3 * t));
  }
  return paths;
}

TEST(Plot, TrajectoriesSvgAndPng) {
  const fs::path svg = outDir() / "trajectories.svg", png = outDir() / "trajectories.png";
  const auto paths = twoPaths();
  Result<PlotInfo> info = plotTrajectories(svg.string(), paths);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 4);
  const auto drawn = parseSvgFile(svg);
  for (int k = 0; k < 2; ++k) {  // unlabelled: no legend; one polyline + one start dot each
    EXPECT_EQ(countColored(drawn, "stroke", kSeriesColors[k]), 1);
    EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[k]), 1);
  }
  ASSERT_TRUE(plotTrajectories(png.string(), paths, {}, {500, 700, ""}).ok());
  expectPng(png, 500, 700);
}

TEST(Plot, VelocityFieldDrawsOneArrowPerMovingCell) {
  // 5 x 8 paper grid; 7 cells hold particles, one of them at rest.
  core::analysis::VelocityField f;
  f.nx = 5;
  f.ny = 8;
  f.x_min_m = -0.03575;
  f.y_min_m = -0.033;
  f.dx_m = 0.0143;
  f.dy_m = 0.0145;
  f.vx_m_s.assign(40, 0.0);
  f.vy_m_s.assign(40, 0.0);
  f.count.assign(40, 0);
  for (int c : {0, 3, 7, 12, 18, 22}) {
    f.count[c] = 5;
    f.vx_m_s[c] = 0.01 * (c + 1);
    f.vy_m_s[c] = -0.02;
  }
  f.count[30] = 2;     // present but at rest: no arrow
  f.vx_m_s[39] = 1.0;  // empty cell with a stale value: ignored
  const fs::path svg = outDir() / "velocity.svg", png = outDir() / "velocity.png";
  Result<PlotInfo> info = plotVelocityField(svg.string(), f);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 6);
  EXPECT_EQ(countColored(parseSvgFile(svg), "stroke", kArrowColor), 6);
  ASSERT_TRUE(plotVelocityField(png.string(), f).ok());
  expectPng(png, 800, 600);
}

TEST(Plot, CrossSectionColoursByLayer) {
  std::vector<core::analysis::ProjectedEllipse> grains;
  for (int i = 0; i < 30; ++i) {
    core::analysis::ProjectedEllipse e;
    e.cx_m = -0.025 + 0.0017 * i;
    e.cy_m = i < 18 ? -0.02 : 0.005;
    e.semi_major_m = 0.0035;
    e.semi_minor_m = 0.0014;
    e.angle_rad = 0.1 * i;
    e.layer = i < 18 ? 0 : 1;
    grains.push_back(e);
  }
  for (ParticleGlyph glyph : {ParticleGlyph::kEllipse, ParticleGlyph::kDot}) {
    const fs::path svg = outDir() / "cross_section.svg";
    Result<PlotInfo> info = plotCrossSection(svg.string(), grains, {}, glyph);
    ASSERT_TRUE(info.ok()) << info.error().message;
    EXPECT_EQ(info->data_marks, 30);
    const auto drawn = parseSvgFile(svg);
    // 18 grey + 12 blue grains, plus one legend swatch per layer.
    EXPECT_EQ(countColored(drawn, "fill", kLayerColors[0]), 18 + 1);
    EXPECT_EQ(countColored(drawn, "fill", kLayerColors[1]), 12 + 1);
  }
  const fs::path png = outDir() / "cross_section.png";
  ASSERT_TRUE(plotCrossSection(png.string(), grains).ok());
  expectPng(png, 800, 600);
}

// Five fidelity settings in three shape groups (group 8 wraps to colour 2),
// two of them on the Pareto front (the other three are each dominated by a
// cheaper, more accurate one); costs span three decades.
std::vector<CostErrorPoint> fiveSettings() {
  return {{"sphere 0.2", 0.004, 0.09, true, 0},
          {"sphere 0.1", 0.02, 0.10, false, 0},
          {"ellipsoid 0.2", 0.05, 0.095, false, 1},
          {"ellipsoid 0.1", 0.6, 0.012, true, 1},
          {"superquadric 0.1", 3.0, 0.015, false, 8}};
}

TEST(Plot, CostErrorDrawsOneDotPerPointInItsGroupColour) {
  const fs::path svg = outDir() / "cost_error.svg", png = outDir() / "cost_error.png";
  fs::remove(svg);
  fs::remove(png);
  const auto points = fiveSettings();
  Result<PlotInfo> info = plotCostError(svg.string(), points, "wall seconds per revolution [s]",
                                        "RMS error of S(N) [-]");
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 5);
  const auto drawn = parseSvgFile(svg);
  // No legend swatches: the dots alone carry the group colours.
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[0]), 2);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[1]), 2);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[2]), 1);
  for (int k = 3; k < 6; ++k) EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[k]), 0);
  // The front polyline and its key below the axes are the only dashed strokes.
  EXPECT_EQ(countDashed(drawn), 2);

  // Undrawable points are skipped, not counted; with no front point there is no front line.
  auto mixed = points;
  for (CostErrorPoint& p : mixed) p.on_front = false;
  mixed.push_back({"free", 0.0, 0.01, true, 2});
  mixed.push_back({"broken", 0.1, std::nan(""), true, 2});
  mixed.push_back({"negative error", 0.1, -0.01, false, 2});
  info = plotCostError(svg.string(), mixed, "cost", "error");
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 5);
  const auto drawn_mixed = parseSvgFile(svg);
  EXPECT_EQ(countColored(drawn_mixed, "fill", kSeriesColors[2]), 1);
  EXPECT_EQ(countDashed(drawn_mixed), 0);

  info = plotCostError(png.string(), points, "cost", "error", {640, 480, "speed against error"});
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 5);
  ASSERT_TRUE(fs::exists(png));
  EXPECT_GT(fs::file_size(png), 0u);
  expectPng(png, 640, 480);
}

TEST(Plot, CostErrorReportsNoDrawablePointAndBadPaths) {
  const fs::path svg = outDir() / "cost_error_empty.svg";
  fs::remove(svg);
  const std::vector<CostErrorPoint> none = {{"zero", 0.0, 0.1, true, 0},
                                            {"negative", -1.0, 0.1, false, 1},
                                            {"nan", std::nan(""), 0.1, false, 2}};
  Result<PlotInfo> info = plotCostError(svg.string(), none, "cost", "error");
  ASSERT_FALSE(info.ok());
  EXPECT_THAT(info.error().message, HasSubstr("no drawable point"));
  EXPECT_FALSE(fs::exists(svg));
  EXPECT_FALSE(plotCostError(svg.string(), {}, "cost", "error").ok());
  EXPECT_FALSE(fs::exists(svg));

  const fs::path txt = outDir() / "cost_error.txt";
  fs::remove(txt);
  const auto points = fiveSettings();
  info = plotCostError(txt.string(), points, "cost", "error");
  ASSERT_FALSE(info.ok());
  EXPECT_THAT(info.error().message, HasSubstr("must end in .svg or .png"));
  EXPECT_FALSE(fs::exists(txt));
}

// Three points of a sensitivity study: b of each seed (per revolution).
std::vector<SpreadRow> threePoints() {
  return {{"reference", {0.245, 0.232, 0.237}, 0},
          {"shaft 10 mm", {0.166, std::nan(""), 0.171}, 1},
          {"not run yet", {}, 2}};
}

TEST(Plot, SpreadDrawsOneDotPerFiniteValueAndItsReferences) {
  const fs::path svg = outDir() / "spread.svg", png = outDir() / "spread.png";
  fs::remove(svg);
  fs::remove(png);
  const auto rows = threePoints();
  const SpreadBand band{0.238, 0.0066, "reference: mean +- sd"};
  const SpreadLine line{0.2368, "paper"};
  Result<PlotInfo> info = plotSpread(svg.string(), rows, "b (per revolution)", band, line);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 5) << "three and two finite values";
  const auto drawn = parseSvgFile(svg);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[0]), 3);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[1]), 2);
  EXPECT_EQ(countColored(drawn, "fill", kSeriesColors[2]), 0);
  EXPECT_EQ(countDashed(drawn), 2) << "the paper's line and its key";
  // Without the references: the same dots, nothing dashed.
  info = plotSpread(svg.string(), rows, "b", std::nullopt, std::nullopt);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->data_marks, 5);
  EXPECT_EQ(countDashed(parseSvgFile(svg)), 0);

  info = plotSpread(png.string(), rows, "b", band, line, {700, 300, "b seed by seed"});
  ASSERT_TRUE(info.ok()) << info.error().message;
  expectPng(png, 700, 300);
}

TEST(Plot, SpreadRefusesNoValueAndNonFiniteReferences) {
  const fs::path svg = outDir() / "spread_bad.svg";
  fs::remove(svg);
  const std::vector<SpreadRow> empty = {{"a", {}, 0}, {"b", {std::nan("")}, 1}};
  Result<PlotInfo> info = plotSpread(svg.string(), empty, "b", std::nullopt, std::nullopt);
  ASSERT_FALSE(info.ok());
  EXPECT_THAT(info.error().message, HasSubstr("no finite value"));
  const auto rows = threePoints();
  info = plotSpread(svg.string(), rows, "b", SpreadBand{0.2, -0.1, "x"}, std::nullopt);
  ASSERT_FALSE(info.ok());
  EXPECT_THAT(info.error().message, HasSubstr("band"));
  info = plotSpread(svg.string(), rows, "b", std::nullopt, SpreadLine{INFINITY, "x"});
  ASSERT_FALSE(info.ok());
  EXPECT_THAT(info.error().message, HasSubstr("line"));
  EXPECT_FALSE(fs::exists(svg));
}

TEST(Plot, ReportsBadPathsAndInput) {
  const auto runs = twoRuns();
  EXPECT_THAT(plotSeparationCurve((outDir() / "s.jpg").string(), runs).error().message,
              HasSubstr("must end in .svg or .png"));
  EXPECT_FALSE(plotSeparationCurve("/nonexistent-dir/x/s.png", runs).ok());
  EXPECT_FALSE(plotSeparationCurve("/nonexistent-dir/x/s.svg", runs).ok());
  std::vector<TrajectoryPath> bad(1);
  bad[0].x_m = {0.0, 0.01};
  bad[0].y_m = {0.0};
  EXPECT_FALSE(plotTrajectories((outDir() / "t.svg").string(), bad).ok());
  EXPECT_FALSE(plotVelocityField((outDir() / "v.svg").string(), {}).ok());
  EXPECT_EQ(formatFromPath("A.SVG").value(), ImageFormat::kSvg);
}

}  // namespace
}  // namespace ustir::plot
