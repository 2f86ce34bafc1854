// EventLog: the append-only, in-memory history of one job's events, read by
// any number of watchers, each at its own pace with its own cursor. The job
// appends and never waits for a reader, so a slow or vanished watcher cannot
// slow the run; memory is bounded by the job itself (a few events per
// sample). Knows neither gRPC nor protobuf.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <variant>
#include <vector>

#include "core/study/mixing_run.h"
#include "storage/records.h"

namespace ustir::server {

struct StateEvent {
  storage::JobStatus status = storage::JobStatus::kQueued;
  std::string error;  // set for kFailed
};

struct SampleEvent {
  core::Sample sample;
  int total_samples = 0;
  double eta_s = 0;  // estimated wall seconds left
};

struct FillEvent {
  core::FillProgress fill;
};

struct JobEvent {
  std::int64_t job_id = 0;
  std::int64_t time_ms = 0;
  std::variant<StateEvent, SampleEvent, FillEvent> body;
};

// Told once that the log it waited on has moved (a new event or the end).
// Must not block: a watcher re-polls from its own thread of control.
class Waker {
 public:
  virtual ~Waker() = default;
  virtual void wake() = 0;
};

class EventLog {
 public:
  enum class End {
    kNone,      // still open
    kFinished,  // the job reached a terminal state; no more events
    kAborted,   // the daemon is stopping; the job resumes on the next start
  };
  enum class Poll { kReady, kPending, kEnded };

  explicit EventLog(std::int64_t job_id) : job_id_(job_id) {}

  std::int64_t jobId() const { return job_id_; }
  void append(JobEvent event);
  void close(End how);

  // The event at index, or kPending (waker is registered, one-shot, held
  // weakly so a watcher that went away is simply skipped), or kEnded.
  Poll poll(std::size_t index, JobEvent* out, const std::shared_ptr<Waker>& waker);
  End end() const;
  std::size_t size() const;

 private:
  void wakeAll(std::unique_lock<std::mutex>& lock);

  const std::int64_t job_id_;
  mutable std::mutex mutex_;
  std::vector<JobEvent> events_;
  End end_ = End::kNone;
  std::vector<std::weak_ptr<Waker>> wakers_;
};

}  // namespace ustir::server
