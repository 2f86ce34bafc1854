// JobManager under hostile and failing conditions: runs that throw, jobs
// that kill the daemon on every start, a full queue, stored jobs above this
// daemon's limits, and storage that fails mid-run.
#include <gtest/gtest.h>

#include <filesystem>
#include <new>
#include <thread>

#include "server/job_manager.h"
#include "server/translate.h"
#include "tests/server/test_double_run.h"
#include "tests/support/temp_dir.h"

namespace ustir::server {
namespace {

using storage::JobStatus;
using testing::DoubleScript;
using testing::testDoubleEngine;
using namespace std::chrono_literals;

class TempDir : public test_support::TempDir {
 public:
  TempDir() : test_support::TempDir("ustir-hardening") {}
};

v1::JobSpec tinySpec(double revolutions = 3) {
  v1::JobSpec spec;
  spec.set_rpm(60);
  spec.set_revolutions(revolutions);
  spec.set_particle_count(60);
  return spec;
}

core::MixingSpec mixing(const v1::JobSpec& spec) {
  auto m = toMixingSpec(spec);
  EXPECT_TRUE(m.ok());
  return *m;
}

bool waitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout = 20s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

bool terminal(storage::JobStore& store, std::int64_t id) {
  const auto r = store.job(id);
  return r && storage::isTerminal(r->status);
}

TEST(Hardening, ARunThatThrowsFailsTheJobWithTheReasonAndTheManagerLives) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  DoubleScript script;
  Engine engine = testDoubleEngine(script);
  int calls = 0;
  auto real_create = engine.create;
  engine.create = [&](const core::MixingSpec& s) -> core::Result<std::unique_ptr<core::MixingRun>> {
    if (calls++ == 0) throw std::bad_alloc();
    return real_create(s);
  };
  JobManager jobs(store, std::move(engine), {});
  jobs.start();
  const auto bad = jobs.submit(mixing(tinySpec()), encodeSpec(tinySpec()));
  ASSERT_TRUE(bad.ok());
  ASSERT_TRUE(waitFor([&] { return terminal(store, *bad); }));
  EXPECT_EQ(store.job(*bad)->status, JobStatus::kFailed);
  EXPECT_NE(store.job(*bad)->error.find("bad_alloc"), std::string::npos) << store.job(*bad)->error;
  const auto good = jobs.submit(mixing(tinySpec()), encodeSpec(tinySpec()));
  ASSERT_TRUE(good.ok());
  ASSERT_TRUE(waitFor([&] { return terminal(store, *good); }));
  EXPECT_EQ(store.job(*good)->status, JobStatus::kDone) << "the next job runs";
}

// Each round: a daemon starts, resumes the job, and "dies" with it running
// (its clean checkpoint undone by markStarted, as a SIGKILL would leave it).
TEST(Hardening, AJobTheDaemonKeepsDyingOnIsResumedAtMostMaxResumesTimesThenFailed) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  const auto id = store.createJob(encodeSpec(tinySpec(1000)), 60, 1);
  store.markStarted(id, 1);
  DoubleScript script;
  script.per_sample = 5ms;
  JobManagerOptions options;
  options.max_resumes = 2;
  std::vector<std::string> lines;
  options.log = [&](const std::string& l) { lines.push_back(l); };
  for (int round = 1; round <= 2; ++round) {
    {
      JobManager jobs(store, testDoubleEngine(script), options);
      jobs.start();
      ASSERT_TRUE(waitFor([&] { return script.advances.load() >= round * 2; }));
    }
    store.markStarted(id, 1);  // as if killed, not stopped
    EXPECT_EQ(store.job(id)->status, JobStatus::kRunning) << "round " << round;
  }
  const int creates_before = script.creates + script.restores;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto record = store.job(id);
  EXPECT_EQ(record->status, JobStatus::kFailed);
  EXPECT_NE(record->error.find("the daemon stopped 3 times while running this job"),
            std::string::npos)
      << record->error;
  EXPECT_EQ(script.creates + script.restores, creates_before) << "not run again";
}

TEST(Hardening, ACleanStopIsNotCountedAgainstTheJob) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  DoubleScript script;
  script.per_sample = 5ms;
  JobManagerOptions options;
  options.max_resumes = 0;
  std::int64_t id = 0;
  {
    JobManager jobs(store, testDoubleEngine(script), options);
    jobs.start();
    id = *jobs.submit(mixing(tinySpec(1000)), encodeSpec(tinySpec(1000)));
    ASSERT_TRUE(waitFor([&] { return script.advances.load() >= 2; }));
  }  // shutdown: checkpointed at a clean stop
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  // Not failed for the stop: queued again, then running once a worker has it.
  EXPECT_NE(store.job(id)->status, JobStatus::kFailed) << store.job(id)->error;
  EXPECT_TRUE(waitFor([&] { return store.job(id)->status == JobStatus::kRunning; }))
      << storage::toString(store.job(id)->status) << " " << store.job(id)->error;
}

TEST(Hardening, TheQueueIsBounded) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  DoubleScript script;
  script.per_sample = 200ms;
  JobManagerOptions options;
  options.max_queued = 2;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  SubmitRefusal why = SubmitRefusal::kNone;
  int accepted = 0;
  for (int i = 0; i < 6; ++i) {
    if (jobs.submit(mixing(tinySpec(1000)), encodeSpec(tinySpec(1000)), &why).ok()) ++accepted;
  }
  EXPECT_LE(accepted, 3) << "one running, two queued";
  EXPECT_EQ(why, SubmitRefusal::kQueueFull);
}

TEST(Hardening, ASpecOverALimitIsRefusedAsOverLimit) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  DoubleScript script;
  JobManagerOptions options;
  options.limits.max_particles = 50;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  SubmitRefusal why = SubmitRefusal::kNone;
  const auto r = jobs.submit(mixing(tinySpec()), encodeSpec(tinySpec()), &why);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(why, SubmitRefusal::kOverLimit);
  EXPECT_NE(r.error().message.find("--max-particles"), std::string::npos) << r.error().message;
}

TEST(Hardening, AStoredJobAboveThisDaemonsLimitsFailsInsteadOfRunning) {
  TempDir dir;
  storage::JobStore store(dir.file("j.db"));
  v1::JobSpec huge = tinySpec();
  huge.mutable_analysis()->set_grid_nx(65536);
  huge.mutable_analysis()->set_grid_ny(65536);
  const auto id = store.createJob(encodeSpec(huge), 60, 1);  // as a laxer daemon queued it
  store.markStarted(id, 1);
  DoubleScript script;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  ASSERT_TRUE(waitFor([&] { return terminal(store, id); }));
  EXPECT_EQ(store.job(id)->status, JobStatus::kFailed);
  EXPECT_NE(store.job(id)->error.find("analysis.grid_nx"), std::string::npos)
      << store.job(id)->error;
  EXPECT_EQ(script.creates.load(), 0);
}

TEST(Hardening, ADiskFullMidRunFailsTheJobWithTheReason) {
  TempDir dir;
  const std::string path = dir.file("j.db");
  storage::JobStore store(path);
  DoubleScript script;
  script.per_sample = 0ms;
  JobManagerOptions options;
  options.limits.max_steps = 1'000'000'000'000;  // a long run of the double, no physics
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  // Each checkpoint of the double grows by 8 bytes a sample: the file fills.
  store.reclaimSpace();
  store.setMaxBytes(static_cast<std::int64_t>(std::filesystem::file_size(path)) + 40'000);
  const auto id = jobs.submit(mixing(tinySpec(5000)), encodeSpec(tinySpec(5000)));
  ASSERT_TRUE(id.ok());
  ASSERT_TRUE(waitFor([&] { return terminal(store, *id); }, 60s));
  const auto record = store.job(*id);
  EXPECT_EQ(record->status, JobStatus::kFailed);
  EXPECT_NE(record->error.find("full"), std::string::npos) << record->error;
  EXPECT_TRUE(jobs.storageFailure().empty()) << "the failure itself was recorded";
}

TEST(Hardening, StorageThatCannotRecordAFailureTurnsTheDaemonNotServing) {
  TempDir dir;
  const std::string path = dir.file("j.db");
  storage::JobStore store(path);
  DoubleScript script;
  script.per_sample = 20ms;
  std::atomic<int> reported{0};
  JobManagerOptions options;
  options.on_storage_failure = [&](const std::string&) { ++reported; };
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = jobs.submit(mixing(tinySpec(1000)), encodeSpec(tinySpec(1000)));
  ASSERT_TRUE(id.ok());
  ASSERT_TRUE(waitFor([&] { return script.advances.load() >= 2; }));
  // Another process takes the write lock: every write now times out.
  storage::Database other(path);
  other.exec("BEGIN IMMEDIATE");
  ASSERT_TRUE(waitFor([&] { return reported.load() > 0; }, 30s));
  EXPECT_FALSE(jobs.storageFailure().empty());
  SubmitRefusal why = SubmitRefusal::kNone;
  EXPECT_FALSE(jobs.submit(mixing(tinySpec()), encodeSpec(tinySpec()), &why).ok());
  EXPECT_EQ(why, SubmitRefusal::kStorageFailed);
  other.exec("ROLLBACK");
}

}  // namespace
}  // namespace ustir::server
