#include "core/dem/guarded_stepper.h"

#include <algorithm>
#include <sstream>
#include <utility>

#include "core/common/byte_io.h"

namespace ustir::core {

namespace {

constexpr char kMagic[9] = "USTIRGS1";
// Version 2 adds the pinches (their count, the flag of the stretch in
// hand and of each snapshot); version 1 reads as none.
constexpr std::uint32_t kVersion = 2;

}  // namespace

GuardedStepper::GuardedStepper(World world, SceneDef scene, GuardPolicy policy, std::int64_t steps)
    : world_(std::move(world)), scene_(std::move(scene)), policy_(policy), steps_(steps) {
  scene_.particles.clear();  // deserialize ignores them; a snapshot holds its own
  dt_ = world_.timeStep();
  snapshot();
}

void GuardedStepper::snapshot() {
  snapshots_.push_back(
      Snapshot{steps_, factor_, stretch_end_, peak_overlap_, pinch_, world_.serialize()});
  while (snapshots_.size() > 2) snapshots_.pop_front();
  next_snapshot_ = steps_ + std::max<std::int64_t>(1, policy_.snapshot_interval);
}

void GuardedStepper::pin() {
  snapshots_.clear();
  peak_overlap_ = 0.0;
  snapshot();
}

Status GuardedStepper::setOwnTimeStep(double dt_s) {
  // The change ends a finer stretch here: the new step is the run's own.
  if (Status s = world_.setTimeStep(dt_s); !s.ok()) return s;
  if (factor_ > 1 && !stretches_.empty()) stretches_.back().end_s = world_.time();
  dt_ = dt_s;
  factor_ = 1;
  stretch_end_ = steps_;
  pinch_ = 0;
  if (Status s = applyOverlapLimit(); !s.ok()) return s;
  pin();
  return okStatus();
}

Status GuardedStepper::applyOverlapLimit() {
  return world_.setOverlapLimit(pinch_ ? policy_.pinch_overlap_fraction
                                       : scene_.health.max_overlap_fraction);
}

Status GuardedStepper::advance(Executor& ex, std::int64_t n, const std::atomic<bool>* cancel) {
  const std::int64_t target = steps_ + n;
  while (steps_ < target) {
    std::int64_t chunk = std::min(target, next_snapshot_) - steps_;
    if (factor_ > 1) chunk = std::min(chunk, stretch_end_ - steps_);
    const std::int64_t before = world_.stepCount();
    Status st = stepWorld(ex, chunk * factor_, cancel);
    std::int64_t done = world_.stepCount() - before;
    if (!st.ok() && st.error().kind == Error::Kind::kCancelled) {
      // Stop on an own step: finish the one begun (at most factor - 1
      // world steps), so that what is counted is what ran.
      const std::int64_t rest = (factor_ - done % factor_) % factor_;
      if (rest > 0) {
        Status fin = stepWorld(ex, rest, nullptr);
        done = world_.stepCount() - before;
        if (!fin.ok()) {
          if (fin.error().kind != Error::Kind::kPhysics || !policy_.enabled) return fin;
          if (Status r = recover(fin.error(), steps_ + (done + factor_ - 1) / factor_); !r.ok())
            return r;
          return st;
        }
      }
      steps_ += done / factor_;
      return st;
    }
    if (!st.ok()) {
      if (st.error().kind != Error::Kind::kPhysics || !policy_.enabled) return st;
      // The faulting world step is counted in `done`.
      const std::int64_t fault_step = steps_ + (done + factor_ - 1) / factor_;
      if (Status r = recover(st.error(), fault_step); !r.ok()) return r;
      return okStatus();
    }
    steps_ += chunk;
    if (factor_ > 1 && steps_ >= stretch_end_) {
      factor_ = 1;
      pinch_ = 0;
      if (Status s = applyOverlapLimit(); !s.ok()) return s;
      if (Status s = world_.setTimeStep(dt_); !s.ok()) return s;
    }
    if (steps_ >= next_snapshot_) snapshot();
  }
  return okStatus();
}

// One world step at a time, to read each step's deepest overlap (a field
// of the step's statistics; the call costs nothing beside a step).
Status GuardedStepper::stepWorld(Executor& ex, std::int64_t n, const std::atomic<bool>* cancel) {
  for (std::int64_t k = 0; k < n; ++k) {
    Status st = world_.step(ex, 1, (k & 63) == 0 ? cancel : nullptr);
    if (!st.ok()) return st;
    if (inject_at_ >= 0 && factor_ == 1 && steps_ + k + 1 >= inject_at_) {
      inject_at_ = -1;
      return Error{Error::Kind::kPhysics,
                   "injected fault at step " + std::to_string(world_.stepCount())};
    }
    peak_overlap_ = std::max(peak_overlap_, world_.stats().max_overlap_ratio);
  }
  return okStatus();
}

Status GuardedStepper::recover(const Error& fault, std::int64_t fault_step) {
  if (recoveries_ >= policy_.max_recoveries) {
    return Error{Error::Kind::kPhysics,
                 fault.message + ". The run has recovered " + std::to_string(recoveries_) +
                     " times already (guard.max_recoveries): its step is too coarse for this "
                     "scene; carry it on at a finer step"};
  }
  std::int32_t next = factor_ == 1 ? policy_.first_factor : 2 * factor_;
  // The finest step tripped on an overlap again, below the pinch bound:
  // the step resolves the contact, so it is a pinch (GuardPolicy), let
  // through at the finest step.
  const WorldStats& st = world_.stats();
  const bool pinch = next > policy_.max_factor && factor_ > 1 && !pinch_ && !snapshots_.empty() &&
                     policy_.pinch_overlap_fraction > 0.0 && st.overlap_fault &&
                     st.max_overlap_ratio < policy_.pinch_overlap_fraction;
  if (pinch) next = factor_;
  if (!pinch && (next > policy_.max_factor || snapshots_.empty())) {
    std::ostringstream os;
    os.precision(4);
    os << fault.message;
    if (pinch_) {
      os << ". It went past the pinch bound at the finest step, dt / " << factor_ << " = "
         << dt_ / factor_
         << " s: a grain crushed deeper than a pinch (or a contact blowing up), not a step too "
            "coarse. Widen the clearance it is pressed in (blade tip, blade to end wall), slow "
            "the wall, or make the grain softer; a larger guard.pinch_overlap_fraction lets "
            "deeper overlaps through, beyond what Hertz's law is meant for";
    } else if (factor_ > 1 && !snapshots_.empty()) {
      os << ". It faulted again at dt / " << factor_ << " = " << dt_ / factor_
         << " s after going back to step " << snapshots_.front().step
         << ": a finer step does not resolve it, so the step is not the cause. The grain is "
            "pressed where it cannot get out (a gap narrower than itself between a moving wall "
            "and another wall or grains): widen the clearance, slow the wall, or make the grain "
            "softer";
    }
    return Error{Error::Kind::kPhysics, os.str()};
  }
  const double fault_time = world_.time();
  const Snapshot snap = snapshots_.front();
  Result<World> w = World::deserialize(scene_, snap.world);
  if (!w.ok()) return Error{Error::Kind::kInternal, "recovery: " + w.error().message};
  world_ = std::move(w).value();
  steps_ = snap.step;
  peak_overlap_ = snap.peak_overlap;
  factor_ = std::max(next, snap.factor);
  stretch_end_ = std::max(snap.stretch_end, fault_step + policy_.stretch_steps);
  pinch_ = pinch ? 1 : snap.pinch;
  if (Status s = applyOverlapLimit(); !s.ok()) return s;
  if (Status s = world_.setTimeStep(dt_ / factor_); !s.ok()) return s;
  while (snapshots_.size() > 1) snapshots_.pop_back();
  next_snapshot_ = steps_ + std::max<std::int64_t>(1, policy_.snapshot_interval);
  // What ran after the snapshot is undone: its stretches with it.
  const double t0 = world_.time();
  std::erase_if(stretches_, [&](const FineStretch& s) { return s.start_s >= t0; });
  for (FineStretch& s : stretches_) s.end_s = std::min(s.end_s, t0);
  stretches_.push_back(FineStretch{t0, t0 + static_cast<double>(stretch_end_ - steps_) * dt_,
                                   dt_ / factor_, dt_, fault_time,
                                   pinch ? "pinch: " + fault.message : fault.message});
  ++recoveries_;
  if (pinch) ++pinches_;
  if (onRollback) onRollback(steps_);
  return okStatus();
}

// Layout (little-endian): "USTIRGS1", u32 version, f64 own dt, i64 steps,
// i32 factor, i64 stretch end, i64 next snapshot, i32 recoveries, f64 peak overlap,
// (version 2: i32 pinches, u8 pinch stretch in hand), stretches (u64 n; per
// stretch f64 start, end, time step, own step, fault time and the reason's
// characters), snapshots (u64 n; per snapshot i64 step, i32 factor, i64
// stretch end, f64 peak overlap, (version 2: u8 pinch), u8 "is the present
// state", and unless so its World bytes), the World bytes.
template <typename IO, typename Self>
std::string GuardedStepper::fields(IO& io, Self& self, std::vector<std::uint8_t>& world_bytes,
                                   std::uint32_t version) {
  io.pod(self.dt_);
  io.pod(self.steps_);
  io.pod(self.factor_);
  io.pod(self.stretch_end_);
  io.pod(self.next_snapshot_);
  io.pod(self.recoveries_);
  io.pod(self.peak_overlap_);
  if (version >= 2) {
    io.pod(self.pinches_);
    io.pod(self.pinch_);
  }
  std::uint64_t n = self.stretches_.size();
  io.pod(n);
  if constexpr (IO::kReading) {
    if (!io.ok() || n > io.remaining()) return "truncated";
    self.stretches_.assign(static_cast<std::size_t>(n), FineStretch{});
  }
  for (auto& s : self.stretches_) {
    io.pod(s.start_s);
    io.pod(s.end_s);
    io.pod(s.time_step_s);
    io.pod(s.own_step_s);
    io.pod(s.fault_time_s);
    std::vector<char> text(s.reason.begin(), s.reason.end());
    io.vec(text);
    if constexpr (IO::kReading) s.reason.assign(text.begin(), text.end());
  }
  n = self.snapshots_.size();
  io.pod(n);
  if constexpr (IO::kReading) {
    if (!io.ok() || n > 2) return "snapshot count";
    self.snapshots_.assign(static_cast<std::size_t>(n), Snapshot{});
  }
  // The world is read before the snapshots that are the present state.
  for (auto& s : self.snapshots_) {
    io.pod(s.step);
    io.pod(s.factor);
    io.pod(s.stretch_end);
    io.pod(s.peak_overlap);
    if (version >= 2) io.pod(s.pinch);
    std::uint8_t present = s.step == self.steps_ ? 1 : 0;
    io.pod(present);
    if (!present) io.vec(s.world);
    if constexpr (IO::kReading) {
      if (present && s.step != self.steps_) return "inconsistent snapshot";
    }
  }
  io.vec(world_bytes);
  if constexpr (IO::kReading) {
    if (!io.ok()) return "truncated";
    for (auto& s : self.snapshots_)
      if (s.step == self.steps_) s.world = world_bytes;
  }
  return "";
}

std::vector<std::uint8_t> GuardedStepper::serialize() const {
  std::vector<std::uint8_t> out;
  byte_io::ByteWriter w(out);
  w.magic(kMagic);
  w.pod(kVersion);
  std::vector<std::uint8_t> world_bytes = world_.serialize();
  fields(w, *this, world_bytes, kVersion);
  return out;
}

Result<GuardedStepper> GuardedStepper::restore(const SceneDef& scene, GuardPolicy policy,
                                               const std::vector<std::uint8_t>& bytes) {
  auto corrupt = [](const std::string& why) {
    return Error{Error::Kind::kInternal, "stepper state: " + why};
  };
  byte_io::ByteReader r(bytes);
  if (!r.magic(kMagic)) return corrupt("bad magic");
  std::uint32_t version = 0;
  r.pod(version);
  if (version < 1 || version > kVersion)
    return corrupt("version " + std::to_string(version) + " is not supported");
  // Read into a stepper over an empty world of the scene, then put the
  // world in.
  SceneDef empty = scene;
  empty.particles.clear();
  Result<World> blank = World::create(empty);
  if (!blank.ok()) return blank.error();
  GuardedStepper g(std::move(blank).value(), scene, policy);
  std::vector<std::uint8_t> world_bytes;
  if (const std::string why = fields(r, g, world_bytes, version); !why.empty()) return corrupt(why);
  if (!r.ok() || r.remaining() != 0) return corrupt("truncated or inconsistent");
  if (g.factor_ < 1 || g.factor_ > std::max(1, policy.max_factor) || !(g.dt_ > 0.0))
    return corrupt("inconsistent step");
  Result<World> w = World::deserialize(scene, world_bytes);
  if (!w.ok()) return w.error();
  g.world_ = std::move(w).value();
  if (g.pinch_ && !(policy.pinch_overlap_fraction > 0.0)) return corrupt("a pinch with no bound");
  if (Status s = g.applyOverlapLimit(); !s.ok()) return s.error();
  if (Status s = g.world_.setTimeStep(g.dt_ / g.factor_); !s.ok()) return s.error();
  return g;
}

}  // namespace ustir::core
