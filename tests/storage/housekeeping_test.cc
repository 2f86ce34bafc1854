// The store's hardening: bounded resumes (unclean stops), a writability
// probe, a size cap that fails writes as a full disk would, and deleting
// jobs with the space given back.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include "storage/job_store.h"
#include "tests/storage/temp_db.h"

namespace ustir::storage {
namespace {

using testing::TempDir;

TEST(UncleanStops, CountOnlyStopsWithoutACleanCheckpoint) {
  TempDir dir;
  JobStore store(dir.file("j.db"));
  const auto id = store.createJob("spec", 30, 1);
  store.markStarted(id, 2);
  EXPECT_EQ(store.job(id)->status, JobStatus::kRunning);
  EXPECT_EQ(store.countUncleanStop(id), 1) << "died while running: counted";
  store.saveCheckpoint({id, 1, 3, {1, 2, 3}}, /*at_clean_stop=*/true);
  EXPECT_EQ(store.countUncleanStop(id), 1) << "a SIGTERM checkpoint is not counted";
  store.markStarted(id, 4);
  EXPECT_EQ(store.countUncleanStop(id), 2);
  const auto queued = store.createJob("spec", 30, 5);
  EXPECT_EQ(store.countUncleanStop(queued), 0) << "a queued job never ran";
}

TEST(Probe, AWritableDatabasePassesAndAReadOnlyOneFails) {
  TempDir dir;
  const std::string path = dir.file("ro.db");
  {
    JobStore store(path);
    store.probeWritable(1);
  }
  if (geteuid() == 0) GTEST_SKIP() << "root writes read-only files anyway";
  chmod(path.c_str(), 0444);
  bool failed = false;
  try {
    JobStore store(path);
    store.probeWritable(2);
  } catch (const StorageError&) {
    failed = true;
  }
  EXPECT_TRUE(failed);
}

// Writable by permissions but not in fact (root ignores a read-only mode):
// another process holds the write lock for longer than the busy timeout.
TEST(Probe, ADatabaseThatCannotBeWrittenFailsTheProbe) {
  TempDir dir;
  const std::string path = dir.file("locked.db");
  JobStore store(path);
  Database other(path);
  other.exec("BEGIN IMMEDIATE");
  EXPECT_THROW(store.probeWritable(1), StorageError);
  other.exec("ROLLBACK");
  EXPECT_NO_THROW(store.probeWritable(2));
}

TEST(MaxBytes, AWritePastTheCapFailsLikeAFullDisk) {
  TempDir dir;
  JobStore store(dir.file("cap.db"));
  const auto id = store.createJob("spec", 30, 1);
  store.setMaxBytes(200'000);
  const std::vector<std::uint8_t> big(400'000, 7);
  EXPECT_THROW(store.saveCheckpoint({id, 1, 2, big}), StorageError);
  // The job row can still be finished: the failed write was rolled back.
  store.finishJob(id, JobStatus::kFailed, 3, "disk full", {}, {});
  EXPECT_EQ(store.job(id)->status, JobStatus::kFailed);
}

TEST(Delete, OnlyFinishedJobsAndTheSpaceComesBack) {
  TempDir dir;
  const std::string path = dir.file("d.db");
  JobStore store(path);
  const auto running = store.createJob("spec", 30, 1);
  store.markStarted(running, 1);
  EXPECT_EQ(store.deleteJob(running), DeleteOutcome::kNotFinished);
  EXPECT_EQ(store.deleteJob(999), DeleteOutcome::kNotFound);

  std::vector<std::int64_t> done;
  for (int i = 0; i < 5; ++i) {
    const auto id = store.createJob("spec", 30, 1);
    store.addSnapshot(id, {0, std::string(200'000, 'v')});
    store.finishJob(id, JobStatus::kDone, 100 + i, "", {}, {});
    done.push_back(id);
  }
  store.reclaimSpace();
  const auto full = std::filesystem::file_size(path);
  EXPECT_EQ(store.deleteJob(done[0]), DeleteOutcome::kDeleted);
  EXPECT_FALSE(store.job(done[0]).has_value());
  EXPECT_TRUE(store.snapshots(done[0]).empty()) << "recordings go with the job";
  const auto pruned = store.deleteFinishedBefore(103);
  EXPECT_EQ(pruned, (std::vector<std::int64_t>{done[1], done[2]}));
  const SpaceReport space = store.reclaimSpace();
  EXPECT_LT(space.pages_after, space.pages_before);
  EXPECT_LT(std::filesystem::file_size(path), full / 2) << "freed pages go back to the disk";
  EXPECT_EQ(std::filesystem::file_size(path + "-wal"), 0u) << "the WAL is truncated";
  EXPECT_TRUE(store.job(done[3]).has_value());
}

TEST(AutoVacuum, AnOldDatabaseWithoutItIsConvertedOnOpen) {
  TempDir dir;
  const std::string path = dir.file("old.db");
  {
    Database db(path);
    migrate(db, migrations().first(2));
  }
  JobStore store(path);
  Database db(path);
  Statement& st = db.cached("PRAGMA auto_vacuum");
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.columnInt(0), 2) << "INCREMENTAL";
}

}  // namespace
}  // namespace ustir::storage
