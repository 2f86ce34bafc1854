// JobManager: the job queue, its leases and the job state machine
//
//   queued -> running -> done | failed | cancelled
//   queued -> cancelled
//   running -(daemon stops)-> running (checkpointed; resumed on next start)
//   running -(lease expires, or the worker hands it back)-> queued
//
// Jobs run in workers that lease them (JobChannel, lease.h): the daemon's
// own threads ("local workers", JobManagerOptions::workers) call it
// directly, ustir-worker processes through the gRPC WorkerService; both run
// the same runLease(). It knows the core (MixingRun) and storage (JobStore),
// not gRPC: the services in service.cc and worker_service.cc are thin shims
// over it. The engine comes in as factories so the state machine can be
// tested with a double; the daemon passes realEngine().
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/common/result.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "server/admission.h"
#include "server/event_log.h"
#include "server/job_runner.h"
#include "server/lease.h"
#include "storage/job_store.h"

namespace ustir::server {

// One job of a study to submit: the spec, what storage keeps of it, and the
// point's settings as text ("rpm=30 seed=2").
struct StudyPointSpec {
  core::MixingSpec spec;
  std::string spec_bytes;
  std::string point;
};

struct JobManagerOptions {
  int workers = 1;          // local workers: jobs run at once in this process (0: none)
  int threads_per_job = 1;  // executor concurrency of each local worker (>= 1)
  // A remote worker heartbeats this often; its lease expires (the job goes
  // back to the queue, to resume from its last checkpoint) after
  // lease_timeout without a heartbeat or a report.
  std::chrono::milliseconds heartbeat_interval{2000};
  std::chrono::milliseconds lease_timeout{15000};
  // A local worker's heartbeat: how soon it sees a cancel or a stop.
  std::chrono::milliseconds local_heartbeat_interval{100};
  // At shutdown, how long to wait for remote workers to hand back a
  // checkpoint of where their jobs are (then they resume from the last sample).
  std::chrono::milliseconds hand_back_wait{5000};
  // One line per job event; the daemon writes it to stderr.
  std::function<void(const std::string&)> log;
  // What one job may cost (admitJob), checked at submit and again before a
  // stored job runs, so that a job queued by an older, laxer daemon cannot
  // take this one down.
  DaemonLimits limits;
  // Jobs waiting for a worker at most; submit refuses more.
  int max_queued = 1000;
  // Jobs waiting for a worker from one client (its address) at most, so
  // that one client cannot fill the queue for all.
  int max_queued_per_client = 100;
  // A job the daemon was running when it died (killed, crashed, out of
  // memory) is resumed at most this many times, then failed: a job that
  // kills the daemon must not kill it on every start. So is a job whose
  // remote workers' leases expired more often than this.
  int max_resumes = 3;
  // Called once when storage fails so that the manager cannot record a
  // job's end: the daemon turns its health to NOT_SERVING.
  std::function<void(const std::string&)> on_storage_failure;
};

// Why submit refused a job, beyond the spec being invalid.
enum class SubmitRefusal {
  kNone,
  kOverLimit,      // the job's estimated cost is above a DaemonLimits limit
  kQueueFull,      // max_queued jobs wait, or max_queued_per_client of this client's
  kStorageFailed,  // the daemon can no longer write its database
};

enum class CancelOutcome {
  kNotFound,
  kCancelled,        // was queued: cancelled now
  kCancelling,       // is running: stops within one sample
  kAlreadyFinished,  // done, failed or cancelled before
};

std::int64_t nowMs();

class JobManager final : public JobChannel {
 public:
  JobManager(storage::JobStore& store, Engine engine, JobManagerOptions options);
  ~JobManager();  // shutdown()
  JobManager(const JobManager&) = delete;
  JobManager& operator=(const JobManager&) = delete;

  // Re-queues what a previous daemon left queued or running (running first
  // would reorder; oldest first keeps submission order) and starts the
  // workers. Call once.
  void start();

  // Validates (kInvalidArgument naming the field) and queues a job.
  // spec_bytes is what storage keeps and decode_spec reads back.
  // *refusal (when given) says why a failed submit was refused; client
  // names the submitter for max_queued_per_client (empty: not counted).
  core::Result<std::int64_t> submit(const core::MixingSpec& spec, const std::string& spec_bytes,
                                    SubmitRefusal* refusal = nullptr,
                                    const std::string& client = {});
  // Validates every point (the error names the point) and queues them all
  // as one study, or none. The jobs of a study that share a bed key run
  // one after another through the pour: the first pours and settles the
  // bed and stores it, the others (and later studies of the same key)
  // start from it; a worker meanwhile takes other jobs.
  core::Result<std::int64_t> submitStudy(const std::string& name,
                                         const std::vector<StudyPointSpec>& points,
                                         SubmitRefusal* refusal = nullptr,
                                         const std::string& client = {},
                                         std::vector<std::int64_t>* job_ids = nullptr);
  CancelOutcome cancel(std::int64_t id);
  // Queues a failed job again to carry on from its last checkpoint with
  // `spec` (its own with another time step; spec_bytes as for submit).
  // Not counted against max_resumes: that bounds the daemon's own resumes
  // of jobs that killed it. kInvalidArgument for a bad spec; a job that
  // cannot resume (not found, not failed, no checkpoint) is the outcome.
  core::Result<storage::ResumeOutcome> resume(std::int64_t id, const core::MixingSpec& spec,
                                              const std::string& spec_bytes);

  // The job's events from the start, then live ones; nullptr if no such job.
  // A finished job's log is rebuilt from storage and already ended.
  std::shared_ptr<EventLog> watch(std::int64_t id);

  // Stops taking work, asks running jobs to stop, checkpoints them (they stay
  // 'running' in storage), ends every open log as kAborted and joins the
  // workers. Idempotent.
  void shutdown();
  bool stopping() const { return stopping_.load(); }

  // --- JobChannel: what workers, local and remote, call ---
  std::optional<Lease> lease(const WorkerInfo& worker, std::chrono::milliseconds wait) override;
  LeaseAnswer heartbeat(const Lease& lease) override;
  LeaseAnswer running(const Lease& lease, int total_samples, bool resumed, bool filling) override;
  LeaseAnswer fill(const Lease& lease, const core::FillProgress& progress) override;
  LeaseAnswer bed(const Lease& lease, std::vector<std::uint8_t> data, int particles) override;
  LeaseAnswer sample(const Lease& lease, SampleReport report) override;
  LeaseAnswer finish(const Lease& lease, FinishReport report) override;
  LeaseAnswer handBack(const Lease& lease, int samples_done,
                       std::vector<std::uint8_t> checkpoint) override;
  // Every worker seen in the last hour, local ones first.
  std::vector<WorkerStatus> workers();

  storage::JobStore& store() { return store_; }
  const DaemonLimits& limits() const { return options_.limits; }
  // Empty while storage works; else why it failed (the daemon is NOT_SERVING).
  std::string storageFailure() const;

 private:
  struct ActiveJob {
    std::int64_t id = 0;
    std::shared_ptr<EventLog> log;
    bool started = false;  // leased to a worker (guarded by mutex_, as all below)
    bool user_cancelled = false;
    std::string client;      // who submitted it (empty: recovered at start)
    std::string bed_key;     // non-empty: starts from (or pours) this stored bed
    bool holds_bed = false;  // bed_key is in claimed_beds_ for this job
    // It has samples stored, so its bed was poured and stored before them
    // and it goes on from its checkpoint: it neither waits for nor claims
    // its bed (a job pouring it, or starting from it, does not hold it up).
    bool resumes = false;
    std::int64_t generation = 0;  // of the lease it runs under (0: none)
    std::string worker;           // the worker holding the lease
    bool local = false;
    std::int64_t last_heard_ms = 0;
    int reports_in_flight = 0;  // fenced() handles alive: a report being stored
    bool ending = false;        // a Finish or HandBack of its lease is being stored
    bool from_bed = false;      // the lease starts it from a stored bed
    std::int64_t bed_poured_by = 0;
  };

  // The job `lease` names if the lease is still its current one; else
  // nullptr (*answer = kLost). Counts as the worker's heartbeat; the lease
  // does not expire while the handle lives. Let go of it before taking
  // mutex_ for good (its release takes mutex_).
  std::shared_ptr<ActiveJob> fenced(const Lease& lease, LeaseAnswer* answer);
  LeaseAnswer answerFor(const ActiveJob& job) const;  // with mutex_ held
  void releaseBedLocked(ActiveJob& job);
  void seenLocked(const std::string& worker, std::int64_t job_id);
  // Ends a job whose report storage could not take: failed if it can still
  // be recorded, else the daemon's storage is failed.
  void failOnStorageError(const std::shared_ptr<ActiveJob>& job, const std::exception& e);
  void endJob(const std::shared_ptr<ActiveJob>& job, storage::JobStatus status,
              const std::string& error, const FinishReport* report);
  void requeueLocked(const std::shared_ptr<ActiveJob>& job, const std::string& why);
  void expireLeases();
  void emit(const std::shared_ptr<EventLog>& log, JobEvent event);
  void logLine(const std::string& line);
  void storageFailed(const std::string& why);
  std::shared_ptr<EventLog> logFromStorage(const storage::JobRecord& record);
  std::shared_ptr<EventLog> queuedLogWithStoredSamples(std::int64_t id, int total_samples);
  std::shared_ptr<ActiveJob> enqueueLocked(std::int64_t id, std::shared_ptr<EventLog> log,
                                           std::string bed_key = {});
  core::Status admitForQueue(int jobs, const std::string& client, SubmitRefusal& why);

  storage::JobStore& store_;
  Engine engine_;
  JobManagerOptions options_;

  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::int64_t> queue_;
  std::map<std::int64_t, std::shared_ptr<ActiveJob>> active_;  // queued or running
  // Bed keys a starting job holds: a job with a held key waits in the queue
  // (it would pour the same bed again) while workers take the jobs behind it.
  std::set<std::string> claimed_beds_;
  std::map<std::string, WorkerStatus> workers_seen_;
  std::vector<std::thread> workers_;  // the local workers
  std::thread reaper_;                // expires remote leases
  std::atomic<bool> stopping_{false};
  bool started_ = false;
  bool shut_down_ = false;
  std::mutex log_mutex_;
  mutable std::mutex failure_mutex_;
  std::string storage_failure_;  // guarded by failure_mutex_
};

}  // namespace ustir::server
