#include "server/job_runner.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include "core/study/fill.h"
#include "server/translate.h"

namespace ustir::server {

using storage::JobStatus;

const char* toString(RunOutcome outcome) {
  switch (outcome) {
    case RunOutcome::kFinished:
      return "finished";
    case RunOutcome::kHandedBack:
      return "handed back";
    case RunOutcome::kLost:
      return "lost";
  }
  return "?";
}

namespace {

// Calls `tick` every `interval` from its own thread until destroyed.
class Ticker {
 public:
  Ticker(std::chrono::milliseconds interval, std::function<void()> tick)
      : thread_([this, interval, tick = std::move(tick)] {
          std::unique_lock lock(mutex_);
          while (!cv_.wait_for(lock, interval, [this] { return stop_; })) {
            lock.unlock();
            tick();
            lock.lock();
          }
        }) {}
  ~Ticker() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  Ticker(const Ticker&) = delete;
  Ticker& operator=(const Ticker&) = delete;

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the members it uses
};

// What stops a run, set by the heartbeat or by a report's answer: the
// first answer other than kGo wins. The run's cancel flag follows it.
class StopReason {
 public:
  explicit StopReason(const std::atomic<bool>* worker_stop) : worker_stop_(worker_stop) {}
  void set(LeaseAnswer answer) {
    if (answer == LeaseAnswer::kGo) return;
    LeaseAnswer expected = LeaseAnswer::kGo;
    answer_.compare_exchange_strong(expected, answer);
    cancel_ = true;
  }
  // The worker's own stop counts as the daemon asking for a hand-back.
  LeaseAnswer get() {
    if (worker_stop_ && worker_stop_->load()) set(LeaseAnswer::kHandBack);
    return answer_.load();
  }
  const std::atomic<bool>* cancelFlag() {
    get();
    return &cancel_;
  }

 private:
  const std::atomic<bool>* worker_stop_;
  std::atomic<LeaseAnswer> answer_{LeaseAnswer::kGo};
  std::atomic<bool> cancel_{false};
};

RunOutcome runUnguarded(JobChannel& channel, const Lease& lease, const Engine& engine,
                        core::Executor& executor, const std::atomic<bool>* stop,
                        const std::function<void(const std::string&)>& log) {
  const std::string job = "job " + std::to_string(lease.job_id);
  const auto say = [&](const std::string& line) {
    if (log) log(job + ": " + line);
  };
  const auto finish = [&](JobStatus status, std::string error, const core::MixingRun* run) {
    FinishReport report;
    report.status = status;
    report.error = std::move(error);
    if (run) {
      report.trajectories = toRecords(run->trajectories());
      report.velocity_fields = toRecords(run->velocityFields());
      report.step_history = stepHistoryOf(*run);
    }
    return channel.finish(lease, std::move(report)) == LeaseAnswer::kLost ? RunOutcome::kLost
                                                                          : RunOutcome::kFinished;
  };

  // Heartbeats from the lease on: building a big run from its checkpoint
  // may take a while, and the lease must not expire meanwhile. The tick
  // also notices the worker's own stop (a SIGTERM) while advance() runs.
  StopReason reason(stop);
  Ticker heartbeat(lease.heartbeat_interval, [&] {
    reason.set(channel.heartbeat(lease));
    reason.get();  // the worker's stop, if it came
  });

  auto spec = engine.decode_spec(lease.spec);
  if (!spec.ok())
    return finish(JobStatus::kFailed, "stored spec unreadable: " + spec.error().message, nullptr);
  const bool resumed = !lease.checkpoint.empty();
  const bool from_bed = !resumed && !lease.bed.empty();
  auto made = resumed    ? engine.restore(*spec, lease.checkpoint)
              : from_bed ? engine.create_from_bed(*spec, lease.bed)
                         : engine.create(*spec);
  if (!made.ok()) {
    return finish(JobStatus::kFailed,
                  (resumed ? "cannot resume from checkpoint: " : "cannot build the scene: ") +
                      made.error().message,
                  nullptr);
  }
  std::unique_ptr<core::MixingRun> run = std::move(made).value();
  const int total = run->totalSamples();

  reason.set(channel.running(lease, total, resumed, run->phase() == core::RunPhase::kFilling));
  if (reason.get() == LeaseAnswer::kLost) return RunOutcome::kLost;

  const auto& snapshot_revs = spec->analysis.snapshot_revolutions;
  const auto session_start = std::chrono::steady_clock::now();
  int session_samples = 0;
  while (run->phase() != core::RunPhase::kFinished) {
    const bool filling = run->phase() == core::RunPhase::kFilling;
    std::optional<Ticker> fill_progress;
    // The core allows fillProgress() to be read while advance() pours.
    if (filling) {
      fill_progress.emplace(std::chrono::milliseconds(1000), [&, last_t = -1.0]() mutable {
        const core::FillProgress p = run->fillProgress();
        if (p.sim_time_s == last_t) return;
        last_t = p.sim_time_s;
        reason.set(channel.fill(lease, p));
        reason.get();
      });
    }
    auto sample = run->advance(executor, reason.cancelFlag());
    fill_progress.reset();
    if (!sample.ok()) {
      const core::Error& e = sample.error();
      switch (e.kind) {
        case core::Error::Kind::kCancelled:
          switch (reason.get()) {
            case LeaseAnswer::kHandBack: {
              const int done = static_cast<int>(run->samples().size());
              const LeaseAnswer a = channel.handBack(lease, done, run->checkpoint());
              say("handed back after " + std::to_string(done) + " samples");
              return a == LeaseAnswer::kLost ? RunOutcome::kLost : RunOutcome::kHandedBack;
            }
            case LeaseAnswer::kLost:
              say("lease lost; the run is dropped (the daemon queues the job again)");
              return RunOutcome::kLost;
            case LeaseAnswer::kCancel:
            case LeaseAnswer::kGo:
              return finish(JobStatus::kCancelled, {}, run.get());
          }
          return RunOutcome::kLost;
        case core::Error::Kind::kPhysics:
          // A job with a sample kept the checkpoint of the last: say how to go on.
          return finish(JobStatus::kFailed,
                        run->samples().empty()
                            ? e.message
                            : e.message + " (ustir-client resume " + std::to_string(lease.job_id) +
                                  " --rayleigh-fraction F carries the job on from its last "
                                  "sample at another step)",
                        run.get());
        case core::Error::Kind::kInvalidArgument:
        case core::Error::Kind::kInternal:
          return finish(JobStatus::kFailed, e.message, run.get());
      }
    }
    if (filling) {
      reason.set(channel.fill(lease, run->fillProgress()));
      if (lease.pours_bed)
        reason.set(channel.bed(lease, run->takeSettledBed(), spec->particle_count));
    }

    const core::Sample& s = sample.value();
    ++session_samples;
    SampleReport report;
    report.sample = toRecord(lease.job_id, s, 0);
    report.total_samples = total;
    report.checkpoint = run->checkpoint();
    report.step_history = stepHistoryOf(*run);
    // The bed along the axis when the shaft starts and at the end: a
    // study's report draws them.
    if (s.index == 0 || s.index + 1 == total) {
      if (auto section = run->crossSection(); section.ok())
        report.cross_section = toRecord(s.revolution, *section);
    }
    const double rounded = std::round(s.revolution);
    if (std::abs(s.revolution - rounded) < 1e-6 &&
        std::find(snapshot_revs.begin(), snapshot_revs.end(), static_cast<int>(rounded)) !=
            snapshot_revs.end()) {
      report.snapshot = storage::SnapshotRecord{static_cast<int>(rounded), run->vtkSnapshot()};
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - session_start).count();
    report.eta_s = elapsed / session_samples * std::max(0, total - (s.index + 1));
    reason.set(channel.sample(lease, std::move(report)));
    if (reason.get() == LeaseAnswer::kLost) {
      say("lease lost; the run is dropped (the daemon queues the job again)");
      return RunOutcome::kLost;
    }
  }
  return finish(JobStatus::kDone, {}, run.get());
}

}  // namespace

RunOutcome runLease(JobChannel& channel, const Lease& lease, const Engine& engine,
                    core::Executor& executor, const std::atomic<bool>* stop,
                    const std::function<void(const std::string&)>& log) {
  try {
    return runUnguarded(channel, lease, engine, executor, stop, log);
  } catch (const std::exception& e) {
    // Out of memory building the scene, say: fail the job, not the worker.
    FinishReport report;
    report.status = JobStatus::kFailed;
    report.error = std::string("internal error: ") + e.what();
    if (log) log("job " + std::to_string(lease.job_id) + ": " + report.error);
    return channel.finish(lease, std::move(report)) == LeaseAnswer::kLost ? RunOutcome::kLost
                                                                          : RunOutcome::kFinished;
  }
}

int runWorker(JobChannel& channel, const Engine& engine, core::Executor& executor,
              const std::atomic<bool>& stop, const WorkerLoopOptions& options) {
  int ran = 0;
  auto idle_since = std::chrono::steady_clock::now();
  while (!stop.load()) {
    if (options.max_jobs > 0 && ran >= options.max_jobs) break;
    std::optional<Lease> lease = channel.lease(options.info, options.poll);
    if (!lease) {
      if (options.idle_exit.count() > 0 &&
          std::chrono::steady_clock::now() - idle_since >= options.idle_exit) {
        if (options.log) options.log(options.info.name + ": idle, leaving");
        break;
      }
      continue;
    }
    const RunOutcome outcome = runLease(channel, *lease, engine, executor, &stop, options.log);
    if (options.log) {
      options.log(options.info.name + ": job " + std::to_string(lease->job_id) + " " +
                  toString(outcome));
    }
    ++ran;
    idle_since = std::chrono::steady_clock::now();
  }
  return ran;
}

Engine realEngine() {
  Engine engine;
  engine.create = [](const core::MixingSpec& spec) { return core::MixingRun::create(spec); };
  engine.restore = [](const core::MixingSpec& spec, const std::vector<std::uint8_t>& ck) {
    return core::MixingRun::restore(spec, ck);
  };
  engine.validate = [](const core::MixingSpec& spec) { return core::validate(spec); };
  engine.decode_spec = decodeSpec;
  engine.create_from_bed = [](const core::MixingSpec& spec, const std::vector<std::uint8_t>& bed) {
    return core::createMixingRunFromBed(spec, bed);
  };
  engine.bed_key = [](const core::MixingSpec& spec) { return core::bedKey(spec); };
  return engine;
}

}  // namespace ustir::server
