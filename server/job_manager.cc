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

JobManager::JobManager(storage::JobStore& store, Engine engine, JobManagerOptions options)
    : store_(store), engine_(std::move(engine)), options_(std::move(options)) {
  options_.workers = std::max(0, options_.workers);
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
  cv_.notify_all();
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
  // The jobs that were running go first, in the order they were queued:
  // a restart does not put a job halfway through behind the queue.
  std::vector<storage::JobRecord> unfinished = store_.unfinishedJobs();
  std::stable_partition(unfinished.begin(), unfinished.end(), [](const storage::JobRecord& r) {
    return r.status == JobStatus::kRunning;
  });
  for (const storage::JobRecord& record : unfinished) {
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
                  record.bed_key)
        ->resumes = record.samples_done > 0;
    logLine("job " + std::to_string(record.id) + ": recovered (was " +
            storage::toString(record.status) + ", " + std::to_string(record.samples_done) +
            " samples stored)");
  }
  for (int w = 0; w < options_.workers; ++w) {
    workers_.emplace_back([this, w] {
      std::unique_ptr<core::Executor> executor;
      if (options_.threads_per_job > 1) {
        executor = std::make_unique<core::ThreadPoolExecutor>(options_.threads_per_job);
      } else {
        executor = std::make_unique<core::SerialExecutor>();
      }
      WorkerLoopOptions loop;
      loop.info = {"local-" + std::to_string(w), "ustird", options_.threads_per_job, true};
      loop.poll = std::chrono::milliseconds(1000);
      loop.log = [this](const std::string& line) {
        // The runner's own lines (hand-backs); the manager logs the rest.
        if (line.find("handed back") != std::string::npos) logLine(line);
      };
      runWorker(*this, engine_, *executor, stopping_, loop);
    });
  }
  reaper_ = std::thread([this] {
    const auto tick = std::max(std::chrono::milliseconds(50), options_.lease_timeout / 4);
    std::unique_lock reaper_lock(mutex_);
    while (!stopping_) {
      cv_.wait_for(reaper_lock, tick);
      if (stopping_) break;
      reaper_lock.unlock();
      expireLeases();
      reaper_lock.lock();
    }
  });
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
                record ? record->bed_key : std::string())
      ->resumes = record && record->samples_done > 0;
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
  {
    std::lock_guard lock(mutex_);
    if (shut_down_) return;
    shut_down_ = true;
    if (!stopping_.exchange(true)) logLine("ustird: stopping; running jobs will be checkpointed");
    workers.swap(workers_);
    cv_.notify_all();
  }
  // Local workers hear kHandBack at their next heartbeat and hand back a
  // checkpoint of where they are.
  for (auto& t : workers) t.join();
  if (reaper_.joinable()) reaper_.join();
  // Remote workers hear it too; give them a moment to hand back theirs.
  std::vector<std::shared_ptr<ActiveJob>> jobs;
  {
    std::unique_lock lock(mutex_);
    const auto remote_left = [this] {
      return std::any_of(active_.begin(), active_.end(),
                         [](const auto& entry) { return entry.second->started; });
    };
    cv_.wait_for(lock, options_.hand_back_wait, [&] { return !remote_left(); });
    for (auto& [id, job] : active_) jobs.push_back(job);
  }
  for (auto& job : jobs) job->log->close(EventLog::End::kAborted);
}

// --- leases ---

LeaseAnswer JobManager::answerFor(const ActiveJob& job) const {
  if (job.user_cancelled) return LeaseAnswer::kCancel;
  if (stopping_) return LeaseAnswer::kHandBack;
  return LeaseAnswer::kGo;
}

void JobManager::seenLocked(const std::string& worker, std::int64_t job_id) {
  auto it = workers_seen_.find(worker);
  if (it == workers_seen_.end()) return;
  it->second.last_heartbeat_ms = nowMs();
  it->second.job_id = job_id;
}

std::shared_ptr<JobManager::ActiveJob> JobManager::fenced(const Lease& lease, LeaseAnswer* answer) {
  std::lock_guard lock(mutex_);
  const auto it = active_.find(lease.job_id);
  if (it == active_.end() || !it->second->started || it->second->generation != lease.generation) {
    *answer = LeaseAnswer::kLost;
    return nullptr;
  }
  std::shared_ptr<ActiveJob> job = it->second;
  job->last_heard_ms = nowMs();
  ++job->reports_in_flight;
  seenLocked(job->worker, lease.job_id);
  *answer = answerFor(*job);
  // The handle counts the report as in flight until its caller lets go:
  // the reaper does not expire a lease while its report is being stored,
  // so that a stale report can never land after the next lease's.
  return std::shared_ptr<ActiveJob>(job.get(), [this, job](ActiveJob*) {
    std::lock_guard release(mutex_);
    --job->reports_in_flight;
  });
}

void JobManager::releaseBedLocked(ActiveJob& job) {
  if (!job.holds_bed) return;
  claimed_beds_.erase(job.bed_key);
  job.holds_bed = false;
  cv_.notify_all();
}

std::optional<Lease> JobManager::lease(const WorkerInfo& worker, std::chrono::milliseconds wait) {
  const auto deadline = std::chrono::steady_clock::now() + wait;
  for (;;) {
    std::shared_ptr<ActiveJob> job;
    {
      std::unique_lock lock(mutex_);
      WorkerStatus& seen = workers_seen_[worker.name];
      if (seen.first_seen_ms == 0) seen.first_seen_ms = nowMs();
      seen.info = worker;
      seen.last_heartbeat_ms = nowMs();
      seen.job_id = 0;
      // The first queued job whose bed no other starting job holds: a job
      // of a study waits while another pours its bed, so that the bed is
      // poured once, and the jobs behind it go first.
      auto next = queue_.end();
      const auto ready = [&] {
        if (stopping_) return true;
        next = std::find_if(queue_.begin(), queue_.end(), [&](std::int64_t id) {
          const auto it = active_.find(id);
          return it == active_.end() || it->second->bed_key.empty() || it->second->resumes ||
                 !claimed_beds_.contains(it->second->bed_key);
        });
        return next != queue_.end();
      };
      if (!cv_.wait_until(lock, deadline, ready) || stopping_) return std::nullopt;
      const std::int64_t id = *next;
      queue_.erase(next);
      auto it = active_.find(id);
      if (it == active_.end()) continue;  // cancelled while queued
      if (it->second->started) continue;  // queued twice (a retried hand-back): it runs already
      job = it->second;
      job->started = true;
      if (!job->bed_key.empty() && !job->resumes) {
        claimed_beds_.insert(job->bed_key);
        job->holds_bed = true;
      }
    }
    try {
      const auto record = store_.job(job->id);
      if (!record) {
        std::lock_guard lock(mutex_);
        releaseBedLocked(*job);
        active_.erase(job->id);
        continue;
      }
      auto spec = engine_.decode_spec(record->spec);
      if (!spec.ok()) {
        endJob(job, JobStatus::kFailed, "stored spec unreadable: " + spec.error().message, nullptr);
        continue;
      }
      // A stored job was admitted by the daemon that queued it, maybe under
      // other limits or none: this one runs only what it would admit.
      if (auto refused = admitJob(*spec, options_.limits)) {
        endJob(job, JobStatus::kFailed, "refused by this daemon's limits: " + refused->message,
               nullptr);
        continue;
      }
      // 'running' before the worker builds anything: if building the scene
      // kills the daemon, the next start counts the stop against this job.
      // A remote worker's crash is not the daemon's: its lease is not
      // counted as an unclean stop.
      Lease lease;
      lease.job_id = job->id;
      lease.generation = store_.grantLease(job->id, {worker.name, worker.host, worker.threads},
                                           !worker.local, nowMs());
      lease.spec = record->spec;
      if (auto checkpoint = store_.checkpoint(job->id))
        lease.checkpoint = std::move(checkpoint->data);
      std::int64_t poured_by = 0;
      if (!record->bed_key.empty()) {
        auto bed = store_.bed(record->bed_key);
        if (!bed) {
          // It pours the bed, maybe resuming its pour from a checkpoint.
          lease.pours_bed = true;
        } else if (lease.checkpoint.empty()) {
          lease.bed = std::move(bed->data);
          poured_by = bed->poured_by;
        }
      }
      lease.heartbeat_interval =
          worker.local ? options_.local_heartbeat_interval : options_.heartbeat_interval;
      lease.lease_timeout = options_.lease_timeout;
      std::lock_guard lock(mutex_);
      job->generation = lease.generation;
      job->from_bed = !lease.bed.empty();
      job->bed_poured_by = poured_by;
      job->ending = false;
      job->worker = worker.name;
      job->local = worker.local;
      job->last_heard_ms = nowMs();
      WorkerStatus& seen = workers_seen_[worker.name];
      seen.job_id = job->id;
      ++seen.jobs_taken;
      if (!worker.local) {
        logLine("job " + std::to_string(job->id) + ": leased to worker " + worker.name + " (" +
                worker.host + ", " + std::to_string(worker.threads) + " threads), lease " +
                std::to_string(lease.generation));
      }
      return lease;
    } catch (const std::exception& e) {
      failOnStorageError(job, e);
      return std::nullopt;
    }
  }
}

LeaseAnswer JobManager::heartbeat(const Lease& lease) {
  LeaseAnswer answer;
  fenced(lease, &answer);
  return answer;
}

LeaseAnswer JobManager::running(const Lease& lease, int total_samples, bool resumed, bool filling) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (!job) return answer;
  const std::int64_t id = lease.job_id;
  try {
    store_.markRunning(id, nowMs(), total_samples, resumed);
    if (resumed) {
      logLine("job " + std::to_string(id) + ": resuming from checkpoint after " +
              std::to_string(store_.samples(id).size()) + " samples");
    }
    bool from_bed = false;
    std::int64_t poured_by = 0;
    {
      std::lock_guard lock(mutex_);
      from_bed = job->from_bed;
      poured_by = job->bed_poured_by;
    }
    if (from_bed) {
      store_.markBedReused(id);
      logLine("job " + std::to_string(id) + ": starts from the stored bed" +
              (poured_by ? " job " + std::to_string(poured_by) + " poured" : std::string()));
    }
  } catch (const std::exception& e) {
    failOnStorageError(job, e);
    return LeaseAnswer::kLost;
  }
  if (!filling) {
    // Nothing to pour: the jobs waiting for this bed may start.
    std::lock_guard lock(mutex_);
    releaseBedLocked(*job);
  }
  emit(job->log, {id, 0, StateEvent{JobStatus::kRunning, {}}});
  return answer;
}

LeaseAnswer JobManager::fill(const Lease& lease, const core::FillProgress& progress) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (job) emit(job->log, {lease.job_id, 0, FillEvent{progress}});
  return answer;
}

LeaseAnswer JobManager::bed(const Lease& lease, std::vector<std::uint8_t> data, int particles) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (!job) return answer;
  try {
    if (!data.empty() && !job->bed_key.empty()) {
      store_.saveBed({job->bed_key, particles, lease.job_id, nowMs(), std::move(data)});
      logLine("job " + std::to_string(lease.job_id) +
              ": bed stored for the jobs of the same scene");
    }
  } catch (const std::exception& e) {
    failOnStorageError(job, e);
    return LeaseAnswer::kLost;
  }
  std::lock_guard lock(mutex_);
  releaseBedLocked(*job);
  return answer;
}

LeaseAnswer JobManager::sample(const Lease& lease, SampleReport report) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (!job) return answer;
  const std::int64_t id = lease.job_id;
  report.sample.job_id = id;
  report.sample.recorded_ms = nowMs();
  try {
    store_.appendSample(report.sample, &report.checkpoint);
    if (!report.step_history.empty()) store_.saveStepHistory(id, report.step_history);
    if (report.cross_section) store_.addCrossSection(id, *report.cross_section);
    if (report.snapshot) store_.addSnapshot(id, *report.snapshot);
  } catch (const std::exception& e) {
    failOnStorageError(job, e);
    return LeaseAnswer::kLost;
  }
  emit(job->log, {id, 0, SampleEvent{toSample(report.sample), report.total_samples, report.eta_s}});
  return answer;
}

LeaseAnswer JobManager::finish(const Lease& lease, FinishReport report) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (!job) return answer;
  {
    // A retried Finish (or HandBack) of the same lease while the first is
    // being stored ends the job once.
    std::lock_guard lock(mutex_);
    if (job->ending) return LeaseAnswer::kGo;
    job->ending = true;
  }
  try {
    endJob(job, report.status, report.error, &report);
  } catch (const std::exception& e) {
    failOnStorageError(job, e);
  }
  return LeaseAnswer::kGo;
}

LeaseAnswer JobManager::handBack(const Lease& lease, int samples_done,
                                 std::vector<std::uint8_t> checkpoint) {
  LeaseAnswer answer;
  auto job = fenced(lease, &answer);
  if (!job) return answer;
  {
    std::lock_guard lock(mutex_);
    if (job->ending) return LeaseAnswer::kGo;
    job->ending = true;
  }
  const std::int64_t id = lease.job_id;
  try {
    // A stopping daemon keeps the job 'running' with a checkpoint of where
    // it is now, so that the next start picks it up from here.
    store_.saveCheckpoint({id, samples_done, nowMs(), std::move(checkpoint)},
                          /*at_clean_stop=*/true);
    store_.endLease(id, lease.generation, "handed back", nowMs());
  } catch (const std::exception& e) {
    failOnStorageError(job, e);
    return LeaseAnswer::kLost;
  }
  std::lock_guard lock(mutex_);
  releaseBedLocked(*job);
  if (stopping_) {
    logLine("job " + std::to_string(id) + ": checkpointed after " + std::to_string(samples_done) +
            " samples; resumes on restart");
    active_.erase(id);
    job->log->close(EventLog::End::kAborted);
    cv_.notify_all();
  } else {
    requeueLocked(job, "worker " + job->worker + " handed it back after " +
                           std::to_string(samples_done) + " samples");
  }
  return LeaseAnswer::kGo;
}

// With mutex_ held: the job leaves its worker and waits at the head of the
// queue, to resume from its stored checkpoint on whichever worker is next.
void JobManager::requeueLocked(const std::shared_ptr<ActiveJob>& job, const std::string& why) {
  releaseBedLocked(*job);
  job->started = false;
  job->ending = false;
  job->generation = 0;  // reports under the old lease are fenced off from now on
  if (auto it = workers_seen_.find(job->worker);
      it != workers_seen_.end() && it->second.job_id == job->id)
    it->second.job_id = 0;
  job->worker.clear();
  // The store's state follows the queue's, best effort: a job left
  // 'running' in the database is queued again at the next start anyway.
  const auto stored = [&](const char* what, const std::function<void()>& write) {
    try {
      write();
    } catch (const std::exception& e) {
      logLine("job " + std::to_string(job->id) + ": cannot record " + what + ": " + e.what());
    }
  };
  if (job->user_cancelled) {
    // The cancel asked for while it ran never reached its worker: the job
    // ends here, cancelled, as it would have at its worker's next sample.
    active_.erase(job->id);
    stored("the cancel", [&] {
      store_.requeue(job->id);
      store_.cancelQueued(job->id, nowMs());
    });
    logLine("job " + std::to_string(job->id) + ": cancelled (" + why + " with the cancel pending)");
    emit(job->log, {job->id, 0, StateEvent{JobStatus::kCancelled, {}}});
    job->log->close(EventLog::End::kFinished);
    cv_.notify_all();
    return;
  }
  try {
    const auto record = store_.job(job->id);
    job->resumes = record && record->samples_done > 0;
  } catch (const std::exception&) {
    job->resumes = false;  // unknown: it waits for its bed as a fresh job does
  }
  queue_.push_front(job->id);
  stored("the requeue", [&] { store_.requeue(job->id); });
  logLine("job " + std::to_string(job->id) + ": back in the queue (" + why +
          "); resumes from its last checkpoint");
  emit(job->log, {job->id, 0, StateEvent{JobStatus::kQueued, {}}});
  cv_.notify_all();
}

void JobManager::expireLeases() {
  std::vector<std::pair<std::shared_ptr<ActiveJob>, std::string>> failing;
  {
    std::lock_guard lock(mutex_);
    const std::int64_t now = nowMs();
    const std::int64_t timeout = options_.lease_timeout.count();
    std::vector<std::shared_ptr<ActiveJob>> expired;  // requeueLocked may erase from active_
    for (auto& [id, job] : active_) {
      if (!job->started || job->local || job->generation == 0 || job->reports_in_flight > 0 ||
          job->ending)
        continue;
      if (now - job->last_heard_ms > timeout) expired.push_back(job);
    }
    for (const auto& job : expired) {
      const std::string why = "the lease of worker " + job->worker + " expired, no word for " +
                              std::to_string((now - job->last_heard_ms) / 1000) + " s";
      int lost = 0;
      try {
        store_.endLease(job->id, job->generation, "expired", now);
        lost = store_.expiredLeases(job->id);
      } catch (const std::exception& e) {
        logLine("job " + std::to_string(job->id) +
                ": cannot record its expired lease: " + e.what());
      }
      // A job that takes its workers down (out of memory, say) must not
      // take down every worker in turn.
      if (lost > options_.max_resumes) {
        job->generation = 0;  // fenced off; endJob below ends it
        job->ending = true;
        failing.emplace_back(
            job, why + "; its workers were lost " + std::to_string(lost) +
                     " times (ustird --max-resumes " + std::to_string(options_.max_resumes) +
                     "), not queued again; ustir-client resume " + std::to_string(job->id) +
                     " carries it on from its last sample");
        continue;
      }
      requeueLocked(job, why);
    }
  }
  for (const auto& [job, why] : failing) {
    logLine("job " + std::to_string(job->id) + ": failed (" + why + ")");
    try {
      endJob(job, JobStatus::kFailed, why, nullptr);
    } catch (const std::exception& e) {
      failOnStorageError(job, e);
    }
  }
}

std::vector<WorkerStatus> JobManager::workers() {
  std::lock_guard lock(mutex_);
  const std::int64_t hour_ago = nowMs() - 3'600'000;
  std::vector<WorkerStatus> out;
  for (auto it = workers_seen_.begin(); it != workers_seen_.end();) {
    if (!it->second.info.local && it->second.last_heartbeat_ms < hour_ago) {
      it = workers_seen_.erase(it);
      continue;
    }
    out.push_back(it->second);
    ++it;
  }
  std::stable_partition(out.begin(), out.end(), [](const WorkerStatus& w) { return w.info.local; });
  return out;
}

void JobManager::failOnStorageError(const std::shared_ptr<ActiveJob>& job,
                                    const std::exception& e) {
  // A storage failure mid-run: fail the job rather than the daemon.
  logLine("job " + std::to_string(job->id) + ": error: " + e.what());
  try {
    endJob(job, JobStatus::kFailed, std::string("internal error: ") + e.what(), nullptr);
  } catch (const std::exception& again) {
    logLine("job " + std::to_string(job->id) + ": cannot record failure: " + again.what());
    {
      std::lock_guard lock(mutex_);
      releaseBedLocked(*job);
      active_.erase(job->id);
      cv_.notify_all();
    }
    // Watchers learn that this daemon no longer follows the job.
    job->log->close(EventLog::End::kAborted);
    storageFailed(std::string("job ") + std::to_string(job->id) + ": " + again.what());
  }
}

void JobManager::endJob(const std::shared_ptr<ActiveJob>& job, JobStatus status,
                        const std::string& error, const FinishReport* report) {
  std::int64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    generation = job->generation;
  }
  if (report && !report->step_history.empty())
    store_.saveStepHistory(job->id, report->step_history);
  store_.finishJob(job->id, status, nowMs(), error,
                   report ? report->trajectories : std::vector<storage::TrajectoryRecord>{},
                   report ? report->velocity_fields : std::vector<storage::VelocityFieldRecord>{});
  if (generation) {
    // The job's end is stored; the lease's record of it is not worth failing it for.
    try {
      store_.endLease(job->id, generation, storage::toString(status), nowMs());
    } catch (const std::exception& e) {
      logLine("job " + std::to_string(job->id) + ": cannot record its lease's end: " + e.what());
    }
  }
  {
    std::lock_guard lock(mutex_);
    releaseBedLocked(*job);
    if (auto it = workers_seen_.find(job->worker);
        it != workers_seen_.end() && it->second.job_id == job->id)
      it->second.job_id = 0;
    active_.erase(job->id);
    cv_.notify_all();
  }
  emit(job->log, {job->id, 0, StateEvent{status, error}});
  job->log->close(EventLog::End::kFinished);
}

}  // namespace ustir::server
