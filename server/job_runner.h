// JobRunner: the one way a job runs, in a thread of ustird ("local worker")
// or in an ustir-worker process: lease a job through a JobChannel, build the
// run with the DEM core, step it sample by sample, report each sample with
// the checkpoint taken right after it, heartbeat meanwhile, and finish, hand
// back or drop the run as the daemon answers. Knows the core and the
// records, not gRPC nor the store.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/parallel/executor.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "server/lease.h"

namespace ustir::server {

// The DEM core as factories, so that the queue and the runner can be tested
// with a double; ustird and ustir-worker pass realEngine().
struct Engine {
  std::function<core::Result<std::unique_ptr<core::MixingRun>>(const core::MixingSpec&)> create;
  std::function<core::Result<std::unique_ptr<core::MixingRun>>(const core::MixingSpec&,
                                                               const std::vector<std::uint8_t>&)>
      restore;
  std::function<core::Status(const core::MixingSpec&)> validate;
  // Stored spec bytes (opaque to the manager) back to a MixingSpec.
  std::function<core::Result<core::MixingSpec>(const std::string&)> decode_spec;
  // A run that starts stirring from a stored bed (core createMixingRunFromBed)
  // and the key naming the bed a spec pours (core bedKey).
  std::function<core::Result<std::unique_ptr<core::MixingRun>>(const core::MixingSpec&,
                                                               const std::vector<std::uint8_t>&)>
      create_from_bed;
  std::function<std::string(const core::MixingSpec&)> bed_key;
};

// How one leased job ended, for the worker's own log.
enum class RunOutcome {
  kFinished,    // done, failed or cancelled, and reported
  kHandedBack,  // stopped mid-sample, its checkpoint handed back
  kLost,        // the lease was lost (expired, fenced, daemon gone): dropped
};
const char* toString(RunOutcome outcome);

// Runs one leased job to its end. `stop` (may be null) asks for a hand-back
// (the worker is stopping); the heartbeat thread also stops the run when the
// daemon answers kCancel, kHandBack or kLost.
RunOutcome runLease(JobChannel& channel, const Lease& lease, const Engine& engine,
                    core::Executor& executor, const std::atomic<bool>* stop,
                    const std::function<void(const std::string&)>& log);

struct WorkerLoopOptions {
  WorkerInfo info;
  int max_jobs = 0;                        // leave after this many jobs (0: no limit)
  std::chrono::milliseconds idle_exit{0};  // leave when idle this long (0: never)
  std::chrono::milliseconds poll{500};     // how long one lease() call may wait
  std::function<void(const std::string&)> log;
};

// Leases and runs jobs until `stop` is set, max_jobs ran or the worker was
// idle for idle_exit; returns the number of jobs it ran.
int runWorker(JobChannel& channel, const Engine& engine, core::Executor& executor,
              const std::atomic<bool>& stop, const WorkerLoopOptions& options);

// The real DEM core (MixingRun::create, restore, validate, ...), with
// decode_spec reading the serialized JobSpec that ustird stores.
Engine realEngine();

}  // namespace ustir::server
