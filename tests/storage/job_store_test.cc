#include "storage/job_store.h"

#include <gtest/gtest.h>

#include <thread>

#include "tests/storage/temp_db.h"

namespace ustir::storage {
namespace {

using testing::TempDir;

SampleRecord sample(std::int64_t job, int index) {
  SampleRecord s;
  s.job_id = job;
  s.index = index;
  s.revolution = index * 0.5;
  s.sim_time_s = index * 1.25;
  s.separation_index = 0.5 / (1 + index);
  s.lacey_index = 0.1 * index;
  s.particles_in_slab = 100 + index;
  s.particles_lost = index / 2;
  s.wall_time_s = 3.0 * index;
  s.recorded_ms = 1000 + index;
  s.recoveries = index / 3;
  s.pinches = index / 2;
  s.max_overlap_fraction = 0.01 * index;
  return s;
}

int tableCount(Database& db, const std::string& name) {
  Statement& st = db.cached("SELECT count(*) FROM sqlite_schema WHERE type = 'table' AND name = ?");
  st.bind(1, name);
  EXPECT_TRUE(st.step());
  return st.columnInt(0);
}

TEST(Migrations, FreshDatabaseReachesTheLastVersion) {
  TempDir dir;
  JobStore store(dir.file("u.db"));
  EXPECT_EQ(store.schemaVersion(), migrations().back().version);
  Database db(dir.file("u.db"));
  for (const char* t :
       {"jobs", "samples", "checkpoints", "fits", "trajectories", "velocity_fields", "snapshots"}) {
    EXPECT_EQ(tableCount(db, t), 1) << t;
  }
}

TEST(Migrations, VersionsAreConsecutiveFromOne) {
  int expected = 1;
  for (const Migration& m : migrations()) EXPECT_EQ(m.version, expected++);
}

TEST(Migrations, UpgradesAnOldDatabaseKeepingItsRows) {
  TempDir dir;
  const std::string path = dir.file("old.db");
  {
    Database db(path);
    EXPECT_EQ(migrate(db, migrations().first(1)), 1);
    db.exec("INSERT INTO jobs (state, spec, rpm, created_ms) VALUES ('done', x'0102', 20, 5)");
    EXPECT_EQ(tableCount(db, "fits"), 0);
  }
  JobStore store(path);
  EXPECT_EQ(store.schemaVersion(), migrations().back().version);
  const auto job = store.job(1);
  ASSERT_TRUE(job);
  EXPECT_EQ(job->status, JobStatus::kDone);
  EXPECT_EQ(job->spec, std::string("\x01\x02", 2));
  EXPECT_DOUBLE_EQ(job->rpm, 20);
}

TEST(Migrations, IsIdempotent) {
  TempDir dir;
  Database db(dir.file("i.db"));
  const int v = migrate(db, migrations());
  EXPECT_EQ(migrate(db, migrations()), v);
  EXPECT_EQ(db.userVersion(), v);
}

TEST(Migrations, AFailingStepLeavesTheDatabaseUntouched) {
  TempDir dir;
  Database db(dir.file("f.db"));
  const Migration steps[] = {{1, "CREATE TABLE a (x INTEGER)"}, {2, "CREATE TABLE oops ("}};
  EXPECT_THROW(migrate(db, steps), StorageError);
  EXPECT_EQ(db.userVersion(), 0);
  EXPECT_EQ(tableCount(db, "a"), 0);
}

TEST(Migrations, RefusesADatabaseFromANewerBuild) {
  TempDir dir;
  const std::string path = dir.file("n.db");
  {
    Database db(path);
    db.exec("PRAGMA user_version = 999");
  }
  EXPECT_THROW(JobStore store(path), StorageError);
}

TEST(Migrations, AVersion4DatabaseGainsStudiesAndKeepsItsJobsOutOfThem) {
  TempDir dir;
  const std::string path = dir.file("v4.db");
  {
    Database db(path);
    EXPECT_EQ(migrate(db, migrations().first(4)), 4);
    db.exec("INSERT INTO jobs (state, spec, rpm, created_ms) VALUES ('queued', x'01', 30, 5)");
  }
  JobStore store(path);
  const auto job = store.job(1);
  ASSERT_TRUE(job);
  EXPECT_EQ(job->study_id, 0);
  EXPECT_EQ(job->bed_key, "");
  EXPECT_FALSE(job->bed_reused);
  Database db(path);
  EXPECT_EQ(tableCount(db, "studies"), 1);
  EXPECT_EQ(tableCount(db, "beds"), 1);
  EXPECT_EQ(tableCount(db, "cross_sections"), 1);
}

TEST(JobStore, AStudyStoresItsJobsInOrderWithTheirPointsAndBedKeys) {
  TempDir dir;
  JobStore store(dir.file("s.db"));
  const std::int64_t lone = store.createJob("x", 30, 1);
  std::vector<std::int64_t> ids;
  const std::int64_t study = store.createStudy(
      "protocol", 77, {{"a", 10, "rpm=10", "key-1"}, {"b", 20, "rpm=20", "key-1"}}, &ids);
  ASSERT_EQ(ids.size(), 2u);
  EXPECT_GT(ids[0], lone);
  EXPECT_EQ(ids[1], ids[0] + 1);
  const auto r = store.study(study);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->name, "protocol");
  EXPECT_EQ(r->created_ms, 77);
  ASSERT_EQ(r->jobs.size(), 2u);
  EXPECT_EQ(r->jobs[0].id, ids[0]);
  EXPECT_EQ(r->jobs[0].spec, "a");
  EXPECT_EQ(r->jobs[0].study_id, study);
  EXPECT_EQ(r->jobs[0].study_point, "rpm=10");
  EXPECT_EQ(r->jobs[1].bed_key, "key-1");
  EXPECT_DOUBLE_EQ(r->jobs[1].rpm, 20);
  EXPECT_EQ(r->jobs[1].status, JobStatus::kQueued);
  EXPECT_EQ(store.job(lone)->study_id, 0);
  EXPECT_FALSE(store.study(study + 1));
  EXPECT_EQ(store.listStudies(0, 10).size(), 1u);
  EXPECT_TRUE(store.listStudies(study, 10).empty());
  // A study's jobs are ordinary jobs: listed, found and run as the others.
  EXPECT_EQ(store.listJobs({}).size(), 3u);
  store.markBedReused(ids[1]);
  EXPECT_TRUE(store.job(ids[1])->bed_reused);
  EXPECT_FALSE(store.job(ids[0])->bed_reused);
}

TEST(JobStore, CrossSectionsRoundTripByRevolutionAndGoWithTheirJob) {
  TempDir dir;
  JobStore store(dir.file("c.db"));
  const auto id = store.createJob("x", 30, 1);
  store.addCrossSection(id, {15.0, {{0.01, -0.02, 0.0035, 0.0014, 0.5, 1}}});
  store.addCrossSection(
      id, {0.0, {{-0.01, -0.03, 0.0035, 0.0014, -0.25, 0}, {0.02, -0.01, 0.0030, 0.0014, 1.5, 1}}});
  const auto got = store.crossSections(id);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].revolution, 0.0);
  ASSERT_EQ(got[0].ellipses.size(), 2u);
  EXPECT_EQ(got[0].ellipses[1].cx_m, 0.02);
  EXPECT_EQ(got[0].ellipses[1].angle_rad, 1.5);
  EXPECT_EQ(got[0].ellipses[1].layer, 1);
  EXPECT_EQ(got[1].ellipses.at(0).semi_minor_m, 0.0014);
  store.finishJob(id, JobStatus::kDone, 2, "", {}, {});
  EXPECT_EQ(store.deleteJob(id), DeleteOutcome::kDeleted);
  EXPECT_TRUE(store.crossSections(id).empty());
}

TEST(JobStore, TheFirstBedStoredUnderAKeyStays) {
  TempDir dir;
  JobStore store(dir.file("b.db"));
  EXPECT_FALSE(store.bed("k"));
  store.saveBed({"k", 100, 7, 50, {1, 2, 3}});
  store.saveBed({"k", 100, 8, 60, {9}});
  const auto b = store.bed("k");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->particles, 100);
  EXPECT_EQ(b->poured_by, 7);
  EXPECT_EQ(b->created_ms, 50);
  EXPECT_EQ(b->data, (std::vector<std::uint8_t>{1, 2, 3}));
  EXPECT_FALSE(store.bed("k2"));
}

TEST(JobStore, JobRoundTripAndStateTransitions) {
  TempDir dir;
  JobStore store(dir.file("j.db"));
  const std::string spec("spec\0bytes", 10);
  const auto id = store.createJob(spec, 30.0, 1234);
  auto job = store.job(id);
  ASSERT_TRUE(job);
  EXPECT_EQ(job->status, JobStatus::kQueued);
  EXPECT_EQ(job->spec, spec);
  EXPECT_EQ(job->created_ms, 1234);
  EXPECT_EQ(job->started_ms, 0);
  EXPECT_FALSE(job->last_sample);

  store.markRunning(id, 2000, 16, false);
  job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kRunning);
  EXPECT_EQ(job->started_ms, 2000);
  EXPECT_EQ(job->total_samples, 16);
  EXPECT_EQ(job->resume_count, 0);

  // A resume keeps the first start time and counts the restart.
  store.markRunning(id, 9000, 16, true);
  job = store.job(id);
  EXPECT_EQ(job->started_ms, 2000);
  EXPECT_EQ(job->resume_count, 1);

  store.finishJob(id, JobStatus::kFailed, 3000, "particle 7 blew up", {}, {});
  job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kFailed);
  EXPECT_EQ(job->error, "particle 7 blew up");
  EXPECT_EQ(job->finished_ms, 3000);
  EXPECT_FALSE(store.job(id + 100));
}

TEST(JobStore, SamplesCheckpointsAndProgress) {
  TempDir dir;
  JobStore store(dir.file("s.db"));
  const auto id = store.createJob("x", 10.0, 1);
  const std::vector<std::uint8_t> ck1 = {1, 2, 3};
  const std::vector<std::uint8_t> ck2 = {4, 5};
  store.appendSample(sample(id, 0), &ck1);
  store.appendSample(sample(id, 1), &ck2);
  store.appendSample(sample(id, 2), nullptr);

  const auto samples = store.samples(id);
  ASSERT_EQ(samples.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const SampleRecord want = sample(id, i);
    EXPECT_EQ(samples[i].index, i);
    EXPECT_DOUBLE_EQ(samples[i].revolution, want.revolution);
    EXPECT_DOUBLE_EQ(samples[i].separation_index, want.separation_index);
    EXPECT_DOUBLE_EQ(samples[i].lacey_index, want.lacey_index);
    EXPECT_EQ(samples[i].particles_in_slab, want.particles_in_slab);
    EXPECT_EQ(samples[i].particles_lost, want.particles_lost);
    EXPECT_DOUBLE_EQ(samples[i].wall_time_s, want.wall_time_s);
    EXPECT_EQ(samples[i].recoveries, want.recoveries);
    EXPECT_EQ(samples[i].pinches, want.pinches);
    EXPECT_DOUBLE_EQ(samples[i].max_overlap_fraction, want.max_overlap_fraction);
  }
  const auto job = store.job(id);
  EXPECT_EQ(job->samples_done, 3);
  ASSERT_TRUE(job->last_sample);
  EXPECT_EQ(job->last_sample->index, 2);
  EXPECT_EQ(job->last_sample->pinches, 1);

  // Only the latest checkpoint is kept, tagged with how far the run was.
  const auto ck = store.checkpoint(id);
  ASSERT_TRUE(ck);
  EXPECT_EQ(ck->data, ck2);
  EXPECT_EQ(ck->samples_done, 2);

  // A sample re-taken after a resume keeps the original row.
  SampleRecord again = sample(id, 1);
  again.separation_index = 99;
  store.appendSample(again, nullptr);
  EXPECT_DOUBLE_EQ(store.samples(id)[1].separation_index, sample(id, 1).separation_index);
  EXPECT_EQ(store.job(id)->samples_done, 3);

  store.finishJob(id, JobStatus::kDone, 5, "", {}, {});
  EXPECT_FALSE(store.checkpoint(id)) << "a finished job needs no checkpoint";
}

TEST(JobStore, AFailedJobKeepsItsCheckpointAndResumesWithANewSpec) {
  TempDir dir;
  JobStore store(dir.file("r.db"));
  const auto id = store.createJob("old spec", 30.0, 1);
  EXPECT_EQ(store.resumeFailed(id, "new spec"), ResumeOutcome::kNotFailed) << "queued";
  const std::vector<std::uint8_t> ck = {7, 8, 9};
  store.markStarted(id, 2);
  store.appendSample(sample(id, 0), &ck);
  store.finishJob(id, JobStatus::kFailed, 3, "particle 4 overlaps wall 'blade_4'", {}, {});
  ASSERT_TRUE(store.checkpoint(id)) << "kept for a resume";
  EXPECT_EQ(store.checkpoint(id)->data, ck);
  EXPECT_EQ(store.resumeFailed(id, "new spec"), ResumeOutcome::kQueued);
  const auto job = store.job(id);
  EXPECT_EQ(job->status, JobStatus::kQueued);
  EXPECT_EQ(job->spec, "new spec");
  EXPECT_TRUE(job->error.empty());
  EXPECT_EQ(job->finished_ms, 0);
  EXPECT_EQ(job->samples_done, 1) << "the samples before the failure stay";
  EXPECT_EQ(store.resumeFailed(id + 1, "x"), ResumeOutcome::kNotFound);

  // Failed before any checkpoint: nothing to resume from.
  const auto early = store.createJob("s", 30.0, 1);
  store.finishJob(early, JobStatus::kFailed, 3, "fill failed", {}, {});
  EXPECT_EQ(store.resumeFailed(early, "t"), ResumeOutcome::kNoCheckpoint);
  EXPECT_EQ(store.job(early)->status, JobStatus::kFailed);
}

TEST(JobStore, StepHistoryRoundTripsAndIsReplacedWhole) {
  TempDir dir;
  JobStore store(dir.file("h.db"));
  const auto id = store.createJob("x", 30.0, 1);
  EXPECT_TRUE(store.stepHistory(id).empty());
  StepRecord finer;
  finer.kind = StepRecord::Kind::kFiner;
  finer.start_s = 1.0;
  finer.end_s = 1.5;
  finer.time_step_s = 5e-6;
  finer.previous_step_s = 2e-5;
  finer.fault_time_s = 1.2;
  finer.reason = "particle 1036 overlaps particle 237";
  StepRecord resumed;
  resumed.kind = StepRecord::Kind::kResumed;
  resumed.start_s = resumed.end_s = 2.0;
  resumed.time_step_s = 1e-5;
  resumed.previous_step_s = 2e-5;
  store.saveStepHistory(id, {finer});
  store.saveStepHistory(id, {finer, resumed});
  const auto rows = store.stepHistory(id);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].kind, StepRecord::Kind::kFiner);
  EXPECT_DOUBLE_EQ(rows[0].end_s, 1.5);
  EXPECT_DOUBLE_EQ(rows[0].time_step_s, 5e-6);
  EXPECT_DOUBLE_EQ(rows[0].fault_time_s, 1.2);
  EXPECT_EQ(rows[0].reason, finer.reason);
  EXPECT_EQ(rows[1].kind, StepRecord::Kind::kResumed);
  EXPECT_DOUBLE_EQ(rows[1].previous_step_s, 2e-5);
  // Deleting the job deletes its history.
  store.finishJob(id, JobStatus::kDone, 5, "", {}, {});
  ASSERT_EQ(store.deleteJob(id), DeleteOutcome::kDeleted);
  EXPECT_TRUE(store.stepHistory(id).empty());
}

TEST(JobStore, RecordingsRoundTrip) {
  TempDir dir;
  JobStore store(dir.file("r.db"));
  const auto id = store.createJob("x", 10.0, 1);
  TrajectoryRecord t{7, {{0.0, 0.01, -0.02, 0.04}, {0.01, 0.011, -0.019, 0.041}}};
  VelocityFieldRecord f;
  f.revolution = 2;
  f.shaft_angle_deg = 90;
  f.nx = 2;
  f.ny = 1;
  f.x_min_m = -0.03;
  f.y_min_m = -0.033;
  f.dx_m = 0.0143;
  f.dy_m = 0.0145;
  f.vx_m_s = {0.1, -0.2};
  f.vy_m_s = {0.3, 0.4};
  f.count = {5, 0};
  store.finishJob(id, JobStatus::kDone, 2, "", {t}, {f});
  store.addSnapshot(id, {0, "# vtk DataFile Version 3.0\nbed\n"});
  store.addSnapshot(id, {1, "# vtk DataFile Version 3.0\nrev 1\n"});

  const auto ts = store.trajectories(id);
  ASSERT_EQ(ts.size(), 1u);
  EXPECT_EQ(ts[0].particle, 7);
  ASSERT_EQ(ts[0].points.size(), 2u);
  EXPECT_DOUBLE_EQ(ts[0].points[1].y_m, -0.019);
  const auto fs = store.velocityFields(id);
  ASSERT_EQ(fs.size(), 1u);
  EXPECT_EQ(fs[0].vx_m_s, f.vx_m_s);
  EXPECT_EQ(fs[0].vy_m_s, f.vy_m_s);
  EXPECT_EQ(fs[0].count, f.count);
  EXPECT_DOUBLE_EQ(fs[0].shaft_angle_deg, 90);
  const auto ss = store.snapshots(id);
  ASSERT_EQ(ss.size(), 2u);
  EXPECT_EQ(ss[1].revolution, 1);
  EXPECT_EQ(ss[1].vtk, "# vtk DataFile Version 3.0\nrev 1\n");
}

TEST(JobStore, FitsRoundTrip) {
  TempDir dir;
  JobStore store(dir.file("f.db"));
  const auto id = store.createJob("x", 10.0, 1);
  EXPECT_FALSE(store.fit(id));
  store.saveFit({id, 16, 0.074, 0.39, 0.23, 0.01, 0.02, 0.03, 0.98, 77});
  const auto fit = store.fit(id);
  ASSERT_TRUE(fit);
  EXPECT_EQ(fit->sample_count, 16);
  EXPECT_DOUBLE_EQ(fit->b, 0.23);
  EXPECT_DOUBLE_EQ(fit->b_se, 0.03);
  EXPECT_DOUBLE_EQ(fit->r_squared, 0.98);
}

TEST(JobStore, ListFiltersAndPages) {
  TempDir dir;
  JobStore store(dir.file("l.db"));
  std::vector<std::int64_t> ids;
  for (int i = 0; i < 7; ++i) ids.push_back(store.createJob("x", i % 2 ? 10.0 : 30.0, i));
  store.markRunning(ids[2], 1, 4, false);
  EXPECT_TRUE(store.cancelQueued(ids[3], 9));
  EXPECT_FALSE(store.cancelQueued(ids[2], 9)) << "a running job is not cancelled here";

  JobFilter by_rpm;
  by_rpm.rpm = 10.0;
  const auto tens = store.listJobs(by_rpm);
  ASSERT_EQ(tens.size(), 3u);
  for (const auto& j : tens) EXPECT_DOUBLE_EQ(j.rpm, 10.0);

  JobFilter queued;
  queued.status = JobStatus::kQueued;
  EXPECT_EQ(store.listJobs(queued).size(), 5u);

  JobFilter page;
  page.limit = 3;
  std::vector<std::int64_t> seen;
  for (;;) {
    const auto rows = store.listJobs(page);
    for (const auto& j : rows) seen.push_back(j.id);
    if (static_cast<int>(rows.size()) < page.limit) break;
    page.after_id = rows.back().id;
  }
  EXPECT_EQ(seen, ids);

  const auto open = store.unfinishedJobs();
  ASSERT_EQ(open.size(), 6u);
  EXPECT_EQ(open[0].id, ids[0]);
}

TEST(JobStore, SurvivesReopen) {
  TempDir dir;
  const std::string path = dir.file("p.db");
  std::int64_t id = 0;
  {
    JobStore store(path);
    id = store.createJob("persist", 20.0, 5);
    const std::vector<std::uint8_t> ck = {9, 9, 9};
    store.appendSample(sample(id, 0), &ck);
  }
  JobStore store(path);
  ASSERT_TRUE(store.job(id));
  EXPECT_EQ(store.samples(id).size(), 1u);
  EXPECT_EQ(store.checkpoint(id)->data, (std::vector<std::uint8_t>{9, 9, 9}));
}

TEST(JobStore, ReadersAreNotBlockedByAConcurrentWriter) {
  TempDir dir;
  JobStore store(dir.file("c.db"));
  const auto id = store.createJob("x", 30.0, 1);
  const std::vector<std::uint8_t> big(1 << 20, 0x5a);
  std::thread writer([&] {
    for (int i = 0; i < 30; ++i) store.appendSample(sample(id, i), &big);
  });
  int reads = 0;
  while (reads < 200) {
    const auto job = store.job(id);
    ASSERT_TRUE(job);
    EXPECT_LE(job->samples_done, 30);
    ++reads;
  }
  writer.join();
  EXPECT_EQ(store.job(id)->samples_done, 30);
}

}  // namespace
}  // namespace ustir::storage
