// GuardedStepper: steps a World in steps of its own time step dt and
// recovers from a tripped health guard (step/health.h) instead of dying of
// it. It keeps rolling snapshots of the state; when a step faults (an
// overlap beyond the limit, a runaway speed, a non-finite value), it goes
// back to the older of its last two snapshots (between one and two
// snapshot intervals before the fault) and carries on from there at dt / m
// (m = 4 on a first fault, doubled for each further fault while it runs
// finer, up to a bound), until a stretch of own steps past the fault has
// gone by; then it returns to dt. Only when the finest step faults too does
// the fault stop the run.
//
// Counting. The stepper counts own steps: in a finer stretch one own step
// is m world steps, so an event placed on own step k (a sample, a
// trajectory point) falls at the same simulated time whatever ran finer.
// Stretches begin and end on own steps.
//
// Determinism. The state goes back to bytes it was saved as and the steps
// after it are a function of them, so a recovered run gives the same bits
// at any thread count, and a run restored from checkpoint() continues as
// the uninterrupted run would (the snapshots are in the checkpoint).
//
// Where the recovery cannot help: a grain pressed by a wall into a gap
// narrower than itself is squeezed at any step, and the finest step trips
// too. An overlap fault there below guard.pinch_overlap_fraction is a
// pinch: the stretch is run again at the finest step with the overlap
// limit raised to that bound, counted (pinches()), and the run goes on.
// Beyond the bound, or on a runaway or a non-finite value, the run stops
// and the message says that the step is not the cause.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/dem/world.h"

namespace ustir::core {

// A stretch of the run that was stepped finer than its own step, after a
// fault at fault_time_s (the guard's message in reason). Times are the
// World's (s); a stretch in progress ends at its planned end.
struct FineStretch {
  double start_s = 0.0, end_s = 0.0;
  double time_step_s = 0.0;  // the step it ran at (s)
  double own_step_s = 0.0;   // the run's own step then (s)
  double fault_time_s = 0.0;
  std::string reason;  // "pinch: " and the fault for a pinch
};

class GuardedStepper {
 public:
  // `scene` is the one `world` runs (World::deserialize needs it to go
  // back); `steps` the own steps the run has made before (a run carried
  // on from older bytes).
  GuardedStepper(World world, SceneDef scene, GuardPolicy policy = {}, std::int64_t steps = 0);

  // Steps towards own step steps() + n. Returns OK when it got there, and
  // also, early, after going back to a snapshot: steps() is then smaller
  // than before and the caller re-places what it records (onRollback says
  // where it went back to first). kCancelled soon after *cancel turns true
  // (on an own step); kPhysics when the finest step faults too.
  Status advance(Executor& ex, std::int64_t n, const std::atomic<bool>* cancel = nullptr);

  // Own steps since this stepper began (a restored one: since the original began).
  std::int64_t steps() const { return steps_; }
  double ownTimeStep() const { return dt_; }  // s
  // Changes the own step (s) from here on; refused inside a finer stretch.
  Status setOwnTimeStep(double dt_s);
  // Forgets the snapshots before now and snapshots the present: nothing
  // already handed out (a sample) is ever stepped again.
  void pin();
  // Called with the own step gone back to, before advance() returns.
  std::function<void(std::int64_t)> onRollback;

  int recoveries() const { return recoveries_; }  // faults recovered from so far (pinches too)
  int pinches() const { return pinches_; }        // of them, pinches let through
  // The deepest overlap of any step since the last pin(), as a fraction of
  // the grain's minor semi-axis (what health.max_overlap_fraction bounds);
  // the steps undone by a rollback do not count.
  double peakOverlapFraction() const { return peak_overlap_; }
  const std::vector<FineStretch>& stretches() const { return stretches_; }
  bool inFineStretch() const { return factor_ > 1; }

  // For tests of what lies above the stepper: the world step that takes
  // the run to own step `own_step` or past it faults once, as a tripped
  // guard would (kPhysics, "injected fault"), at the run's own step only.
  void injectFault(std::int64_t own_step) { inject_at_ = own_step; }

  const World& world() const { return world_; }
  World& world() { return world_; }
  const GuardPolicy& policy() const { return policy_; }

  // The stepper's state and the world's, for a checkpoint; restore() takes
  // the bytes with the same scene and policy.
  std::vector<std::uint8_t> serialize() const;
  static Result<GuardedStepper> restore(const SceneDef& scene, GuardPolicy policy,
                                        const std::vector<std::uint8_t>& bytes);

 private:
  struct Snapshot {
    std::int64_t step = 0;
    std::int32_t factor = 1;
    std::int64_t stretch_end = 0;
    double peak_overlap = 0.0;
    std::uint8_t pinch = 0;
    std::vector<std::uint8_t> world;
  };
  template <typename IO, typename Self>
  static std::string fields(IO& io, Self& self, std::vector<std::uint8_t>& world_bytes,
                            std::uint32_t version);
  void snapshot();
  // Goes back to the older snapshot after `fault` at own step fault_step.
  Status recover(const Error& fault, std::int64_t fault_step);
  Status stepWorld(Executor& ex, std::int64_t n, const std::atomic<bool>* cancel);
  // The world's overlap limit for the stretch in hand: the pinch bound in
  // a pinch's stretch, the scene's otherwise.
  Status applyOverlapLimit();

  World world_;
  SceneDef scene_;
  GuardPolicy policy_;
  double dt_ = 0.0;                 // own step (s)
  std::int64_t steps_ = 0;          // own steps
  std::int32_t factor_ = 1;         // world steps per own step now
  std::int64_t stretch_end_ = 0;    // own step at which a finer stretch ends
  std::int64_t next_snapshot_ = 0;  // own step of the next rolling snapshot
  std::int32_t recoveries_ = 0;
  std::int32_t pinches_ = 0;
  std::uint8_t pinch_ = 0;          // the finer stretch in hand is a pinch's
  double peak_overlap_ = 0.0;       // since the last pin
  std::int64_t inject_at_ = -1;     // injectFault(); -1: none
  std::deque<Snapshot> snapshots_;  // oldest first, at most two
  std::vector<FineStretch> stretches_;
};

}  // namespace ustir::core
