// JobStore: the ustir database (jobs, samples, checkpoints, fits,
// trajectories, velocity fields, snapshots) over SQLite in WAL mode.
//
// Two connections: one for writes (worker threads, submit, cancel) and one
// for reads (the gRPC handlers). With WAL a reader never waits for a writer,
// so a worker storing a checkpoint does not stall a ListJobs; each connection
// is guarded by its own mutex and every write is one short transaction.
// Thread-safe. Errors are StorageError.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "storage/records.h"
#include "storage/sqlite.h"

namespace ustir::storage {

struct Migration {
  int version;      // user_version after this step: 1, 2, ...
  const char* sql;  // one or more statements
};

// The schema history, in order. Append only: never edit a released step.
std::span<const Migration> migrations();

// Brings db up to the last version in steps, all pending ones in a single
// transaction (PRAGMA user_version is transactional). Refuses a database
// newer than steps knows. Returns the resulting version.
int migrate(Database& db, std::span<const Migration> steps);

enum class DeleteOutcome { kDeleted, kNotFound, kNotFinished };
enum class ResumeOutcome { kQueued, kNotFound, kNotFailed, kNoCheckpoint };

// What reclaimSpace did, in pages of page_size bytes.
struct SpaceReport {
  std::int64_t page_size = 0;
  std::int64_t pages_before = 0;
  std::int64_t pages_after = 0;
};

class JobStore {
 public:
  // Opens or creates the file (":memory:" gives one shared connection).
  explicit JobStore(const std::string& path);
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  int schemaVersion();

  // --- jobs ---
  std::int64_t createJob(const std::string& spec, double rpm, std::int64_t created_ms);
  std::optional<JobRecord> job(std::int64_t id);
  // Ordered by id; at most filter.limit rows.
  std::vector<JobRecord> listJobs(const JobFilter& filter);
  // Jobs left queued or running by a previous daemon, oldest first.
  std::vector<JobRecord> unfinishedJobs();

  // Proves the database writable (one small write); throws StorageError if not.
  void probeWritable(std::int64_t now_ms);
  // Caps the database file at about this many bytes (PRAGMA max_page_count):
  // a write past it fails as a full disk would. 0 = no cap.
  void setMaxBytes(std::int64_t bytes);

  // queued -> running before a worker builds the run (so that a daemon that
  // dies building it leaves the job 'running', counted at the next start).
  void markStarted(std::int64_t id, std::int64_t started_ms);
  // At start, for a job left 'running': counts an unclean stop unless the
  // previous daemon checkpointed it at a clean stop, and puts it back to
  // 'queued' (it waits for a worker like any other); returns the count.
  int countUncleanStop(std::int64_t id);
  // queued|running -> running; resumed counts a restart from a checkpoint.
  void markRunning(std::int64_t id, std::int64_t started_ms, int total_samples, bool resumed);
  // Sets a terminal state (done, failed, cancelled) and drops the checkpoint,
  // storing the run's recordings in the same transaction.
  void finishJob(std::int64_t id, JobStatus status, std::int64_t finished_ms,
                 const std::string& error, const std::vector<TrajectoryRecord>& trajectories,
                 const std::vector<VelocityFieldRecord>& fields);
  // queued -> cancelled; false if the job was not queued (any more).
  // A failed job that kept a checkpoint goes back to 'queued' with the
  // given spec (its step changed); the next run restores the checkpoint.
  // The count of unclean stops starts again: the user asked for this run.
  ResumeOutcome resumeFailed(std::int64_t id, const std::string& spec);
  // The job's finer stretches and step changes, replacing what was stored.
  void saveStepHistory(std::int64_t id, const std::vector<StepRecord>& rows);
  std::vector<StepRecord> stepHistory(std::int64_t id);
  bool cancelQueued(std::int64_t id, std::int64_t finished_ms);

  // --- samples and checkpoints ---
  // One transaction: the sample, the job's progress columns and (if given)
  // the run's checkpoint taken right after this sample. A sample already
  // stored (same job and index, e.g. re-taken after a resume) is kept.
  void appendSample(const SampleRecord& sample, const std::vector<std::uint8_t>* checkpoint);
  // at_clean_stop: taken by a stopping daemon (the next start does not count
  // the stop against the job).
  void saveCheckpoint(const CheckpointRecord& checkpoint, bool at_clean_stop = false);
  std::optional<CheckpointRecord> checkpoint(std::int64_t job_id);
  std::vector<SampleRecord> samples(std::int64_t job_id);

  // --- recordings ---
  void addSnapshot(std::int64_t job_id, const SnapshotRecord& snapshot);
  std::vector<SnapshotRecord> snapshots(std::int64_t job_id);
  // Replaces the one at the same revolution.
  void addCrossSection(std::int64_t job_id, const CrossSectionRecord& section);
  std::vector<CrossSectionRecord> crossSections(std::int64_t job_id);  // by revolution
  std::vector<TrajectoryRecord> trajectories(std::int64_t job_id);
  std::vector<VelocityFieldRecord> velocityFields(std::int64_t job_id);

  // --- housekeeping ---
  // Deletes a finished (done, failed, cancelled) job with everything stored
  // for it; a queued or running one is kNotFinished.
  DeleteOutcome deleteJob(std::int64_t id);
  // Deletes every finished job that finished before this time; their ids.
  std::vector<std::int64_t> deleteFinishedBefore(std::int64_t finished_before_ms);
  // Gives freed pages back to the file system and truncates the WAL.
  SpaceReport reclaimSpace();

  // --- studies and beds ---
  // One transaction: the study and its jobs, queued in the given order;
  // their ids appended to *job_ids.
  std::int64_t createStudy(const std::string& name, std::int64_t created_ms,
                           const std::vector<StudyJobRow>& jobs,
                           std::vector<std::int64_t>* job_ids);
  std::optional<StudyRecord> study(std::int64_t id);
  // Ordered by id, with their jobs; at most limit studies after after_id.
  std::vector<StudyRecord> listStudies(std::int64_t after_id, int limit);
  // Keeps the first bed stored under a key (a later one is ignored).
  void saveBed(const BedRecord& bed);
  std::optional<BedRecord> bed(const std::string& key);
  void markBedReused(std::int64_t job_id);

  // --- leases (workers) ---
  // queued -> running under a new lease: raises the job's lease generation
  // and returns it. remote: the lease of a worker outside the daemon, whose
  // death is not the daemon's (the next start does not count it as an
  // unclean stop).
  std::int64_t grantLease(std::int64_t id, const LeaseHolder& holder, bool remote,
                          std::int64_t granted_ms);
  void endLease(std::int64_t id, std::int64_t generation, const std::string& outcome,
                std::int64_t ended_ms);
  // running -> queued (its lease expired or was handed back); the
  // checkpoint stays for the next lease.
  void requeue(std::int64_t id);
  std::vector<LeaseRecord> leases(std::int64_t job_id);  // oldest first
  int expiredLeases(std::int64_t job_id);                // its leases that ended 'expired'

  // --- fits ---
  void saveFit(const FitRecord& fit);
  std::optional<FitRecord> fit(std::int64_t job_id);

 private:
  struct Connection {
    explicit Connection(const std::string& path) : db(path) {}
    std::mutex mutex;
    Database db;
  };

  std::vector<JobRecord> queryJobs(Statement& st);
  std::vector<StudyRecord> queryStudies(std::int64_t after_id, int limit);

  std::unique_ptr<Connection> writer_;
  std::unique_ptr<Connection> reader_owned_;
  Connection* reader_ = nullptr;  // reader_owned_ or, for ":memory:", writer_
};

}  // namespace ustir::storage
