// JobManager state machine, against the TestDoubleRun (test_double_run.h).
#include "server/job_manager.h"

#include <gtest/gtest.h>

#include <condition_variable>
#include <filesystem>
#include <thread>

#include "server/translate.h"
#include "tests/server/test_double_run.h"

namespace ustir::server {
namespace {

using storage::JobStatus;
using testing::DoubleScript;
using testing::testDoubleEngine;
using namespace std::chrono_literals;

class TempDb {
 public:
  TempDb() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ustir-jm-XXXXXX").string();
    dir_ = mkdtemp(tmpl.data());
  }
  ~TempDb() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::string path() const { return (dir_ / "jobs.db").string(); }

 private:
  std::filesystem::path dir_;
};

// Reads a log to its end (or a timeout) the way a watcher does: poll, and
// sleep on a condition variable until woken.
class Collector final : public Waker {
 public:
  void wake() override {
    std::lock_guard lock(mutex_);
    woken_ = true;
    cv_.notify_all();
  }

  std::vector<JobEvent> drain(EventLog& log, std::chrono::milliseconds timeout = 20s) {
    std::vector<JobEvent> events;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    auto self = std::shared_ptr<Waker>(this, [](Waker*) {});
    for (;;) {
      JobEvent e;
      {
        std::lock_guard lock(mutex_);
        woken_ = false;
      }
      switch (log.poll(events.size(), &e, self)) {
        case EventLog::Poll::kReady:
          events.push_back(e);
          continue;
        case EventLog::Poll::kEnded:
          return events;
        case EventLog::Poll::kPending:
          break;
      }
      std::unique_lock lock(mutex_);
      if (!cv_.wait_until(lock, deadline, [&] { return woken_; })) {
        ADD_FAILURE() << "log did not end in time";
        return events;
      }
    }
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool woken_ = false;
};

v1::JobSpec tinySpec(double revolutions = 3, int per_rev = 1) {
  v1::JobSpec spec;
  spec.set_rpm(60);
  spec.set_revolutions(revolutions);
  spec.set_particle_count(60);
  spec.mutable_analysis()->set_samples_per_revolution(per_rev);
  return spec;
}

std::int64_t submit(JobManager& jobs, const v1::JobSpec& spec) {
  auto mixing = toMixingSpec(spec);
  EXPECT_TRUE(mixing.ok());
  auto id = jobs.submit(*mixing, encodeSpec(spec));
  EXPECT_TRUE(id.ok()) << (id.ok() ? "" : id.error().message);
  return id.ok() ? *id : -1;
}

std::vector<JobStatus> states(const std::vector<JobEvent>& events) {
  std::vector<JobStatus> out;
  for (const auto& e : events) {
    if (const auto* s = std::get_if<StateEvent>(&e.body)) out.push_back(s->status);
  }
  return out;
}

int sampleEvents(const std::vector<JobEvent>& events) {
  int n = 0;
  for (const auto& e : events) n += std::holds_alternative<SampleEvent>(e.body) ? 1 : 0;
  return n;
}

bool waitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout = 10s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

TEST(JobManager, RunsAJobToDoneAndStoresEverySampleWithACheckpoint) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  std::vector<std::string> lines;
  JobManagerOptions options;
  options.log = [&](const std::string& l) { lines.push_back(l); };
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));
  Collector c;
  const auto events = c.drain(*jobs.watch(id));

  EXPECT_EQ(states(events),
            (std::vector<JobStatus>{JobStatus::kQueued, JobStatus::kRunning, JobStatus::kDone}));
  EXPECT_EQ(sampleEvents(events), 4);
  const auto job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kDone);
  EXPECT_EQ(job->samples_done, 4);
  EXPECT_EQ(job->total_samples, 4);
  EXPECT_GT(job->finished_ms, 0);
  const auto samples = store.samples(id);
  ASSERT_EQ(samples.size(), 4u);
  for (std::size_t i = 1; i < samples.size(); ++i) {
    EXPECT_LT(samples[i].separation_index, samples[i - 1].separation_index);
  }
  EXPECT_FALSE(store.checkpoint(id)) << "dropped once the job is done";
  EXPECT_EQ(store.trajectories(id).size(), 1u) << "recordings are stored at the end";
  EXPECT_EQ(script.creates.load(), 1);
  // One log line per job event.
  EXPECT_GE(lines.size(), events.size());
}

TEST(JobManager, InvalidSpecIsRejectedWithTheFieldNamed) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  v1::JobSpec spec = tinySpec();
  spec.set_rpm(-3);
  auto mixing = toMixingSpec(spec);
  ASSERT_TRUE(mixing.ok());
  auto id = jobs.submit(*mixing, encodeSpec(spec));
  ASSERT_FALSE(id.ok());
  EXPECT_EQ(id.error().kind, core::Error::Kind::kInvalidArgument);
  EXPECT_NE(id.error().message.find("rpm"), std::string::npos);
  EXPECT_TRUE(store.listJobs({}).empty()) << "nothing stored for a rejected spec";
}

TEST(JobManager, PhysicsFailureFailsTheJobKeepingTheMessage) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.fail_at = 2;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(5));
  Collector c;
  const auto events = c.drain(*jobs.watch(id));
  EXPECT_EQ(states(events).back(), JobStatus::kFailed);
  const auto job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kFailed);
  EXPECT_NE(job->error.find("particle 3"), std::string::npos) << job->error;
  EXPECT_EQ(job->samples_done, 2) << "the samples before the blow-up are kept";
}

TEST(JobManager, AFailedJobResumesFromItsCheckpointAtAnotherStep) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.fail_at = 2;  // the third advance: after the fill and one sample
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));
  Collector c;
  (void)c.drain(*jobs.watch(id));
  ASSERT_EQ(store.job(id)->status, JobStatus::kFailed);
  ASSERT_EQ(store.job(id)->samples_done, 2);
  ASSERT_TRUE(store.checkpoint(id).has_value()) << "a failed job keeps its checkpoint";

  // Refused: an invalid spec names its field, and nothing changes.
  v1::JobSpec bad = tinySpec(3);
  bad.set_rpm(-1);
  auto refused = jobs.resume(id, *toMixingSpec(bad), encodeSpec(bad));
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("rpm"), std::string::npos);
  EXPECT_EQ(store.job(id)->status, JobStatus::kFailed);

  v1::JobSpec finer = tinySpec(3);
  finer.set_rayleigh_fraction(0.1);
  auto resumed = jobs.resume(id, *toMixingSpec(finer), encodeSpec(finer));
  ASSERT_TRUE(resumed.ok()) << resumed.error().message;
  EXPECT_EQ(*resumed, storage::ResumeOutcome::kQueued);
  const auto events = c.drain(*jobs.watch(id));
  EXPECT_EQ(states(events).back(), JobStatus::kDone);
  const auto job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kDone);
  EXPECT_TRUE(job->error.empty());
  EXPECT_EQ(job->samples_done, 4);
  EXPECT_EQ(script.creates.load(), 1) << "resumed, not run again from scratch";
  EXPECT_EQ(script.restores.load(), 1);
  EXPECT_DOUBLE_EQ(script.restored_rayleigh_fraction.load(), 0.1);
  v1::JobSpec stored;
  ASSERT_TRUE(stored.ParseFromString(job->spec));
  EXPECT_DOUBLE_EQ(stored.rayleigh_fraction(), 0.1) << "the step change stays with the job";
  EXPECT_FALSE(store.checkpoint(id).has_value()) << "a done job drops its checkpoint";

  // Only a failed job resumes.
  auto again = jobs.resume(id, *toMixingSpec(finer), encodeSpec(finer));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, storage::ResumeOutcome::kNotFailed);
  auto missing = jobs.resume(id + 100, *toMixingSpec(finer), encodeSpec(finer));
  ASSERT_TRUE(missing.ok());
  EXPECT_EQ(*missing, storage::ResumeOutcome::kNotFound);
}

TEST(JobManager, AJobThatFailedBeforeItsFirstSampleCannotResume) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.fail_at = 0;  // in the fill
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));
  Collector c;
  (void)c.drain(*jobs.watch(id));
  ASSERT_EQ(store.job(id)->status, JobStatus::kFailed);
  v1::JobSpec finer = tinySpec(3);
  finer.set_rayleigh_fraction(0.1);
  auto r = jobs.resume(id, *toMixingSpec(finer), encodeSpec(finer));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, storage::ResumeOutcome::kNoCheckpoint);
}

TEST(JobManager, CancelsAQueuedJobWithoutRunningIt) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 30ms;
  JobManager jobs(store, testDoubleEngine(script), {});  // one worker
  jobs.start();
  const auto first = submit(jobs, tinySpec(3));
  const auto second = submit(jobs, tinySpec(3));
  EXPECT_EQ(jobs.cancel(second), CancelOutcome::kCancelled);
  EXPECT_EQ(store.job(second)->status, JobStatus::kCancelled);
  Collector c;
  c.drain(*jobs.watch(first));
  EXPECT_EQ(script.creates.load(), 1) << "the cancelled job never got a run";
  EXPECT_EQ(jobs.cancel(second), CancelOutcome::kAlreadyFinished);
  EXPECT_EQ(jobs.cancel(9999), CancelOutcome::kNotFound);
}

TEST(JobManager, CancelsARunningJobWithinOneSample) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 200ms;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(50));
  ASSERT_TRUE(waitFor([&] { return store.job(id)->samples_done >= 1; }));
  const auto asked = std::chrono::steady_clock::now();
  EXPECT_EQ(jobs.cancel(id), CancelOutcome::kCancelling);
  Collector c;
  const auto events = c.drain(*jobs.watch(id));
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 200ms);
  EXPECT_EQ(states(events).back(), JobStatus::kCancelled);
  EXPECT_EQ(store.job(id)->status, JobStatus::kCancelled);
  EXPECT_LE(store.job(id)->samples_done, 3);
}

TEST(JobManager, TwoWorkersRunTwoJobsAtOnce) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 20ms;
  JobManagerOptions options;
  options.workers = 2;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto a = submit(jobs, tinySpec(4));
  const auto b = submit(jobs, tinySpec(4));
  Collector ca, cb;
  ca.drain(*jobs.watch(a));
  cb.drain(*jobs.watch(b));
  EXPECT_EQ(store.job(a)->status, JobStatus::kDone);
  EXPECT_EQ(store.job(b)->status, JobStatus::kDone);
  EXPECT_EQ(script.max_running.load(), 2);
}

TEST(JobManager, OneWorkerRunsJobsOneAfterAnother) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 5ms;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto a = submit(jobs, tinySpec(2));
  const auto b = submit(jobs, tinySpec(2));
  Collector c;
  c.drain(*jobs.watch(b));
  EXPECT_EQ(script.max_running.load(), 1);
  EXPECT_LE(store.job(a)->finished_ms, store.job(b)->started_ms);
}

TEST(JobManager, LateWatcherGetsTheHistoryThenLiveEvents) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 30ms;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(6));
  ASSERT_TRUE(waitFor([&] { return store.job(id)->samples_done >= 3; }));
  Collector late;
  const auto events = late.drain(*jobs.watch(id));
  EXPECT_EQ(states(events).front(), JobStatus::kQueued) << "history from the start";
  EXPECT_EQ(sampleEvents(events), 7);
  EXPECT_EQ(states(events).back(), JobStatus::kDone);

  // Once finished, a watcher is served from storage.
  Collector after;
  const auto stored = after.drain(*jobs.watch(id));
  EXPECT_EQ(sampleEvents(stored), 7);
  EXPECT_EQ(states(stored).back(), JobStatus::kDone);
  EXPECT_FALSE(jobs.watch(12345));
}

TEST(JobManager, AWatcherThatNeverReadsDoesNotSlowTheJob) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  script.per_sample = 1ms;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  const auto id = submit(jobs, tinySpec(40));
  auto stalled = jobs.watch(id);  // held, never polled
  // The job is stored done, then its log is ended: under load (a sanitizer
  // build beside other work) a poll can fall between the two, so both are
  // waited for, within the same 5 s.
  ASSERT_TRUE(waitFor(
      [&] {
        return store.job(id)->status == JobStatus::kDone &&
               stalled->end() == EventLog::End::kFinished;
      },
      5s));
  EXPECT_GE(stalled->size(), 41u);
}

TEST(JobManager, ShutdownCheckpointsAndARestartResumesFromIt) {
  TempDb db;
  DoubleScript script;
  script.per_sample = 40ms;
  std::int64_t id = 0;
  std::int64_t queued_id = 0;
  int done_before = 0;
  {
    storage::JobStore store(db.path());
    JobManager jobs(store, testDoubleEngine(script), {});
    jobs.start();
    id = submit(jobs, tinySpec(8));
    const auto queued = submit(jobs, tinySpec(1));  // stays queued behind it
    ASSERT_TRUE(waitFor([&] { return store.job(id)->samples_done >= 3; }));
    auto log = jobs.watch(id);
    jobs.shutdown();
    EXPECT_EQ(log->end(), EventLog::End::kAborted);
    const auto job = store.job(id);
    EXPECT_EQ(job->status, JobStatus::kRunning) << "left running, to be resumed";
    done_before = job->samples_done;
    const auto ck = store.checkpoint(id);
    ASSERT_TRUE(ck);
    EXPECT_EQ(ck->samples_done, done_before);
    EXPECT_EQ(store.job(queued)->status, JobStatus::kQueued);
    queued_id = queued;
  }
  EXPECT_EQ(script.creates.load(), 1);
  script.per_sample = 2ms;
  storage::JobStore store(db.path());
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  Collector c;
  const auto events = c.drain(*jobs.watch(id));
  EXPECT_EQ(states(events).back(), JobStatus::kDone);
  EXPECT_EQ(sampleEvents(events), 9) << "stored samples first, then the rest";
  Collector c2;
  c2.drain(*jobs.watch(queued_id));
  EXPECT_EQ(script.restores.load(), 1);
  EXPECT_EQ(script.creates.load(), 1 + 1) << "only the queued job is created afresh";
  // Not restarted from zero: only the missing samples were computed.
  EXPECT_EQ(script.advances.load(), 9 + 1 + 2)
      << "9 samples, the one cut short by the stop, 2 more";
  const auto job = store.job(id);
  EXPECT_EQ(job->resume_count, 1);
  EXPECT_EQ(job->samples_done, 9);
}

TEST(JobManager, AJobLeftRunningWaitsAsQueuedUntilAWorkerTakesItAgain) {
  TempDb db;
  DoubleScript script;
  script.per_sample = 30ms;
  std::int64_t a = 0, b = 0;
  {
    storage::JobStore store(db.path());
    JobManagerOptions two;
    two.workers = 2;
    JobManager jobs(store, testDoubleEngine(script), two);
    jobs.start();
    a = submit(jobs, tinySpec(20));
    b = submit(jobs, tinySpec(20));
    ASSERT_TRUE(waitFor(
        [&] { return store.job(a)->samples_done >= 1 && store.job(b)->samples_done >= 1; }));
    jobs.shutdown();
    EXPECT_EQ(store.job(a)->status, JobStatus::kRunning);
    EXPECT_EQ(store.job(b)->status, JobStatus::kRunning);
  }
  // One worker now: the job it takes runs, the other is listed as what it
  // is, waiting, not as running.
  storage::JobStore store(db.path());
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  ASSERT_TRUE(waitFor([&] { return script.restores.load() >= 1; }));
  EXPECT_EQ(store.job(a)->status, JobStatus::kRunning);
  EXPECT_EQ(store.job(b)->status, JobStatus::kQueued);
  jobs.shutdown();
}

// A study of the double's specs: (rpm, seed) per point.
std::vector<StudyPointSpec> studyPoints(const std::vector<std::pair<double, int>>& points,
                                        double revolutions = 3) {
  std::vector<StudyPointSpec> out;
  for (const auto& [rpm, seed] : points) {
    v1::JobSpec spec = tinySpec(revolutions);
    spec.set_rpm(rpm);
    spec.set_seed(static_cast<std::uint64_t>(seed));
    auto mixing = toMixingSpec(spec);
    EXPECT_TRUE(mixing.ok());
    out.push_back(
        {*mixing, encodeSpec(spec),
         "rpm=" + std::to_string(static_cast<int>(rpm)) + "\nseed=" + std::to_string(seed)});
  }
  return out;
}

TEST(JobManager, AStudyPoursEachBedOnceAndItsOtherJobsStartFromIt) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 2;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  std::vector<std::int64_t> ids;
  // Three speeds on one bed (seed 1), one on another (seed 2).
  auto study = jobs.submitStudy("protocol", studyPoints({{10, 1}, {20, 1}, {30, 1}, {30, 2}}),
                                nullptr, {}, &ids);
  ASSERT_TRUE(study.ok()) << study.error().message;
  ASSERT_EQ(ids.size(), 4u);
  for (const auto id : ids) {
    Collector c;
    EXPECT_EQ(states(c.drain(*jobs.watch(id))).back(), JobStatus::kDone) << "job " << id;
  }
  EXPECT_EQ(script.creates.load(), 2) << "one pour per bed";
  EXPECT_EQ(script.from_beds.load(), 2) << "the other two speeds of seed 1 and nothing else";
  const auto r = store.study(*study);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->jobs.size(), 4u);
  int reused = 0;
  for (const auto& j : r->jobs) reused += j.bed_reused ? 1 : 0;
  EXPECT_EQ(reused, 2);
  EXPECT_FALSE(r->jobs[0].bed_reused) << "the first job of a bed pours it";
  EXPECT_FALSE(r->jobs[3].bed_reused);
  EXPECT_EQ(r->jobs[1].bed_key, r->jobs[0].bed_key);
  EXPECT_NE(r->jobs[3].bed_key, r->jobs[0].bed_key);
  EXPECT_TRUE(store.bed(r->jobs[0].bed_key));
  EXPECT_EQ(store.bed(r->jobs[0].bed_key)->poured_by, ids[0]);
  EXPECT_EQ(r->jobs[2].study_point, "rpm=30\nseed=1");
  // A later study of the same scene takes the stored bed: no pour at all.
  std::vector<std::int64_t> later;
  ASSERT_TRUE(jobs.submitStudy("again", studyPoints({{10, 2}}), nullptr, {}, &later).ok());
  Collector c;
  c.drain(*jobs.watch(later.at(0)));
  EXPECT_EQ(script.creates.load(), 2);
  EXPECT_EQ(script.from_beds.load(), 3);
}

TEST(JobManager, AStudyWithOneBadPointQueuesNone) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  auto points = studyPoints({{10, 1}, {20, 1}});
  points[1].spec.rpm = -5;
  points[1].point = "rpm=-5";
  auto study = jobs.submitStudy("bad", points);
  ASSERT_FALSE(study.ok());
  // The point is named before the field's own message (here admission's).
  EXPECT_EQ(study.error().message.rfind("points[1] (rpm=-5): rpm must be", 0), 0u)
      << study.error().message;
  EXPECT_TRUE(store.listJobs({}).empty());
  EXPECT_TRUE(store.listStudies(0, 10).empty());
}

TEST(JobManager, AStudyTheQueueCannotTakeWholeIsRefusedWhole) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.max_queued = 2;
  JobManager jobs(store, testDoubleEngine(script),
                  options);  // not started: nothing leaves the queue
  SubmitRefusal why = SubmitRefusal::kNone;
  auto study = jobs.submitStudy("big", studyPoints({{10, 1}, {20, 1}, {30, 1}}), &why);
  ASSERT_FALSE(study.ok());
  EXPECT_EQ(why, SubmitRefusal::kQueueFull);
  EXPECT_NE(study.error().message.find("this study has 3"), std::string::npos)
      << study.error().message;
  EXPECT_TRUE(store.listJobs({}).empty());
  EXPECT_TRUE(jobs.submitStudy("fits", studyPoints({{10, 1}, {20, 1}}), &why).ok());
}

TEST(JobManager, AStudyStoppedMidwayGoesOnFromItsCheckpointAndItsStoredBed) {
  TempDb db;
  DoubleScript script;
  script.per_sample = 30ms;
  std::vector<std::int64_t> ids;
  {
    storage::JobStore store(db.path());
    JobManager jobs(store, testDoubleEngine(script), {});
    jobs.start();
    ASSERT_TRUE(
        jobs.submitStudy("protocol", studyPoints({{10, 1}, {20, 1}, {30, 1}}, 6), nullptr, {}, &ids)
            .ok());
    ASSERT_TRUE(waitFor([&] { return store.job(ids[0])->samples_done >= 2; }));
    jobs.shutdown();
    EXPECT_EQ(store.job(ids[0])->status, JobStatus::kRunning);
    EXPECT_EQ(store.job(ids[1])->status, JobStatus::kQueued);
    EXPECT_TRUE(store.bed(store.job(ids[0])->bed_key)) << "stored once the pour ended";
  }
  script.per_sample = 2ms;
  storage::JobStore store(db.path());
  JobManager jobs(store, testDoubleEngine(script), {});
  jobs.start();
  for (const auto id : ids) {
    Collector c;
    EXPECT_EQ(states(c.drain(*jobs.watch(id))).back(), JobStatus::kDone) << "job " << id;
    EXPECT_EQ(store.samples(id).size(), 7u);
  }
  EXPECT_EQ(script.creates.load(), 1) << "the bed was poured once, before the stop";
  EXPECT_EQ(script.restores.load(), 1) << "the first job goes on from its checkpoint";
  EXPECT_EQ(script.from_beds.load(), 2);
}

TEST(EventLog, WakesAWaiterOnceAndSkipsOneThatWentAway) {
  EventLog log(1);
  struct Counter final : Waker {
    int n = 0;
    void wake() override { ++n; }
  };
  auto counter = std::make_shared<Counter>();
  JobEvent e;
  EXPECT_EQ(log.poll(0, &e, counter), EventLog::Poll::kPending);
  log.append({1, 0, StateEvent{JobStatus::kQueued, {}}});
  log.append({1, 0, StateEvent{JobStatus::kRunning, {}}});
  EXPECT_EQ(counter->n, 1) << "one-shot";
  EXPECT_EQ(log.poll(1, &e, counter), EventLog::Poll::kReady);
  EXPECT_EQ(log.poll(2, &e, counter), EventLog::Poll::kPending);
  counter.reset();  // the watcher is gone
  log.close(EventLog::End::kFinished);
  EXPECT_EQ(log.poll(2, &e, nullptr), EventLog::Poll::kEnded);
  log.append({1, 0, StateEvent{JobStatus::kDone, {}}});
  EXPECT_EQ(log.size(), 2u) << "nothing is appended after the end";
}

// --- leases: the worker protocol in-process (what WorkerService calls) ---

WorkerInfo remoteWorker(const std::string& name) {
  return {name, "test-host", 1, false};
}

SampleReport reportOf(std::int64_t id, int index) {
  SampleReport r;
  r.sample.job_id = id;
  r.sample.index = index;
  r.sample.revolution = index;
  r.sample.separation_index = 0.5 - 0.01 * index;
  r.total_samples = 4;
  r.checkpoint = {1, 2, 3, static_cast<std::uint8_t>(index)};
  return r;
}

// A lease that goes silent expires; the job goes to the next worker with a
// higher generation and its checkpoint, and every report under the old
// lease is refused and stored nowhere (fencing).
TEST(Leases, AnExpiredLeaseIsFencedOffAndTheJobResumesOnTheNextWorker) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;  // only the remote workers of this test
  options.lease_timeout = 200ms;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));

  const auto first = jobs.lease(remoteWorker("a"), 0ms);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->job_id, id);
  EXPECT_TRUE(first->checkpoint.empty());
  EXPECT_FALSE(jobs.lease(remoteWorker("b"), 0ms).has_value()) << "one job, leased once";
  EXPECT_EQ(jobs.running(*first, 4, false, true), LeaseAnswer::kGo);
  EXPECT_EQ(jobs.sample(*first, reportOf(id, 0)), LeaseAnswer::kGo);
  EXPECT_EQ(store.job(id)->status, JobStatus::kRunning);
  EXPECT_EQ(store.job(id)->worker, "a");

  // Silent past the timeout (the reaper looks every timeout / 4).
  ASSERT_TRUE(waitFor([&] { return store.job(id)->status == JobStatus::kQueued; }, 5s));
  EXPECT_EQ(jobs.heartbeat(*first), LeaseAnswer::kLost);

  const auto second = jobs.lease(remoteWorker("b"), 0ms);
  ASSERT_TRUE(second.has_value());
  EXPECT_GT(second->generation, first->generation);
  EXPECT_EQ(second->checkpoint, reportOf(id, 0).checkpoint) << "resumes from the last sample";
  // The first worker wakes up and reports: refused, nothing stored.
  EXPECT_EQ(jobs.sample(*first, reportOf(id, 1)), LeaseAnswer::kLost);
  FinishReport late;
  late.status = JobStatus::kDone;
  EXPECT_EQ(jobs.finish(*first, late), LeaseAnswer::kLost);
  EXPECT_EQ(store.samples(id).size(), 1u);
  EXPECT_EQ(store.job(id)->status, JobStatus::kRunning);

  EXPECT_EQ(jobs.running(*second, 4, true, false), LeaseAnswer::kGo);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(jobs.sample(*second, reportOf(id, i)), LeaseAnswer::kGo);
  FinishReport done;
  done.status = JobStatus::kDone;
  EXPECT_EQ(jobs.finish(*second, done), LeaseAnswer::kGo);
  EXPECT_EQ(store.job(id)->status, JobStatus::kDone);
  const auto samples = store.samples(id);
  ASSERT_EQ(samples.size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(samples[i].index, i) << "every sample once";

  const auto leases = store.leases(id);
  ASSERT_EQ(leases.size(), 2u);
  EXPECT_EQ(leases[0].holder.worker, "a");
  EXPECT_EQ(leases[0].outcome, "expired");
  EXPECT_EQ(leases[1].holder.worker, "b");
  EXPECT_EQ(leases[1].outcome, "done");
  EXPECT_EQ(store.job(id)->worker, "b");
}

// A restart puts the jobs that were running first, and a job that goes
// on from its checkpoint does not hold up the jobs of its bed: before, the
// queue went by id and a resuming job claimed its bed while it started, so
// a fresh job of another bed went ahead of the study's next speed.
TEST(Leases, ARestartResumesTheRunningJobsFirstAndTheyDoNotHoldTheirBed) {
  TempDb db;
  storage::JobStore store(db.path());
  // Left by a daemon that stopped: the study's 20 rpm job ran (from the
  // stored bed of seed 1, one sample and its checkpoint), its 10 rpm job
  // of the same bed and its seed-2 job still queued.
  std::vector<storage::StudyJobRow> rows;
  for (const auto& [rpm, bed] : {std::pair{10.0, "bed-1"}, {20.0, "bed-1"}, {30.0, "bed-2"}}) {
    v1::JobSpec spec = tinySpec(3);
    spec.set_rpm(rpm);
    rows.push_back({encodeSpec(spec), rpm, "rpm=" + std::to_string(static_cast<int>(rpm)), bed});
  }
  std::vector<std::int64_t> ids;
  store.createStudy("restart", 1, rows, &ids);
  const std::vector<std::uint8_t> bed = {1, 2, 3}, checkpoint = {4, 5};
  store.saveBed({"bed-1", 80, ids[1], 1, bed});
  store.markRunning(ids[1], 2, 3, false);
  storage::SampleRecord first_sample;
  first_sample.job_id = ids[1];
  store.appendSample(first_sample, &checkpoint);

  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;  // the test's remote workers take the jobs, one lease each
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto a = jobs.lease(remoteWorker("a"), 0ms);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->job_id, ids[1]) << "the job that was running goes first";
  EXPECT_EQ(a->checkpoint, checkpoint);
  EXPECT_TRUE(a->bed.empty()) << "it goes on from its checkpoint, not from the bed";
  const auto b = jobs.lease(remoteWorker("b"), 0ms);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->job_id, ids[0]) << "not held up by the resuming job of its bed";
  EXPECT_EQ(b->bed, bed) << "it starts from the stored bed";
  const auto c = jobs.lease(remoteWorker("c"), 0ms);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->job_id, ids[2]);
  EXPECT_TRUE(c->pours_bed) << "seed 2's bed is not stored yet";
}

// Heartbeats keep a lease alive past the timeout; a cancel reaches the
// worker as the heartbeat's answer; a handed-back job waits at the head of
// the queue with the checkpoint it handed back.
TEST(Leases, HeartbeatsKeepALeaseCancelAndHandBackAreAnswers) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;
  options.lease_timeout = 300ms;
  options.hand_back_wait = 100ms;  // the last lease is still open at the end
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto a = submit(jobs, tinySpec(3));
  const auto b = submit(jobs, tinySpec(3));

  auto lease = jobs.lease(remoteWorker("w"), 0ms);
  ASSERT_TRUE(lease && lease->job_id == a);
  EXPECT_EQ(jobs.running(*lease, 4, false, false), LeaseAnswer::kGo);
  for (int i = 0; i < 10; ++i) {
    std::this_thread::sleep_for(60ms);  // 600 ms in all, twice the timeout
    ASSERT_EQ(jobs.heartbeat(*lease), LeaseAnswer::kGo) << i;
  }
  EXPECT_EQ(jobs.handBack(*lease, 0, {9, 9, 9}), LeaseAnswer::kGo);
  EXPECT_EQ(store.job(a)->status, JobStatus::kQueued);
  auto again = jobs.lease(remoteWorker("v"), 0ms);
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->job_id, a) << "a handed-back job goes first";
  EXPECT_EQ(again->checkpoint, (std::vector<std::uint8_t>{9, 9, 9}));
  EXPECT_EQ(store.leases(a).front().outcome, "handed back");

  EXPECT_EQ(jobs.cancel(a), CancelOutcome::kCancelling);
  EXPECT_EQ(jobs.heartbeat(*again), LeaseAnswer::kCancel);
  FinishReport cancelled;
  cancelled.status = JobStatus::kCancelled;
  EXPECT_EQ(jobs.finish(*again, cancelled), LeaseAnswer::kGo);
  EXPECT_EQ(store.job(a)->status, JobStatus::kCancelled);

  const auto workers = jobs.workers();
  ASSERT_EQ(workers.size(), 2u);
  for (const auto& w : workers) EXPECT_EQ(w.job_id, 0) << w.info.name;
  EXPECT_EQ(jobs.lease(remoteWorker("w"), 0ms)->job_id, b);
}

// With no local workers and no remote worker, nothing runs: the queue waits.
TEST(Leases, WorkersZeroOnlyServesTheQueue) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = submit(jobs, tinySpec(1));
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(store.job(id)->status, JobStatus::kQueued);
  EXPECT_EQ(script.creates.load(), 0);
  EXPECT_TRUE(jobs.workers().empty());
}

// A cancel asked for while a remote worker runs the job, whose worker then
// dies before it hears of it: the job ends cancelled, not back in the queue.
TEST(Leases, ACancelPendingWhenTheLeaseExpiresEndsTheJobCancelled) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;
  options.lease_timeout = 200ms;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));
  const auto lease = jobs.lease(remoteWorker("doomed"), 0ms);
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(jobs.running(*lease, 4, false, false), LeaseAnswer::kGo);
  EXPECT_EQ(jobs.cancel(id), CancelOutcome::kCancelling);
  ASSERT_TRUE(waitFor([&] { return store.job(id)->status == JobStatus::kCancelled; }, 5s));
  EXPECT_FALSE(jobs.lease(remoteWorker("next"), 0ms).has_value()) << "nothing left to run";
  EXPECT_EQ(jobs.heartbeat(*lease), LeaseAnswer::kLost);
  EXPECT_EQ(store.leases(id).front().outcome, "expired");
}

// A job whose remote workers keep dying (a job that takes them down) is
// failed after max_resumes expired leases, not handed to every worker in
// turn for ever.
TEST(Leases, AJobThatLosesItsWorkersMoreThanMaxResumesTimesFails) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;
  options.lease_timeout = 100ms;
  options.max_resumes = 2;
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  const auto id = submit(jobs, tinySpec(3));
  for (int round = 1; round <= 3; ++round) {
    auto lease = jobs.lease(remoteWorker("w" + std::to_string(round)), 2s);
    ASSERT_TRUE(lease.has_value()) << "round " << round;
    // Silent (a heartbeat would keep it): the lease expires.
    ASSERT_TRUE(waitFor([&] { return store.expiredLeases(id) == round; }, 5s)) << round;
    EXPECT_EQ(jobs.heartbeat(*lease), LeaseAnswer::kLost);
  }
  ASSERT_TRUE(waitFor([&] { return store.job(id)->status == JobStatus::kFailed; }, 5s));
  EXPECT_NE(store.job(id)->error.find("lost 3 times"), std::string::npos) << store.job(id)->error;
  EXPECT_EQ(store.expiredLeases(id), 3);
  EXPECT_FALSE(jobs.lease(remoteWorker("w4"), 0ms).has_value());
}

// A study job handed back in the middle of its pour still pours the bed
// (from its checkpoint) and stores it for the others: its next lease says
// so, and the others wait for it meanwhile.
TEST(Leases, AStudyJobHandedBackMidPourStillPoursTheBed) {
  TempDb db;
  storage::JobStore store(db.path());
  DoubleScript script;
  JobManagerOptions options;
  options.workers = 0;
  options.hand_back_wait = 100ms;  // the last lease is still open at the end
  JobManager jobs(store, testDoubleEngine(script), options);
  jobs.start();
  std::vector<std::int64_t> ids;
  ASSERT_TRUE(jobs.submitStudy("pour", studyPoints({{10, 1}, {20, 1}}), nullptr, {}, &ids).ok());
  auto first = jobs.lease(remoteWorker("a"), 0ms);
  ASSERT_TRUE(first.has_value());
  EXPECT_TRUE(first->pours_bed);
  EXPECT_EQ(jobs.running(*first, 4, false, /*filling=*/true), LeaseAnswer::kGo);
  EXPECT_FALSE(jobs.lease(remoteWorker("b"), 0ms).has_value()) << "the other waits for the bed";
  EXPECT_EQ(jobs.handBack(*first, 0, {7, 7}), LeaseAnswer::kGo);
  auto again = jobs.lease(remoteWorker("b"), 0ms);
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->job_id, first->job_id) << "the handed-back job goes first";
  EXPECT_EQ(again->checkpoint, (std::vector<std::uint8_t>{7, 7}));
  EXPECT_TRUE(again->pours_bed) << "resumed mid-pour, it still pours and keeps the bed";
  EXPECT_EQ(jobs.running(*again, 4, true, /*filling=*/true), LeaseAnswer::kGo);
  EXPECT_EQ(jobs.bed(*again, {1, 2, 3}, 60), LeaseAnswer::kGo);
  auto other = jobs.lease(remoteWorker("c"), 0ms);
  ASSERT_TRUE(other.has_value()) << "the bed is stored: the other job starts";
  EXPECT_EQ(other->bed, (std::vector<std::uint8_t>{1, 2, 3}));
  EXPECT_EQ(jobs.running(*other, 4, false, false), LeaseAnswer::kGo);
  EXPECT_TRUE(store.job(other->job_id)->bed_reused) << "a remote job from a stored bed says so";
}

}  // namespace
}  // namespace ustir::server
