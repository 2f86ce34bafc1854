// Plain record structs: what ustir::storage keeps. No protobuf and no core
// types here; server/translate.cc maps them to and from the API and the core.
// Times are milliseconds since the Unix epoch (0 = not set).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace ustir::storage {

enum class JobStatus { kQueued, kRunning, kDone, kFailed, kCancelled };

// The text stored in jobs.state ("queued", "running", ...).
const char* toString(JobStatus status);
std::optional<JobStatus> parseJobStatus(const std::string& text);
bool isTerminal(JobStatus status);

struct SampleRecord {
  std::int64_t job_id = 0;
  int index = 0;
  double revolution = 0;
  double sim_time_s = 0;
  double separation_index = 0;
  double lacey_index = 0;
  int particles_in_slab = 0;
  int particles_lost = 0;
  double wall_time_s = 0;
  std::int64_t recorded_ms = 0;
  int recoveries = 0;               // health-guard faults recovered from so far
  double max_overlap_fraction = 0;  // deepest overlap since the last sample / minor semi-axis
  int pinches = 0;                  // of the recoveries, pinches let through so far
};

// A stretch of a job stepped finer than its step after a health guard
// tripped (kFiner), or a resume at another step (kResumed: start_s = end_s,
// the time it took effect). Times in s of simulated time since stirring
// began; steps in s.
struct StepRecord {
  enum class Kind { kFiner, kResumed };
  Kind kind = Kind::kFiner;
  double start_s = 0, end_s = 0;
  double time_step_s = 0;      // the step it ran at
  double previous_step_s = 0;  // kResumed: the step before; kFiner: the job's own step
  double fault_time_s = 0;     // kFiner: when the guard tripped
  std::string reason;          // kFiner: the guard's message
};

struct JobRecord {
  std::int64_t id = 0;
  JobStatus status = JobStatus::kQueued;
  std::string spec;  // opaque bytes (the server stores the serialized JobSpec)
  double rpm = 0;    // effective shaft speed, for filtering
  std::int64_t created_ms = 0;
  std::int64_t started_ms = 0;
  std::int64_t finished_ms = 0;
  std::string error;
  int samples_done = 0;
  int total_samples = 0;
  int resume_count = 0;
  std::optional<SampleRecord> last_sample;
  std::int64_t study_id = 0;  // 0 = not in a study
  std::string study_point;    // the study's settings at this job, as text
  std::string bed_key;        // non-empty: starts from the stored bed of this key
  bool bed_reused = false;    // it did start from a bed another job poured
  std::string worker;         // the worker of its latest lease (empty: never leased)
};

struct LeaseHolder {
  std::string worker;
  std::string host;
  int threads = 1;
};

// One lease of a job to a worker.
struct LeaseRecord {
  std::int64_t job_id = 0;
  std::int64_t generation = 0;
  LeaseHolder holder;
  std::int64_t granted_ms = 0;
  std::int64_t ended_ms = 0;  // 0: not ended (running, or the daemon stopped)
  std::string outcome;        // done, failed, cancelled, handed back, expired
};

// A job of a study, as createStudy stores it.
struct StudyJobRow {
  std::string spec;  // opaque, as JobRecord::spec
  double rpm = 0;
  std::string point;
  std::string bed_key;
};

struct StudyRecord {
  std::int64_t id = 0;
  std::string name;
  std::int64_t created_ms = 0;
  std::vector<JobRecord> jobs;  // oldest first
};

// A settled bed kept for reuse (the core's settleBed bytes).
struct BedRecord {
  std::string key;  // the core's bedKey text
  int particles = 0;
  std::int64_t poured_by = 0;  // job id, 0 = unknown
  std::int64_t created_ms = 0;
  std::vector<std::uint8_t> data;
};

struct JobFilter {
  std::optional<JobStatus> status;
  std::optional<double> rpm;
  std::int64_t after_id = 0;  // keyset paging: jobs with id > after_id
  int limit = 50;
};

struct CheckpointRecord {
  std::int64_t job_id = 0;
  int samples_done = 0;  // how many samples the checkpointed run had taken
  std::int64_t created_ms = 0;
  std::vector<std::uint8_t> data;
};

struct FitRecord {
  std::int64_t job_id = 0;
  int sample_count = 0;  // the fit is stale if the run has more samples now
  double s0 = 0, a = 0, b = 0;
  double s0_se = 0, a_se = 0, b_se = 0;
  double r_squared = 0;
  std::int64_t fitted_ms = 0;
};

struct TrajectoryPointRecord {
  double t_s = 0, x_m = 0, y_m = 0, z_m = 0;
};

struct TrajectoryRecord {
  int particle = 0;
  std::vector<TrajectoryPointRecord> points;
};

struct VelocityFieldRecord {
  int revolution = 0;
  double shaft_angle_deg = 0;
  int nx = 0, ny = 0;
  double x_min_m = 0, y_min_m = 0, dx_m = 0, dy_m = 0;
  std::vector<double> vx_m_s, vy_m_s;
  std::vector<int> count;
};

// One grain of a cross-section: its projected ellipse on XY (m, rad) and layer.
struct EllipseRecord {
  double cx_m = 0, cy_m = 0, semi_major_m = 0, semi_minor_m = 0, angle_rad = 0;
  int layer = 0;
};

struct CrossSectionRecord {
  double revolution = 0;
  std::vector<EllipseRecord> ellipses;
};

struct SnapshotRecord {
  int revolution = 0;
  std::string vtk;
};

}  // namespace ustir::storage
