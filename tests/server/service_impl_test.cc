// The impl functions behind the gRPC shim, called directly (no network).
#include "server/service_impl.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>

#include "plot/plot.h"
#include "server/translate.h"
#include "tests/server/test_double_run.h"
#include "tests/support/svg_check.h"

namespace ustir::server {
namespace {

// RenderSeparationPlot fills Cairo's and fontconfig's process-wide font
// caches; free them after the last test so that LeakSanitizer (CI sanitizer
// build) reports no leak.
class PlotCachesEnvironment : public ::testing::Environment {
 public:
  void TearDown() override { plot::releaseProcessCaches(); }
};
[[maybe_unused]] ::testing::Environment* const kPlotCaches =
    ::testing::AddGlobalTestEnvironment(new PlotCachesEnvironment);

// Job `id` run and done with 16 samples (N = 0 .. 15) on eq. (10),
// S = s0 + a exp(-b N), plus a small deterministic wiggle; `lost` grains lost at each.
void finishEq10Job(storage::JobStore& store, std::int64_t id, double s0, double a, double b,
                   int lost = 0) {
  store.markRunning(id, 2, 16, false);
  for (int n = 0; n <= 15; ++n) {
    storage::SampleRecord s;
    s.job_id = id;
    s.index = n;
    s.revolution = n;
    s.separation_index = s0 + a * std::exp(-b * n) + 0.002 * ((n % 3) - 1);
    s.particles_lost = lost;
    store.appendSample(s, nullptr);
  }
  store.finishJob(id, storage::JobStatus::kDone, 3, "", {}, {});
}

class ImplTest : public ::testing::Test {
 protected:
  ImplTest() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ustir-impl-XXXXXX").string();
    dir_ = mkdtemp(tmpl.data());
    store_ = std::make_unique<storage::JobStore>((dir_ / "db").string());
    jobs_ = std::make_unique<JobManager>(*store_, testing::testDoubleEngine(script_),
                                         JobManagerOptions{});
  }
  ~ImplTest() override {
    jobs_.reset();
    store_.reset();
    std::filesystem::remove_all(dir_);
  }

  // A finished run whose samples follow eq. (10) exactly, plus a small
  // deterministic wiggle so that R^2 < 1 and the standard errors are > 0.
  std::int64_t doneRun(double rpm, double s0, double a, double b) {
    v1::JobSpec spec;
    spec.set_rpm(rpm);
    const auto id = store_->createJob(encodeSpec(spec), rpm, 1);
    finishEq10Job(*store_, id, s0, a, b);
    return id;
  }

  // A finished run of `count` samples whose S stays flat, which eq. (10)
  // cannot fit (s0 and a are not determined).
  std::int64_t flatRun(int count) {
    v1::JobSpec spec;
    spec.set_rpm(20);
    const auto id = store_->createJob(encodeSpec(spec), 20, 1);
    store_->markRunning(id, 2, count, false);
    for (int n = 0; n < count; ++n) {
      storage::SampleRecord s;
      s.job_id = id;
      s.index = n;
      s.revolution = n;
      s.separation_index = 0.45;
      store_->appendSample(s, nullptr);
    }
    store_->finishJob(id, storage::JobStatus::kDone, 3, "", {}, {});
    return id;
  }

  std::filesystem::path dir_;
  testing::DoubleScript script_;
  std::unique_ptr<storage::JobStore> store_;
  std::unique_ptr<JobManager> jobs_;
};

// A study of three done runs at the paper's speeds whose samples follow
// eq. (10) with s0 = 0.0737 (the paper's pooled s0) and the given a, b,
// plus the same wiggle as doneRun.
std::int64_t doneStudy(storage::JobStore& store, const std::vector<std::pair<double, double>>& ab) {
  std::vector<storage::StudyJobRow> rows;
  const double rpms[] = {10, 20, 30};
  for (std::size_t i = 0; i < ab.size(); ++i) {
    v1::JobSpec spec;
    spec.set_rpm(rpms[i]);
    rows.push_back({encodeSpec(spec), rpms[i], "rpm=" + std::to_string(int(rpms[i])), "key"});
  }
  std::vector<std::int64_t> ids;
  const std::int64_t study = store.createStudy("analytic", 1, rows, &ids);
  for (std::size_t i = 0; i < ids.size(); ++i)
    finishEq10Job(store, ids[i], 0.0737, ab[i].first, ab[i].second);
  return study;
}

TEST_F(ImplTest, AStudyFitsEachJobFreeAndWithThePaperS0HeldBesideTable2) {
  const std::int64_t id = doneStudy(*store_, {{0.39, 0.23}, {0.40, 0.18}, {0.38, 0.25}});
  v1::GetStudyRequest req;
  req.set_id(id);
  v1::Study study;
  const auto status = getStudyImpl(*jobs_, req, &study);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(study.jobs_size(), 3);
  EXPECT_EQ(study.done(), 3);
  EXPECT_NEAR(study.held_s0(), (0.0756 + 0.0714 + 0.0740) / 3, 1e-15) << "Table 2's mean s0";
  const double b_true[] = {0.23, 0.18, 0.25};
  for (int i = 0; i < 3; ++i) {
    const v1::StudyJob& j = study.jobs(i);
    ASSERT_TRUE(j.has_held_fit()) << j.fit_note();
    ASSERT_TRUE(j.has_fit()) << j.fit_note();
    // The samples' s0 is the held one, so the held fit sees only the
    // +-0.002 wiggle: b within 0.01 (cf. the free fit's 0.02 above).
    EXPECT_NEAR(j.held_fit().b(), b_true[i], 0.01) << i;
    EXPECT_NEAR(j.fit().b(), b_true[i], 0.02) << i;
    EXPECT_DOUBLE_EQ(j.held_fit().s0(), study.held_s0());
    ASSERT_TRUE(j.has_paper()) << "10, 20 and 30 rpm are Table 2's rows";
    EXPECT_EQ(j.settings(0).name(), "rpm");
  }
  EXPECT_DOUBLE_EQ(study.jobs(2).paper().b(), 0.2368);
  EXPECT_DOUBLE_EQ(study.jobs(0).paper().a(), 0.3857);
  // Eq. (11) over the held fits and the paper's own.
  std::vector<double> b;
  for (const auto& j : study.jobs()) b.push_back(j.held_fit().b());
  EXPECT_NEAR(study.held_b().mean(), (b[0] + b[1] + b[2]) / 3, 1e-12);
  EXPECT_NEAR(study.paper_b().mean(), (0.2311 + 0.2327 + 0.2368) / 3, 1e-12);
  EXPECT_TRUE(study.has_s0());

  // Held at the study's own mean s0 instead, or at a given one.
  req.set_held_s0_own(true);
  ASSERT_TRUE(getStudyImpl(*jobs_, req, &study).ok());
  double own = 0;
  for (const auto& j : study.jobs()) own += j.fit().s0() / 3;
  EXPECT_NEAR(study.held_s0(), own, 1e-12);
  req.set_held_s0_own(false);
  req.set_held_s0(1.5);
  EXPECT_EQ(getStudyImpl(*jobs_, req, &study).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  req.set_id(id + 1);
  req.clear_held_s0();
  EXPECT_EQ(getStudyImpl(*jobs_, req, &study).error_code(), grpc::StatusCode::NOT_FOUND);

  // Fig. 9: every sample, each job's fit and the paper's curve dashed.
  v1::RenderStudyPlotRequest plot;
  plot.set_id(id);
  v1::PlotImage image;
  const auto drawn_status = renderStudyPlotImpl(*jobs_, plot, &image);
  ASSERT_TRUE(drawn_status.ok()) << drawn_status.error_message();
  EXPECT_EQ(image.points(), 48);
  EXPECT_TRUE(image.fitted());
  std::string why;
  const auto drawn = test_support::parseSvg(image.image(), &why);
  ASSERT_TRUE(drawn) << why;
  for (int k = 0; k < 3; ++k) {
    // fit curve + its swatch, paper curve + its swatch
    EXPECT_EQ(test_support::countColored(*drawn, "stroke", plot::kSeriesColors[k]), 4) << k;
  }
  // The report: S(N) free and held, the page, and a job's bed where stored.
  const auto first_job = store_->study(id)->jobs.at(0).id;
  store_->addCrossSection(
      first_job,
      {0.0, {{0.0, -0.02, 0.0035, 0.0014, 0.3, 0}, {0.005, -0.01, 0.0035, 0.0014, 1.2, 1}}});
  v1::RenderStudyReportRequest report_req;
  report_req.set_id(id);
  std::vector<v1::ReportFile> files;
  const auto report_status = renderStudyReportImpl(*jobs_, report_req, &files);
  ASSERT_TRUE(report_status.ok()) << report_status.error_message();
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(f.name());
  const std::string bed = "job-" + std::to_string(first_job) + "-bed-start.svg";
  EXPECT_EQ(names, (std::vector<std::string>{"separation.svg", "separation-s0-held.svg", bed,
                                             "index.html"}));
  const std::string& page = files.back().data();
  EXPECT_NE(page.find("<img src=\"" + bed + "\""), std::string::npos);
  EXPECT_NE(page.find("0.2368"), std::string::npos) << "the paper's b at 30 rpm in the table";
  const auto bed_svg = test_support::parseSvg(files[2].data(), &why);
  ASSERT_TRUE(bed_svg) << why;
  EXPECT_EQ(test_support::countColored(*bed_svg, "fill", plot::kLayerColors[1]), 1 + 1)
      << "one grain of layer 1 and its legend swatch";
  // One job's bed alone: one mark per grain; none stored yet is refused.
  v1::RenderCrossSectionRequest bed_req;
  bed_req.set_id(first_job);
  v1::PlotImage bed_image;
  ASSERT_TRUE(renderCrossSectionImpl(*jobs_, bed_req, &bed_image).ok());
  EXPECT_EQ(bed_image.points(), 2);
  EXPECT_EQ(bed_image.mime_type(), "image/svg+xml");
  bed_req.set_id(store_->study(id)->jobs.at(1).id);
  EXPECT_EQ(renderCrossSectionImpl(*jobs_, bed_req, &bed_image).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  report_req.set_id(id + 7);
  files.clear();
  EXPECT_EQ(renderStudyReportImpl(*jobs_, report_req, &files).error_code(),
            grpc::StatusCode::NOT_FOUND);

  v1::ListStudiesRequest list;
  v1::ListStudiesResponse listed;
  ASSERT_TRUE(listStudiesImpl(*jobs_, list, &listed).ok());
  ASSERT_EQ(listed.studies_size(), 1);
  EXPECT_EQ(listed.studies(0).name(), "analytic");
  EXPECT_FALSE(listed.studies(0).jobs(0).has_fit()) << "listing does not fit";
  list.set_page_token("x");
  EXPECT_EQ(listStudiesImpl(*jobs_, list, &listed).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

// A study at 30 rpm with one job per seed (1, 2, ...): b_by_seed[k] the b
// of seed k + 1's samples (eq. (10) with the paper's pooled s0, a = 0.39,
// and doneStudy's wiggle); `done` of them finished, the rest still queued.
std::int64_t seededStudy(storage::JobStore& store, const std::string& name,
                         const std::vector<double>& b_by_seed, std::size_t done) {
  std::vector<storage::StudyJobRow> rows;
  for (std::size_t k = 0; k < b_by_seed.size(); ++k) {
    v1::JobSpec spec;
    spec.set_rpm(30);
    spec.set_seed(k + 1);
    rows.push_back({encodeSpec(spec), 30, "seed=" + std::to_string(k + 1) + "\nrpm=30", "key"});
  }
  std::vector<std::int64_t> ids;
  const std::int64_t study = store.createStudy(name, 1, rows, &ids);
  for (std::size_t k = 0; k < done; ++k)
    finishEq10Job(store, ids[k], 0.0737, 0.39, b_by_seed[k], static_cast<int>(k));
  return study;
}

TEST_F(ImplTest, ComparedStudiesPoolTheirSeedsAndGiveEachPointsBAgainstTheReference) {
  const std::int64_t ref = seededStudy(*store_, "reference", {0.24, 0.23, 0.235}, 3);
  const std::int64_t shaft = seededStudy(*store_, "shaft 10 mm", {0.17, 0.16, 0.165}, 2);
  const std::int64_t queued = seededStudy(*store_, "not run", {0.2}, 0);

  // GetStudy pools the jobs that differ only in their seed: the seed is
  // left out of the combination, the rest is the mean and sample sd of
  // the jobs' own s0-held fits.
  v1::GetStudyRequest get;
  get.set_id(ref);
  v1::Study study;
  ASSERT_TRUE(getStudyImpl(*jobs_, get, &study).ok());
  ASSERT_EQ(study.combinations_size(), 1);
  const v1::StudyCombination& c = study.combinations(0);
  ASSERT_EQ(c.settings_size(), 1);
  EXPECT_EQ(c.settings(0).name(), "rpm");
  EXPECT_EQ(c.jobs(), 3);
  EXPECT_EQ(c.fitted(), 3);
  EXPECT_THAT(c.seeds(), ::testing::ElementsAre(1u, 2u, 3u));
  double mean = 0.0;
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(c.held_b(k), study.jobs(k).held_fit().b()) << k;
    mean += study.jobs(k).held_fit().b() / 3;
  }
  EXPECT_NEAR(c.b().mean(), mean, 1e-15);
  double ss = 0.0;
  for (int k = 0; k < 3; ++k) ss += std::pow(c.held_b(k) - mean, 2);
  EXPECT_NEAR(c.b().sd(), std::sqrt(ss / 2), 1e-15) << "the sample sd (n - 1)";
  EXPECT_NEAR(c.b().mean(), 0.235, 0.01) << "the seeds' b, through the held fit";
  EXPECT_EQ(c.lost(), 0 + 1 + 2) << "each job's grains lost, summed";
  EXPECT_DOUBLE_EQ(c.paper().b(), 0.2368);

  // Side by side: the reference's first combination is the reference.
  v1::CompareStudiesRequest req;
  req.add_ids(ref);
  req.add_ids(shaft);
  req.add_ids(queued);
  v1::CompareStudiesResponse table;
  const auto st = compareStudiesImpl(*jobs_, req, &table);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(table.rows_size(), 3);
  EXPECT_DOUBLE_EQ(table.held_s0(), study.held_s0());
  EXPECT_EQ(table.rows(1).study_name(), "shaft 10 mm");
  const v1::StudyCombination& r0 = table.rows(0).combination();
  const v1::StudyCombination& r1 = table.rows(1).combination();
  EXPECT_EQ(r1.fitted(), 2) << "its third seed is still queued";
  EXPECT_EQ(r1.jobs(), 3);
  EXPECT_EQ(table.rows(0).b_change(), 0.0);
  EXPECT_NEAR(table.rows(1).b_change(), (r1.b().mean() - r0.b().mean()) / r0.b().mean(), 1e-15);
  EXPECT_NEAR(table.rows(1).b_change(), -0.3, 0.05);
  // The difference of two seed means over its standard error.
  const double se = std::sqrt(r1.b().sd() * r1.b().sd() / 2 + r0.b().sd() * r0.b().sd() / 3);
  EXPECT_NEAR(table.rows(1).b_change_se(), (r1.b().mean() - r0.b().mean()) / se, 1e-12);
  EXPECT_FALSE(table.rows(2).has_b_change()) << "nothing done: no b to compare";
  EXPECT_FALSE(table.rows(2).has_b_change_se());

  // Drawn: a dot per fitted seed in its study's colour, the paper's b dashed.
  v1::RenderComparisonPlotRequest plot;
  *plot.mutable_ids() = req.ids();
  v1::PlotImage image;
  const auto drawn_status = renderComparisonPlotImpl(*jobs_, plot, &image);
  ASSERT_TRUE(drawn_status.ok()) << drawn_status.error_message();
  EXPECT_EQ(image.points(), 5);
  std::string why;
  const auto drawn = test_support::parseSvg(image.image(), &why);
  ASSERT_TRUE(drawn) << why;
  EXPECT_EQ(test_support::countColored(*drawn, "fill", plot::kSeriesColors[0]), 3);
  EXPECT_EQ(test_support::countColored(*drawn, "fill", plot::kSeriesColors[1]), 2);
  EXPECT_EQ(test_support::countDashed(*drawn), 2) << "the paper's b and its key";

  // Refused, naming the field: no study, too many, an unknown one, and a
  // picture with nothing fitted to draw.
  v1::CompareStudiesRequest none;
  EXPECT_EQ(compareStudiesImpl(*jobs_, none, &table).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::CompareStudiesRequest many;
  for (int k = 0; k < 65; ++k) many.add_ids(ref);
  EXPECT_EQ(compareStudiesImpl(*jobs_, many, &table).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::CompareStudiesRequest unknown;
  unknown.add_ids(ref);
  unknown.add_ids(queued + 10);
  table.Clear();
  const auto not_found = compareStudiesImpl(*jobs_, unknown, &table);
  EXPECT_EQ(not_found.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(not_found.error_message().find("ids[1]"), std::string::npos)
      << not_found.error_message();
  v1::RenderComparisonPlotRequest empty_plot;
  empty_plot.add_ids(queued);
  EXPECT_EQ(renderComparisonPlotImpl(*jobs_, empty_plot, &image).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(ImplTest, SubmitStudyRefusesBadRequestsNamingTheFieldAndStoresNothing) {
  v1::Study out;
  v1::SubmitStudyRequest req;
  EXPECT_EQ(submitStudyImpl(*jobs_, req, &out).error_code(), grpc::StatusCode::INVALID_ARGUMENT)
      << "no points";
  v1::StudyPoint* p = req.add_points();
  p->mutable_spec()->set_rpm(30);
  req.set_name(std::string(201, 'n'));
  auto st = submitStudyImpl(*jobs_, req, &out);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("name"), std::string::npos);
  req.set_name("ok");
  v1::StudySetting* setting = p->add_settings();
  setting->set_name("Bad Name");
  setting->set_value("1");
  st = submitStudyImpl(*jobs_, req, &out);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("points[0].settings[0].name"), std::string::npos)
      << st.error_message();
  setting->set_name("rpm");
  setting->set_value(std::string("3\n0"));
  EXPECT_EQ(submitStudyImpl(*jobs_, req, &out).error_code(), grpc::StatusCode::INVALID_ARGUMENT)
      << "a value with a control character";
  setting->set_value("30");
  v1::StudyPoint* bad = req.add_points();
  bad->mutable_spec()->set_rpm(30);
  bad->mutable_spec()->mutable_particle_particle()->set_restitution(1.5);
  st = submitStudyImpl(*jobs_, req, &out);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(st.error_message().rfind("points[1]", 0), 0u) << st.error_message();
  EXPECT_NE(st.error_message().find("restitution"), std::string::npos) << st.error_message();
  req.mutable_points()->RemoveLast();
  while (req.points_size() <= 1000) *req.add_points() = req.points(0);
  EXPECT_EQ(submitStudyImpl(*jobs_, req, &out).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(store_->listJobs({}).empty());
  EXPECT_TRUE(store_->listStudies(0, 10).empty());
  // And a good one is stored with its settings.
  req.mutable_points()->DeleteSubrange(1, req.points_size() - 1);
  st = submitStudyImpl(*jobs_, req, &out);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(out.jobs_size(), 1);
  EXPECT_EQ(out.jobs(0).settings(0).value(), "30");
  EXPECT_EQ(out.jobs(0).job().study_id(), out.id());
}

TEST_F(ImplTest, FitRecoversEachRunAndPoolsThemByEq11) {
  const auto r10 = doneRun(10, 0.070, 0.40, 0.22);
  const auto r30 = doneRun(30, 0.078, 0.38, 0.24);
  v1::FitJobsRequest req;
  req.add_ids(r10);
  req.add_ids(r30);
  v1::FitJobsResponse resp;
  ASSERT_TRUE(fitJobsImpl(*jobs_, req, &resp).ok());
  ASSERT_EQ(resp.runs_size(), 2);
  const auto& f10 = resp.runs(0).fit();
  const auto& f30 = resp.runs(1).fit();
  EXPECT_NEAR(f10.s0(), 0.070, 0.01);
  EXPECT_NEAR(f10.a(), 0.40, 0.01);
  EXPECT_NEAR(f10.b(), 0.22, 0.02);
  EXPECT_NEAR(f30.b(), 0.24, 0.02);
  EXPECT_GT(f10.r_squared(), 0.99);
  EXPECT_LT(f10.r_squared(), 1.0);
  EXPECT_GT(f10.b_se(), 0.0);
  EXPECT_EQ(resp.runs(0).sample_count(), 16);
  EXPECT_DOUBLE_EQ(resp.runs(1).rpm(), 30);
  // Eq. (11): mean +- sample SD (n - 1) of the per-run coefficients.
  EXPECT_NEAR(resp.b().mean(), (f10.b() + f30.b()) / 2, 1e-12);
  EXPECT_NEAR(resp.b().sd(), std::abs(f10.b() - f30.b()) / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(resp.s0().mean(), (f10.s0() + f30.s0()) / 2, 1e-12);
  // A finished run's fit is kept in the fits table.
  const auto stored = store_->fit(r10);
  ASSERT_TRUE(stored);
  EXPECT_DOUBLE_EQ(stored->b, f10.b());
}

TEST_F(ImplTest, FitOfOneRunHasNoPooledCoefficientsAndUnknownIdsAreNotFound) {
  const auto id = doneRun(20, 0.07, 0.39, 0.23);
  v1::FitJobsRequest one;
  one.add_ids(id);
  v1::FitJobsResponse resp;
  ASSERT_TRUE(fitJobsImpl(*jobs_, one, &resp).ok());
  EXPECT_EQ(resp.runs_size(), 1);
  EXPECT_FALSE(resp.has_b());
  v1::FitJobsRequest missing;
  missing.add_ids(id);
  missing.add_ids(777);
  EXPECT_EQ(fitJobsImpl(*jobs_, missing, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(fitJobsImpl(*jobs_, v1::FitJobsRequest{}, &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ImplTest, FitWithS0HeldRecoversAAndBPoolsThemAndFitsARunTheFreeFitCannot) {
  // Samples s0 + a exp(-b N) + 0.002 {-1, 0, 1} (doneRun), s0 held at the
  // true 0.070: a and b come back as closely as the free fit's (same
  // tolerances as FitRecoversEachRunAndPoolsThemByEq11).
  const auto r10 = doneRun(10, 0.070, 0.40, 0.22);
  const auto r30 = doneRun(30, 0.070, 0.38, 0.24);
  v1::FitJobsRequest req;
  req.add_ids(r10);
  req.add_ids(r30);
  req.set_held_s0(0.070);
  v1::FitJobsResponse resp;
  ASSERT_TRUE(fitJobsImpl(*jobs_, req, &resp).ok());
  ASSERT_EQ(resp.runs_size(), 2);
  const auto& h10 = resp.runs(0).held_fit();
  const auto& h30 = resp.runs(1).held_fit();
  EXPECT_DOUBLE_EQ(h10.s0(), 0.070);
  EXPECT_EQ(h10.s0_se(), 0.0);
  EXPECT_NEAR(h10.a(), 0.40, 0.01);
  EXPECT_NEAR(h10.b(), 0.22, 0.02);
  EXPECT_NEAR(h30.a(), 0.38, 0.01);
  EXPECT_NEAR(h30.b(), 0.24, 0.02);
  EXPECT_GT(h10.b_se(), 0.0);
  EXPECT_TRUE(resp.runs(0).has_fit()) << "the free fit as well";
  // Eq. (11) over the held fits: mean +- sample SD.
  EXPECT_NEAR(resp.held_b().mean(), (h10.b() + h30.b()) / 2, 1e-12);
  EXPECT_NEAR(resp.held_a().sd(), std::abs(h10.a() - h30.a()) / std::sqrt(2.0), 1e-12);

  // A flat S = 0.45 (flatRun) cannot fix three coefficients: its free fit
  // fails, and with s0 held it gets a = 0.45 - s0 and the slowest decay the
  // fit allows (b at its lower end, 1e-4 per revolution), the call going on.
  const auto flat = flatRun(9);
  v1::FitJobsRequest short_run;
  short_run.add_ids(flat);
  short_run.set_held_s0(0.0737);
  resp.Clear();
  ASSERT_TRUE(fitJobsImpl(*jobs_, short_run, &resp).ok());
  ASSERT_EQ(resp.runs_size(), 1);
  EXPECT_FALSE(resp.runs(0).has_fit());
  EXPECT_NE(resp.runs(0).note().find("free fit"), std::string::npos) << resp.runs(0).note();
  ASSERT_TRUE(resp.runs(0).has_held_fit());
  EXPECT_NEAR(resp.runs(0).held_fit().a(), 0.45 - 0.0737, 1e-3);
  EXPECT_LT(resp.runs(0).held_fit().b(), 1e-3);
  EXPECT_FALSE(resp.has_s0());
  // Without held_s0 the same run is an error naming the job, as before.
  short_run.clear_held_s0();
  const auto refused = fitJobsImpl(*jobs_, short_run, &resp);
  EXPECT_FALSE(refused.ok());
  EXPECT_NE(refused.error_message().find("job " + std::to_string(flat)), std::string::npos);

  for (const double bad : {1.5, -0.1, std::nan("")}) {
    v1::FitJobsRequest r;
    r.add_ids(r10);
    r.set_held_s0(bad);
    const auto st = fitJobsImpl(*jobs_, r, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(st.error_message().find("held_s0"), std::string::npos) << st.error_message();
  }
}

TEST_F(ImplTest, FitOfTooFewSamplesIsAnErrorNamingTheJob) {
  v1::JobSpec spec;
  const auto id = store_->createJob(encodeSpec(spec), 30, 1);
  storage::SampleRecord s;
  s.job_id = id;
  store_->appendSample(s, nullptr);
  v1::FitJobsRequest req;
  req.add_ids(id);
  v1::FitJobsResponse resp;
  const auto status = fitJobsImpl(*jobs_, req, &resp);
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.error_message().find("job " + std::to_string(id)), std::string::npos)
      << status.error_message();
}

TEST_F(ImplTest, ListPagesWithATokenAndFilters) {
  for (int i = 0; i < 5; ++i) doneRun(i % 2 ? 10 : 30, 0.07, 0.39, 0.23);
  v1::ListJobsRequest req;
  req.set_page_size(2);
  std::vector<std::int64_t> ids;
  for (;;) {
    v1::ListJobsResponse page;
    ASSERT_TRUE(listJobsImpl(*jobs_, req, &page).ok());
    EXPECT_LE(page.jobs_size(), 2);
    for (const auto& j : page.jobs()) ids.push_back(j.id());
    if (page.next_page_token().empty()) break;
    req.set_page_token(page.next_page_token());
  }
  EXPECT_EQ(ids, (std::vector<std::int64_t>{1, 2, 3, 4, 5}));

  v1::ListJobsRequest by_rpm;
  by_rpm.set_rpm(10);
  v1::ListJobsResponse tens;
  ASSERT_TRUE(listJobsImpl(*jobs_, by_rpm, &tens).ok());
  EXPECT_EQ(tens.jobs_size(), 2);

  v1::ListJobsRequest bad;
  bad.set_page_token("x1");
  v1::ListJobsResponse out;
  EXPECT_EQ(listJobsImpl(*jobs_, bad, &out).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ImplTest, GetJobAndSamplesOfAnUnknownIdAreNotFound) {
  v1::JobId id;
  id.set_id(42);
  v1::Job job;
  EXPECT_EQ(getJobImpl(*jobs_, id, &job).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::SamplesResponse samples;
  EXPECT_EQ(getSamplesImpl(*jobs_, id, &samples).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(cancelJobImpl(*jobs_, id, &job).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ImplTest, PlotOfAFittedRunIsAWellFormedSvgWithEverySampleTheFitAndThePapersCurve) {
  const auto id = doneRun(30, 0.074, 0.39, 0.24);
  v1::RenderPlotRequest req;
  req.set_id(id);
  v1::PlotImage image;
  const auto status = renderSeparationPlotImpl(*jobs_, req, &image);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(image.mime_type(), "image/svg+xml");
  EXPECT_TRUE(image.fitted());
  EXPECT_TRUE(image.note().empty()) << image.note();
  EXPECT_EQ(image.points(), 16);
  std::string why;
  const auto drawn = test_support::parseSvg(image.image(), &why);
  ASSERT_TRUE(drawn) << why;
  // 16 sample markers + 1 legend marker in the series colour; the strokes
  // in that colour: the fit curve and its legend swatch, and the paper's
  // 30 rpm curve (Table 2) and its swatch, dashed.
  EXPECT_EQ(test_support::countColored(*drawn, "fill", plot::kSeriesColors[0]), 16 + 1);
  EXPECT_EQ(test_support::countColored(*drawn, "stroke", plot::kSeriesColors[0]), 4);
  EXPECT_EQ(test_support::countDashed(*drawn), 2);
  // The plot used the fit that FitJobs gives (and stored it).
  EXPECT_TRUE(store_->fit(id));

  // At a speed Table 2 does not have, the fit alone.
  const auto off_table = doneRun(25, 0.074, 0.39, 0.24);
  req.set_id(off_table);
  ASSERT_TRUE(renderSeparationPlotImpl(*jobs_, req, &image).ok());
  const auto alone = test_support::parseSvg(image.image(), &why);
  ASSERT_TRUE(alone) << why;
  EXPECT_EQ(test_support::countColored(*alone, "stroke", plot::kSeriesColors[0]), 2);
  EXPECT_EQ(test_support::countDashed(*alone), 0);
}

TEST_F(ImplTest, PlotOfARunEq10CannotFitShowsThePointsAndSaysWhy) {
  const auto id = flatRun(9);
  v1::FitJobsRequest fit_req;
  fit_req.add_ids(id);
  v1::FitJobsResponse fit_resp;
  ASSERT_FALSE(fitJobsImpl(*jobs_, fit_req, &fit_resp).ok()) << "the premise: no fit";

  v1::RenderPlotRequest req;
  req.set_id(id);
  v1::PlotImage image;
  const auto status = renderSeparationPlotImpl(*jobs_, req, &image);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_FALSE(image.fitted());
  EXPECT_NE(image.note().find("eq. (10) not fitted"), std::string::npos) << image.note();
  EXPECT_EQ(image.points(), 9);
  std::string why;
  const auto drawn = test_support::parseSvg(image.image(), &why);
  ASSERT_TRUE(drawn) << why;
  EXPECT_EQ(test_support::countColored(*drawn, "fill", plot::kSeriesColors[0]), 9 + 1);
  // No fit curve: the two strokes in the series colour are the paper's
  // 20 rpm curve and its legend swatch, both dashed.
  EXPECT_EQ(test_support::countColored(*drawn, "stroke", plot::kSeriesColors[0]), 2);
  EXPECT_EQ(test_support::countDashed(*drawn), 2);
}

TEST_F(ImplTest, PlotAsPngHasThePngSignatureAndTheRequestedSize) {
  const auto id = doneRun(10, 0.07, 0.40, 0.22);
  v1::RenderPlotRequest req;
  req.set_id(id);
  req.set_format(v1::IMAGE_FORMAT_PNG);
  req.set_width_px(640);
  req.set_height_px(480);
  v1::PlotImage image;
  const auto status = renderSeparationPlotImpl(*jobs_, req, &image);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(image.mime_type(), "image/png");
  const std::string& b = image.image();
  ASSERT_GT(b.size(), 24u);
  EXPECT_EQ(b.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  auto be32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
    return static_cast<int>(v);
  };
  EXPECT_EQ(be32(16), 640);
  EXPECT_EQ(be32(20), 480);
}

TEST_F(ImplTest, PlotRefusesUnknownJobsJobsWithoutSamplesAndBadSizes) {
  v1::RenderPlotRequest req;
  v1::PlotImage image;
  req.set_id(99);
  EXPECT_EQ(renderSeparationPlotImpl(*jobs_, req, &image).error_code(),
            grpc::StatusCode::NOT_FOUND);
  v1::JobSpec spec;
  req.set_id(store_->createJob(encodeSpec(spec), 30, 1));  // queued: no samples yet
  const auto empty = renderSeparationPlotImpl(*jobs_, req, &image);
  EXPECT_EQ(empty.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(empty.error_message().find("no samples"), std::string::npos);
  req.set_width_px(5);
  const auto small = renderSeparationPlotImpl(*jobs_, req, &image);
  EXPECT_EQ(small.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(small.error_message().find("width_px"), std::string::npos);
  req.set_width_px(0);
  req.set_format(static_cast<v1::ImageFormat>(17));
  EXPECT_EQ(renderSeparationPlotImpl(*jobs_, req, &image).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(image.image().empty());
}

TEST_F(ImplTest, SubmitRejectsAnInvalidSpecAsInvalidArgument) {
  v1::JobSpec spec;
  spec.set_rpm(0);
  v1::Job job;
  const auto status = submitJobImpl(*jobs_, spec, &job);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("rpm"), std::string::npos);
}

}  // namespace
}  // namespace ustir::server
