// The impl functions behind the gRPC shim, called directly (no network).
#include "server/service_impl.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "server/translate.h"
#include "tests/server/test_double_run.h"

namespace ustir::server {
namespace {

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
    store_->markRunning(id, 2, 16, false);
    for (int n = 0; n <= 15; ++n) {
      storage::SampleRecord s;
      s.job_id = id;
      s.index = n;
      s.revolution = n;
      s.separation_index = s0 + a * std::exp(-b * n) + 0.002 * ((n % 3) - 1);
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
