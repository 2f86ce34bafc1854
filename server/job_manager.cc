#include "server/job_manager.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "server/translate.h"

namespace ustir::server {

using storage::JobStatus;

std::int64_t nowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

namespace {

std::string fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, value);
  return buf;
}

}  // namespace

// While advance() pours and settles the bed (which can take minutes), reads
// the run's fill progress every kFillPollInterval from a helper thread (the
// core allows fillProgress() to be read concurrently) and emits it.
class JobManager::FillMonitor {
 public:
  static constexpr auto kFillPollInterval = std::chrono::milliseconds(1000);

  FillMonitor(JobManager& jobs, const std::shared_ptr<EventLog>& log, const core::MixingRun& run)
      : thread_([this, &jobs, log, &run] {
          std::unique_lock lock(mutex_);
          double last_t = -1;
          while (!cv_.wait_for(lock, kFillPollInterval, [this] { return stop_; })) {
            const core::FillProgress p = run.fillProgress();
            if (p.sim_time_s == last_t) continue;
            last_t = p.sim_time_s;
            jobs.emit(log, {log->jobId(), 0, FillEvent{p}});
          }
        }) {}
  ~FillMonitor() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  FillMonitor(const FillMonitor&) = delete;
  FillMonitor& operator=(const FillMonitor&) = delete;

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the members it uses
};

class JobManager::BedClaim {
 public:
  BedClaim(JobManager& jobs, std::string key) : jobs_(jobs), key_(std::move(key)) {}
  ~BedClaim() { release(); }
  BedClaim(const BedClaim&) = delete;
  BedClaim& operator=(const BedClaim&) = delete;
  void release() {
    if (key_.empty()) return;
    {
      std::lock_guard lock(jobs_.mutex_);
      jobs_.claimed_beds_.erase(key_);
    }
    jobs_.cv_.notify_all();
    key_.clear();
  }

 private:
  JobManager& jobs_;
  std::string key_;
};

JobManager::JobManager(storage::JobStore& store, Engine engine, JobManagerOptions options)
    : store_(store), engine_(std::move(engine)), options_(std::move(options)) {
  options_.workers = std::max(1, options_.workers);
  options_.threads_per_job = std::max(1, options_.threads_per_job);
}

JobManager::~JobManager() {
  shutdown();
}

std::string JobManager::storageFailure() const {
  std::lock_guard lock(failure_mutex_);
  return storage_failure_;
}

void JobManager::storageFailed(const std::string& why) {
  {
    std::lock_guard lock(failure_mutex_);
    if (!storage_failure_.empty()) return;
    storage_failure_ = why;
  }
  logLine("ustird: storage failed (" + why +
          "); health NOT_SERVING, no new jobs; a job left 'running' in the database is "
          "resumed (and counted) on the next start");
  if (options_.on_storage_failure) options_.on_storage_failure(why);
}

void JobManager::logLine(const std::string& line) {
  if (!options_.log) return;
  std::lock_guard lock(log_mutex_);
  options_.log(line);
}

void JobManager::emit(const std::shared_ptr<EventLog>& log, JobEvent event) {
  event.job_id = log->jobId();
  event.time_ms = nowMs();
  std::ostringstream line;
  line << "job " << event.job_id << ": ";
  if (const auto* st = std::get_if<StateEvent>(&event.body)) {
    line << storage::toString(st->status);
    if (!st->error.empty()) line << " (" << st->error << ")";
  } else if (const auto* s = std::get_if<SampleEvent>(&event.body)) {
    line << "sample " << s->sample.index + 1 << "/" << s->total_samples << " rev "
         << fixed(s->sample.revolution, 2) << " S " << fixed(s->sample.separation_index, 4)
         << " lost " << s->sample.particles_lost << " eta " << fixed(s->eta_s, 0) << "s";
  } else if (const auto* f = std::get_if<FillEvent>(&event.body)) {
    line << "fill " << f->fill.particles_poured << " poured, t " << fixed(f->fill.sim_time_s, 3)
         << " s, KE " << f->fill.kinetic_energy_j << " J";
  }
  logLine(line.str());
  log->append(std::move(event));
}

std::shared_ptr<JobManager::ActiveJob> JobManager::enqueueLocked(std::int64_t id,
                                                                 std::shared_ptr<EventLog> log,
                                                                 std::string bed_key) {
  auto job = std::make_shared<ActiveJob>();
  job->id = id;
  job->log = std::move(log);
  job->bed_key = std::move(bed_key);
  active_[id] = job;
  queue_.push_back(id);
  cv_.notify_one();
  return job;
}

// A watcher of a job queued again (recovered at start, or resumed) sees
// the samples it already took, then the job queued.
std::shared_ptr<EventLog> JobManager::queuedLogWithStoredSamples(std::int64_t id,
                                                                 int total_samples) {
  auto log = std::make_shared<EventLog>(id);
  for (const auto& s : store_.samples(id))
    log->append({id, s.recorded_ms, SampleEvent{toSample(s), total_samples, 0.0}});
  log->append({id, nowMs(), StateEvent{JobStatus::kQueued, {}}});
  return log;
}

void JobManager::start() {
  std::lock_guard lock(mutex_);
  if (started_) return;
  started_ = true;
  for (const storage::JobRecord& record : store_.unfinishedJobs()) {
    if (record.status == JobStatus::kRunning) {
      // Recorded before the job runs again, so that a job which kills the
      // daemon is counted even if it kills this start too.
      const int stops = store_.countUncleanStop(record.id);
      if (stops > options_.max_resumes) {
        const std::string why = "the daemon stopped " + std::to_string(stops) +
                                " times while running this job (killed or crashed, without a "
                                "checkpoint at the stop); not resumed again (ustird "
                                "--max-resumes " +
                                std::to_string(options_.max_resumes) + "); ustir-client resume " +
                                std::to_string(record.id) + " carries it on from its last sample";
        store_.finishJob(record.id, JobStatus::kFailed, nowMs(), why, {}, {});
        logLine("job " + std::to_string(record.id) + ": failed (" + why + ")");
        continue;
      }
      if (stops > 0) {
        logLine("job " + std::to_string(record.id) + ": the daemon stopped while running it (" +
                std::to_string(stops) + " of at most " + std::to_string(options_.max_resumes) +
                " times)");
      }
    }
    enqueueLocked(record.id, queuedLogWithStoredSamples(record.id, record.total_samples),
                  record.bed_key);
    logLine("job " + std::to_string(record.id) + ": recovered (was " +
            storage::toString(record.status) + ", " + std::to_string(record.samples_done) +
            " samples stored)");
  }
  for (int w = 0; w < options_.workers; ++w) workers_.emplace_back([this, w] { workerLoop(w); });
}

// With mutex_ held: may `jobs` more join the queue?
core::Status JobManager::admitForQueue(int jobs, const std::string& client, SubmitRefusal& why) {
  if (stopping_) return core::Error{core::Error::Kind::kCancelled, "ustird is shutting down"};
  const int queued = static_cast<int>(queue_.size());
  if (queued + jobs > options_.max_queued) {
    why = SubmitRefusal::kQueueFull;
    return core::invalidArgument(
        "the queue is full: " + std::to_string(queued) + " jobs wait for a worker" +
        (jobs > 1 ? " and this study has " + std::to_string(jobs) : std::string()) +
        ", the daemon's limit is " + std::to_string(options_.max_queued) +
        " (--max-queued); submit again once some have run");
  }
  if (!client.empty()) {
    int mine = 0;
    for (const std::int64_t id : queue_) {
      const auto it = active_.find(id);
      if (it != active_.end() && !it->second->started && it->second->client == client) ++mine;
    }
    if (mine + jobs > options_.max_queued_per_client) {
      why = SubmitRefusal::kQueueFull;
      return core::invalidArgument(
          "client " + client + " has " + std::to_string(mine) + " jobs waiting for a worker" +
          (jobs > 1 ? " and this study has " + std::to_string(jobs) : std::string()) +
          ", the daemon's limit per client is " + std::to_string(options_.max_queued_per_client) +
          " (--max-queued-per-client); submit again once some have run");
    }
  }
  return core::okStatus();
}

core::Result<std::int64_t> JobManager::submitStudy(const std::string& name,
                                                   const std::vector<StudyPointSpec>& points,
                                                   SubmitRefusal* refusal,
                                                   const std::string& client,
                                                   std::vector<std::int64_t>* job_ids) {
  SubmitRefusal ignored = SubmitRefusal::kNone;
  SubmitRefusal& why = refusal ? *refusal : ignored;
  why = SubmitRefusal::kNone;
  if (points.empty()) return core::invalidArgument("points: a study needs at least one job");
  std::vector<storage::StudyJobRow> rows;
  rows.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const StudyPointSpec& p = points[i];
    const std::string where = "points[" + std::to_string(i) + "]" +
                              (p.point.empty() ? std::string() : " (" + p.point + ")") + ": ";
    if (auto refused = admitJob(p.spec, options_.limits)) {
      if (refused->kind == Refusal::Kind::kResourceExhausted) why = SubmitRefusal::kOverLimit;
      return core::invalidArgument(where + refused->message);
    }
    if (auto status = engine_.validate(p.spec); !status.ok()) {
      core::Error e = status.error();
      e.message = where + e.message;
      return e;
    }
    rows.push_back({p.spec_bytes, p.spec.rpm, p.point, engine_.bed_key(p.spec)});
  }
  if (const std::string failure = storageFailure(); !failure.empty()) {
    why = SubmitRefusal::kStorageFailed;
    return core::Error{core::Error::Kind::kCancelled,
                       "ustird cannot write its database (" + failure + "); not taking jobs"};
  }
  std::lock_guard lock(mutex_);
  if (core::Status s = admitForQueue(static_cast<int>(rows.size()), client, why); !s.ok())
    return s.error();
  std::vector<std::int64_t> ids;
  const std::int64_t study = store_.createStudy(name, nowMs(), rows, &ids);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    auto log = std::make_shared<EventLog>(ids[i]);
    emit(log, {ids[i], 0, StateEvent{JobStatus::kQueued, {}}});
    enqueueLocked(ids[i], std::move(log), rows[i].bed_key)->client = client;
  }
  logLine("study " + std::to_string(study) + ": " + std::to_string(ids.size()) + " jobs queued (" +
          std::to_string(ids.front()) + "-" + std::to_string(ids.back()) + ")");
  if (job_ids) *job_ids = ids;
  return study;
}

core::Result<std::int64_t> JobManager::submit(const core::MixingSpec& spec,
                                              const std::string& spec_bytes, SubmitRefusal* refusal,
                                              const std::string& client) {
  SubmitRefusal ignored = SubmitRefusal::kNone;
  SubmitRefusal& why = refusal ? *refusal : ignored;
  why = SubmitRefusal::kNone;
  if (auto refused = admitJob(spec, options_.limits)) {
    if (refused->kind == Refusal::Kind::kResourceExhausted) why = SubmitRefusal::kOverLimit;
    return core::invalidArgument(refused->message);
  }
  if (auto status = engine_.validate(spec); !status.ok()) return status.error();
  if (const std::string failure = storageFailure(); !failure.empty()) {
    why = SubmitRefusal::kStorageFailed;
    return core::Error{core::Error::Kind::kCancelled,
                       "ustird cannot write its database (" + failure + "); not taking jobs"};
  }
  std::lock_guard lock(mutex_);
  if (core::Status s = admitForQueue(1, client, why); !s.ok()) return s.error();
  const std::int64_t id = store_.createJob(spec_bytes, spec.rpm, nowMs());
  auto log = std::make_shared<EventLog>(id);
  emit(log, {id, 0, StateEvent{JobStatus::kQueued, {}}});  // before a worker can see it
  enqueueLocked(id, std::move(log))->client = client;
  return id;
}

core::Result<storage::ResumeOutcome> JobManager::resume(std::int64_t id,
                                                        const core::MixingSpec& spec,
                                                        const std::string& spec_bytes) {
  if (auto refused = admitJob(spec, options_.limits))
    return core::invalidArgument(refused->message);
  if (auto status = engine_.validate(spec); !status.ok()) return status.error();
  if (const std::string failure = storageFailure(); !failure.empty()) {
    return core::Error{core::Error::Kind::kCancelled,
                       "ustird cannot write its database (" + failure + "); not taking jobs"};
  }
  std::lock_guard lock(mutex_);
  if (stopping_) return core::Error{core::Error::Kind::kCancelled, "ustird is shutting down"};
  const storage::ResumeOutcome outcome = store_.resumeFailed(id, spec_bytes);
  if (outcome != storage::ResumeOutcome::kQueued) return outcome;
  const auto record = store_.job(id);
  enqueueLocked(id, queuedLogWithStoredSamples(id, record ? record->total_samples : 0),
                record ? record->bed_key : std::string());
  logLine("job " + std::to_string(id) + ": resume requested, from its last checkpoint");
  return outcome;
}

CancelOutcome JobManager::cancel(std::int64_t id) {
  std::shared_ptr<ActiveJob> job;
  {
    std::lock_guard lock(mutex_);
    auto it = active_.find(id);
    if (it != active_.end()) {
      job = it->second;
      if (job->started) {
        job->user_cancelled = true;
        job->cancel = true;
        logLine("job " + std::to_string(id) + ": cancel requested");
        return CancelOutcome::kCancelling;
      }
      // Still queued: the worker that pops it will find it gone from active_.
      active_.erase(it);
      queue_.erase(std::remove(queue_.begin(), queue_.end(), id), queue_.end());
    }
  }
  if (job) {
    store_.cancelQueued(id, nowMs());
    emit(job->log, {id, 0, StateEvent{JobStatus::kCancelled, {}}});
    job->log->close(EventLog::End::kFinished);
    return CancelOutcome::kCancelled;
  }
  const auto record = store_.job(id);
  if (!record) return CancelOutcome::kNotFound;
  return CancelOutcome::kAlreadyFinished;
}

std::shared_ptr<EventLog> JobManager::logFromStorage(const storage::JobRecord& record) {
  auto log = std::make_shared<EventLog>(record.id);
  for (const auto& s : store_.samples(record.id)) {
    log->append({record.id, s.recorded_ms, SampleEvent{toSample(s), record.total_samples, 0}});
  }
  log->append({record.id, record.finished_ms, StateEvent{record.status, record.error}});
  log->close(EventLog::End::kFinished);
  return log;
}

std::shared_ptr<EventLog> JobManager::watch(std::int64_t id) {
  {
    std::lock_guard lock(mutex_);
    if (auto it = active_.find(id); it != active_.end()) return it->second->log;
  }
  const auto record = store_.job(id);
  if (!record) return nullptr;
  // Between the lookup and the read the job may just have finished; then
  // storage already has it all.
  {
    std::lock_guard lock(mutex_);
    if (auto it = active_.find(id); it != active_.end()) return it->second->log;
  }
  if (!storage::isTerminal(record->status)) {
    // Unfinished but not ours (a stopping daemon): show what is stored.
    auto log = std::make_shared<EventLog>(id);
    for (const auto& s : store_.samples(id)) {
      log->append({id, s.recorded_ms, SampleEvent{toSample(s), record->total_samples, 0}});
    }
    log->close(EventLog::End::kAborted);
    return log;
  }
  return logFromStorage(*record);
}

void JobManager::shutdown() {
  std::vector<std::thread> workers;
  std::vector<std::shared_ptr<ActiveJob>> jobs;
  {
    std::lock_guard lock(mutex_);
    if (!stopping_.exchange(true)) logLine("ustird: stopping; running jobs will be checkpointed");
    for (auto& [id, job] : active_) {
      job->cancel = true;
      jobs.push_back(job);
    }
    workers.swap(workers_);
    cv_.notify_all();
  }
  for (auto& t : workers) t.join();
  for (auto& job : jobs) job->log->close(EventLog::End::kAborted);
}

void JobManager::workerLoop(int worker) {
  std::unique_ptr<core::Executor> executor;
  if (options_.threads_per_job > 1) {
    executor = std::make_unique<core::ThreadPoolExecutor>(options_.threads_per_job);
  } else {
    executor = std::make_unique<core::SerialExecutor>();
  }
  for (;;) {
    std::shared_ptr<ActiveJob> job;
    {
      std::unique_lock lock(mutex_);
      // The first queued job whose bed no other starting job holds: a job
      // of a study waits while another pours its bed, so that the bed is
      // poured once, and the jobs behind it go first.
      auto next = queue_.end();
      cv_.wait(lock, [&] {
        if (stopping_) return true;
        next = std::find_if(queue_.begin(), queue_.end(), [&](std::int64_t id) {
          const auto it = active_.find(id);
          return it == active_.end() || it->second->bed_key.empty() ||
                 !claimed_beds_.contains(it->second->bed_key);
        });
        return next != queue_.end();
      });
      if (stopping_) return;
      const std::int64_t id = *next;
      queue_.erase(next);
      auto it = active_.find(id);
      if (it == active_.end()) continue;  // cancelled while queued
      job = it->second;
      job->started = true;
      if (!job->bed_key.empty()) claimed_beds_.insert(job->bed_key);
    }
    try {
      runJob(job, *executor);
    } catch (const std::exception& e) {
      // A storage failure mid-run: fail the job rather than the daemon.
      logLine("job " + std::to_string(job->id) + ": worker " + std::to_string(worker) +
              " error: " + e.what());
      try {
        finish(job, JobStatus::kFailed, std::string("internal error: ") + e.what(), nullptr);
      } catch (const std::exception& again) {
        logLine("job " + std::to_string(job->id) + ": cannot record failure: " + again.what());
        {
          std::lock_guard lock(mutex_);
          active_.erase(job->id);
        }
        // Watchers learn that this daemon no longer follows the job.
        job->log->close(EventLog::End::kAborted);
        storageFailed(std::string("job ") + std::to_string(job->id) + ": " + again.what());
      }
    }
  }
}

void JobManager::finish(const std::shared_ptr<ActiveJob>& job, JobStatus status,
                        const std::string& error, const core::MixingRun* run) {
  std::vector<storage::TrajectoryRecord> trajectories;
  std::vector<storage::VelocityFieldRecord> fields;
  if (run) {
    trajectories = toRecords(run->trajectories());
    fields = toRecords(run->velocityFields());
    if (auto history = stepHistoryOf(*run); !history.empty())
      store_.saveStepHistory(job->id, history);
  }
  store_.finishJob(job->id, status, nowMs(), error, trajectories, fields);
  {
    std::lock_guard lock(mutex_);
    active_.erase(job->id);
  }
  emit(job->log, {job->id, 0, StateEvent{status, error}});
  job->log->close(EventLog::End::kFinished);
}

void JobManager::runJob(const std::shared_ptr<ActiveJob>& job, core::Executor& executor) {
  const std::int64_t id = job->id;
  BedClaim claim(*this, job->bed_key);  // taken by workerLoop
  const auto record = store_.job(id);
  if (!record) {
    std::lock_guard lock(mutex_);
    active_.erase(id);
    return;
  }
  auto spec = engine_.decode_spec(record->spec);
  if (!spec.ok()) {
    finish(job, JobStatus::kFailed, "stored spec unreadable: " + spec.error().message, nullptr);
    return;
  }
  // A stored job was admitted by the daemon that queued it, maybe under
  // other limits or none: this one runs only what it would admit.
  if (auto refused = admitJob(*spec, options_.limits)) {
    finish(job, JobStatus::kFailed, "refused by this daemon's limits: " + refused->message,
           nullptr);
    return;
  }
  // 'running' before the engine builds anything: if building the scene
  // kills the daemon, the next start counts the stop against this job.
  store_.markStarted(id, nowMs());

  const auto checkpoint = store_.checkpoint(id);
  const bool resumed = checkpoint.has_value();
  // A job of a study starts from its stored bed when there is one.
  std::optional<storage::BedRecord> bed;
  if (!resumed && !record->bed_key.empty()) bed = store_.bed(record->bed_key);
  auto made = resumed ? engine_.restore(*spec, checkpoint->data)
              : bed   ? engine_.create_from_bed(*spec, bed->data)
                      : engine_.create(*spec);
  if (!made.ok()) {
    finish(job, JobStatus::kFailed,
           (resumed ? "cannot resume from checkpoint: " : "cannot build the scene: ") +
               made.error().message,
           nullptr);
    return;
  }
  std::unique_ptr<core::MixingRun> run = std::move(made).value();
  const int total = run->totalSamples();
  store_.markRunning(id, nowMs(), total, resumed);
  if (resumed) {
    logLine("job " + std::to_string(id) + ": resuming from checkpoint after " +
            std::to_string(run->samples().size()) + " samples");
  }
  if (bed) {
    store_.markBedReused(id);
    logLine(
        "job " + std::to_string(id) + ": starts from the stored bed" +
        (bed->poured_by ? " job " + std::to_string(bed->poured_by) + " poured" : std::string()));
  }
  // Nothing to pour: the jobs waiting for this bed may start.
  if (run->phase() != core::RunPhase::kFilling) claim.release();
  emit(job->log, {id, 0, StateEvent{JobStatus::kRunning, {}}});

  const auto& snapshot_revs = spec->analysis.snapshot_revolutions;
  const auto session_start = std::chrono::steady_clock::now();
  int session_samples = 0;
  while (run->phase() != core::RunPhase::kFinished) {
    const bool filling = run->phase() == core::RunPhase::kFilling;
    std::optional<FillMonitor> monitor;
    if (filling) monitor.emplace(*this, job->log, *run);
    auto sample = run->advance(executor, &job->cancel);
    monitor.reset();
    if (!sample.ok()) {
      const core::Error& e = sample.error();
      bool user_cancelled = false;
      {
        std::lock_guard lock(mutex_);
        user_cancelled = job->user_cancelled;
      }
      switch (e.kind) {
        case core::Error::Kind::kCancelled:
          if (user_cancelled || !stopping_) {
            finish(job, JobStatus::kCancelled, {}, run.get());
          } else {
            // Daemon stopping: keep the job 'running' with a checkpoint of
            // where it is now, so the next start picks it up from here.
            store_.saveCheckpoint(
                {id, static_cast<int>(run->samples().size()), nowMs(), run->checkpoint()},
                /*at_clean_stop=*/true);
            logLine("job " + std::to_string(id) + ": checkpointed after " +
                    std::to_string(run->samples().size()) + " samples; resumes on restart");
            std::lock_guard lock(mutex_);
            active_.erase(id);
          }
          return;
        case core::Error::Kind::kPhysics:
          // A job with a sample kept the checkpoint of the last: say how to go on.
          finish(job, JobStatus::kFailed,
                 run->samples().empty()
                     ? e.message
                     : e.message + " (ustir-client resume " + std::to_string(id) +
                           " --rayleigh-fraction F carries the job on from its last sample at "
                           "another step)",
                 run.get());
          return;
        case core::Error::Kind::kInvalidArgument:
        case core::Error::Kind::kInternal:
          finish(job, JobStatus::kFailed, e.message, run.get());
          return;
      }
    }
    if (filling) {
      emit(job->log, {id, 0, FillEvent{run->fillProgress()}});
      if (!record->bed_key.empty()) {
        if (std::vector<std::uint8_t> settled = run->takeSettledBed(); !settled.empty()) {
          store_.saveBed({record->bed_key, spec->particle_count, id, nowMs(), std::move(settled)});
          logLine("job " + std::to_string(id) + ": bed stored for the jobs of the same scene");
        }
        claim.release();
      }
    }

    const core::Sample& s = sample.value();
    ++session_samples;
    const std::vector<std::uint8_t> bytes = run->checkpoint();
    store_.appendSample(toRecord(id, s, nowMs()), &bytes);
    if (auto history = stepHistoryOf(*run); !history.empty()) store_.saveStepHistory(id, history);
    // The bed along the axis when the shaft starts and at the end: a
    // study's report draws them.
    if (s.index == 0 || s.index + 1 == total) {
      if (auto section = run->crossSection(); section.ok())
        store_.addCrossSection(id, toRecord(s.revolution, *section));
    }
    const double rounded = std::round(s.revolution);
    if (std::abs(s.revolution - rounded) < 1e-6 &&
        std::find(snapshot_revs.begin(), snapshot_revs.end(), static_cast<int>(rounded)) !=
            snapshot_revs.end()) {
      store_.addSnapshot(id, {static_cast<int>(rounded), run->vtkSnapshot()});
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - session_start).count();
    const int left = std::max(0, total - (s.index + 1));
    emit(job->log, {id, 0, SampleEvent{s, total, elapsed / session_samples * left}});
  }
  finish(job, JobStatus::kDone, {}, run.get());
}

}  // namespace ustir::server
