// The worker side of the job queue: a worker leases one job at a time from
// the daemon, runs it and reports every sample, checkpoint and result under
// that lease. One interface, two carriers: ustird's own worker threads call
// JobManager directly (LocalChannel), ustir-worker processes call it over
// gRPC (ustir.v1.WorkerService). Records only: no gRPC and no protobuf here.
//
// Fencing: every lease carries the job's lease generation, raised in the
// store each time the job is leased. A report whose generation is not the
// job's current one (its lease expired and the job went to another worker,
// or the daemon restarted) is answered kLost and stored nowhere, so a job
// never runs twice into the store.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/study/mixing_run.h"
#include "storage/records.h"

namespace ustir::server {

struct WorkerInfo {
  std::string name;  // unique among the daemon's workers ("local-0", "host:pid")
  std::string host;
  int threads = 1;
  bool local = false;  // a thread of ustird itself: its lease never expires
};

struct Lease {
  std::int64_t job_id = 0;
  std::int64_t generation = 0;
  std::string spec;                      // the stored spec bytes (Engine::decode_spec)
  std::vector<std::uint8_t> checkpoint;  // non-empty: resume from it
  std::vector<std::uint8_t> bed;         // non-empty: start stirring from this stored bed
  bool pours_bed = false;                // a study job without a stored bed: report it (bed())
  // How often the worker must heartbeat; a remote lease expires after
  // lease_timeout without one.
  std::chrono::milliseconds heartbeat_interval{1000};
  std::chrono::milliseconds lease_timeout{15000};
};

// The daemon's answer to every report: carry on, stop, or stop and drop.
enum class LeaseAnswer {
  kGo,
  kCancel,    // the user cancelled the job: finish it kCancelled
  kHandBack,  // the daemon is stopping: hand back a checkpoint of where the run is now
  kLost,      // not this worker's lease (any more): drop the run, report nothing further
};

struct SampleReport {
  storage::SampleRecord sample;
  int total_samples = 0;
  double eta_s = 0;                               // wall seconds left, as the worker estimates them
  std::vector<std::uint8_t> checkpoint;           // the run right after this sample
  std::vector<storage::StepRecord> step_history;  // the whole history, replacing the stored one
  std::optional<storage::CrossSectionRecord> cross_section;
  std::optional<storage::SnapshotRecord> snapshot;
};

struct FinishReport {
  storage::JobStatus status = storage::JobStatus::kDone;  // done, failed or cancelled
  std::string error;
  std::vector<storage::TrajectoryRecord> trajectories;
  std::vector<storage::VelocityFieldRecord> velocity_fields;
  std::vector<storage::StepRecord> step_history;  // empty: keep the stored one
};

// One worker's view of the daemon. Every call but lease() answers for a
// lease the worker holds.
class JobChannel {
 public:
  virtual ~JobChannel() = default;
  // The next job this worker may run, or nullopt if none within `wait`
  // (a remote channel answers at once; the caller polls).
  virtual std::optional<Lease> lease(const WorkerInfo& worker, std::chrono::milliseconds wait) = 0;
  virtual LeaseAnswer heartbeat(const Lease& lease) = 0;
  // The run is built: it takes total_samples samples; resumed from the
  // lease's checkpoint; filling: it pours its bed first.
  virtual LeaseAnswer running(const Lease& lease, int total_samples, bool resumed,
                              bool filling) = 0;
  virtual LeaseAnswer fill(const Lease& lease, const core::FillProgress& progress) = 0;
  // The bed a study job poured, after its fill (empty: nothing to keep);
  // the jobs waiting for it may start.
  virtual LeaseAnswer bed(const Lease& lease, std::vector<std::uint8_t> data, int particles) = 0;
  virtual LeaseAnswer sample(const Lease& lease, SampleReport report) = 0;
  virtual LeaseAnswer finish(const Lease& lease, FinishReport report) = 0;
  // The run stopped mid-sample (the daemon or the worker is stopping):
  // keep this checkpoint and queue the job again. The lease ends.
  virtual LeaseAnswer handBack(const Lease& lease, int samples_done,
                               std::vector<std::uint8_t> checkpoint) = 0;
};

// A worker as the daemon sees it (ustir-client workers).
struct WorkerStatus {
  WorkerInfo info;
  std::int64_t job_id = 0;  // 0: idle
  std::int64_t first_seen_ms = 0;
  std::int64_t last_heartbeat_ms = 0;
  int jobs_taken = 0;
};

}  // namespace ustir::server
