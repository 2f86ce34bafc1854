// MixingRun: the filling phase (fill.h), then stirring with one Sample per
// 1/samples_per_revolution shaft revolutions, with trajectories, velocity
// fields and snapshots recorded on the way (Liu et al., Acta Phys. Sin. 64,
// 114501 (2015), section 3).
//
// Timing: the shaft turns at omega = rpm 2 pi / 60 rad/s, so revolution N
// is reached after t = N 60 / rpm s of stirring. Every event (sample k at
// N = k / samples_per_revolution, trajectory point j at t = j x interval,
// velocity field at revolution r and angle theta, N = r + theta / 360) is
// placed on the step nearest its time, counted from the step at which
// stirring began; the World is stepped from event to event. Events are tied
// to step counts, not to how the steps were split among advance() calls or
// interrupted by a cancel, so a run continues bit-for-bit after a cancel
// or a checkpoint/restore.
//
// The stirring World is always made from the settled bed's bytes with the
// stirring scene (World::deserialize): the fill scene has raised side walls
// and a taller domain box; an uninterrupted run and a run restored from a
// checkpoint go through the same path.
#include "core/study/mixing_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <utility>

#include "core/analysis/cross_section.h"
#include "core/analysis/separation_index.h"
#include "core/analysis/trajectory.h"
#include "core/analysis/velocity_field.h"
#include "core/analysis/vtk_writer.h"
#include "core/common/byte_io.h"
#include "core/study/fill.h"
#include "core/study/run_state.h"
#include "core/study/tank.h"

namespace ustir::core {

namespace {

constexpr char kCheckpointMagic[9] = "USTIRCK1";
// Version 2 added the stepper's state (GuardedStepper: snapshots, finer
// stretches) in place of the bare World, the event schedule's base and the
// own step (for a resume at another step), and Sample::recoveries;
// version 3 Sample::pinches.
constexpr std::uint32_t kCheckpointVersion = 3;
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

analysis::GridSpec gridOf(const AnalysisSpec& a) {
  analysis::GridSpec g;
  g.nx = a.grid_nx;
  g.ny = a.grid_ny;
  g.x_min_m = a.grid_x_min_m;
  g.y_min_m = a.grid_y_min_m;
  g.dx_m = a.cell_dx_m;
  g.dy_m = a.cell_dy_m;
  g.z_center_m = a.slab_center_z_m;
  g.dz_m = a.cell_dz_m;
  return g;
}

int totalSamplesOf(const MixingSpec& spec) {
  // Sample 0 is the settled bed; then one per 1/spr revolution up to `revolutions`.
  return 1 + static_cast<int>(
                 std::floor(spec.revolutions * spec.analysis.samples_per_revolution + 1e-9));
}

// Trajectory particles: the explicit ids, then k distinct random ones drawn
// (partial Fisher-Yates) from the others with a generator seeded from the spec.
std::vector<int> trajectoryParticles(const MixingSpec& spec) {
  std::vector<int> ids = spec.analysis.trajectory_particles;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  const int k = spec.analysis.trajectory_random_count;
  if (k <= 0) return ids;
  std::vector<int> pool;
  for (int i = 0; i < spec.particle_count; ++i)
    if (!std::binary_search(ids.begin(), ids.end(), i)) pool.push_back(i);
  std::seed_seq seq{static_cast<std::uint32_t>(spec.seed),
                    static_cast<std::uint32_t>(spec.seed >> 32), 0x7472616au /* "traj" */};
  std::mt19937_64 rng(seq);
  const int take = std::min<int>(k, static_cast<int>(pool.size()));
  for (int i = 0; i < take; ++i) {
    std::uniform_int_distribution<int> pick(i, static_cast<int>(pool.size()) - 1);
    std::swap(pool[static_cast<std::size_t>(i)], pool[static_cast<std::size_t>(pick(rng))]);
  }
  ids.insert(ids.end(), pool.begin(), pool.begin() + take);
  return ids;
}

// Sample as version 2 stored it.
struct SampleV2 {
  int index = 0;
  double revolution = 0.0, sim_time_s = 0.0, separation_index = 0, lacey_index = 0;
  int particles_in_slab = 0, particles_lost = 0;
  double wall_time_s = 0;
  int recoveries = 0;
  double max_overlap_fraction = 0;
};

// Sample as version 1 stored it.
struct SampleV1 {
  int index = 0;
  double revolution = 0.0, sim_time_s = 0.0, separation_index = 0, lacey_index = 0;
  int particles_in_slab = 0, particles_lost = 0;
  double wall_time_s = 0;
};

class MixingRunImpl final : public MixingRun {
 public:
  explicit MixingRunImpl(const MixingSpec& spec)
      : spec_(spec),
        stir_scene_(stirScene(spec)),
        walls_(tankWallIndex(spec.tank)),
        total_samples_(totalSamplesOf(spec)),
        angles_deg_(spec.analysis.velocity_field_angles_deg) {
    std::sort(angles_deg_.begin(), angles_deg_.end());
    dt_ = effectiveTimeStep(stir_scene_);
    rev_period_s_ = 60.0 / spec.rpm;
    for (int id : trajectoryParticles(spec)) {
      Trajectory t;
      t.particle = id;
      trajectories_.push_back(t);
    }
  }

  // Creation paths.
  Status initFill() {
    Result<BedFill> f = BedFill::start(spec_);
    if (!f.ok()) return f.error();
    fill_.emplace(std::move(f).value());
    phase_ = RunPhase::kFilling;
    publishProgress(fill_->progress());
    return okStatus();
  }
  Status initFromBed(const std::vector<std::uint8_t>& bed) {
    Result<World> w = worldFromBed(spec_, bed);
    if (!w.ok()) return w.error();
    startStirring(std::move(w).value());
    return okStatus();
  }
  Status initFromCheckpoint(const std::vector<std::uint8_t>& bytes);

  RunPhase phase() const override { return phase_; }
  FillProgress fillProgress() const override {
    std::lock_guard<std::mutex> lock(progress_mutex_);
    return progress_;
  }
  const std::vector<Sample>& samples() const override { return samples_; }
  std::vector<Trajectory> trajectories() const override { return trajectories_; }
  std::vector<VelocityField> velocityFields() const override { return fields_; }
  std::vector<FineStretch> fineStretches() const override {
    std::vector<FineStretch> out = stepper_ ? stepper_->stretches() : std::vector<FineStretch>{};
    for (FineStretch& f : out) {
      f.start_s -= stir_start_time_s_;
      f.end_s -= stir_start_time_s_;
      f.fault_time_s -= stir_start_time_s_;
    }
    return out;
  }
  std::vector<StepChange> stepChanges() const override { return step_changes_; }
  int totalSamples() const override { return total_samples_; }

  Result<Sample> advance(Executor& executor, const std::atomic<bool>* cancel) override {
    const auto t0 = std::chrono::steady_clock::now();
    Result<Sample> r = advanceImpl(executor, cancel);
    wall_time_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (r.ok()) {
      r->wall_time_s = wall_time_s_;
      samples_.back().wall_time_s = wall_time_s_;
    } else if (r.error().kind == Error::Kind::kPhysics) {
      failure_ = r.error();
    }
    return r;
  }

  std::string vtkSnapshot() const override;
  Result<std::vector<analysis::ProjectedEllipse>> crossSection() const override;
  std::vector<std::uint8_t> checkpoint() const override;
  std::vector<std::uint8_t> takeSettledBed() override { return std::exchange(settled_bed_, {}); }

  const World& world() const { return stepper_ ? stepper_->world() : fill_->world(); }
  GuardedStepper* stepper() { return stepper_ ? &*stepper_ : nullptr; }

 private:
  // The checkpoint's fields after its magic and version, in order: one
  // list for writing (Self = const MixingRunImpl) and for reading; what
  // the run holds in another form goes through `stored`.
  struct Stored {
    std::uint32_t version = kCheckpointVersion;
    std::int32_t phase = 0, next_sample = 0;
    double own_dt = 0.0;  // s; 0 where the bytes do not say (version 1)
    FillProgress progress;
    // BedFill::save() while filling, else GuardedStepper bytes (version 1:
    // World bytes)
    std::vector<std::uint8_t> state;
  };
  template <typename IO, typename Self>
  static std::string checkpointFields(IO& io, Self& self, Stored& stored);
  Result<Sample> advanceImpl(Executor& executor, const std::atomic<bool>* cancel);
  void startStirring(World world);
  void adoptStepper(GuardedStepper stepper);
  void rollBackEvents(std::int64_t step);
  // Own steps since stirring began (GuardedStepper counts them).
  std::int64_t stirStep() const { return stepper_->steps(); }
  // The step nearest stirring time t_s: counted at dt_ from the last
  // change of step (none: from the start).
  std::int64_t stepAt(double t_s) const {
    return base_step_ + std::llround((t_s - base_time_s_) / dt_);
  }
  std::int64_t sampleStep(int k) const {
    return stepAt(k * rev_period_s_ / spec_.analysis.samples_per_revolution);
  }
  std::int64_t trajectoryStep(std::int64_t j) const {
    if (trajectories_.empty()) return kNever;
    return stepAt(static_cast<double>(j) * spec_.analysis.trajectory_interval_s);
  }
  std::int64_t fieldStep(std::int64_t k) const {
    if (angles_deg_.empty()) return kNever;
    const std::int64_t na = static_cast<std::int64_t>(angles_deg_.size());
    const double rev =
        static_cast<double>(k / na) + angles_deg_[static_cast<std::size_t>(k % na)] / 360.0;
    return stepAt(rev * rev_period_s_);
  }
  void recordEvents(std::int64_t last_step);
  Sample measure(int index);
  void publishProgress(const FillProgress& p) {
    std::lock_guard<std::mutex> lock(progress_mutex_);
    progress_ = p;
  }

  MixingSpec spec_;
  SceneDef stir_scene_;
  TankWallIndex walls_;
  int total_samples_ = 1;
  std::vector<double> angles_deg_;  // sorted
  double dt_ = 0.0;                 // s
  double rev_period_s_ = 0.0;       // s per shaft revolution, 60 / rpm

  RunPhase phase_ = RunPhase::kFilling;
  std::optional<BedFill> fill_;
  std::vector<std::uint8_t> settled_bed_;  // until takeSettledBed()
  std::optional<GuardedStepper> stepper_;
  std::optional<Error> failure_;
  double stir_start_time_s_ = 0.0;
  std::int64_t stir_start_step_ = 0;  // the World's step count then
  // The event schedule's base: own step base_step_ is at stirring time
  // base_time_s_ (s), and dt_ the step from there on.
  std::int64_t base_step_ = 0;
  double base_time_s_ = 0.0;
  std::vector<StepChange> step_changes_;
  int next_sample_ = 0;
  std::int64_t next_trajectory_ = 0;  // index j of the next trajectory point
  std::int64_t next_field_ = 0;       // flattened (revolution, angle) index of the next field
  double wall_time_s_ = 0.0;

  std::vector<Sample> samples_;
  std::vector<Trajectory> trajectories_;
  std::vector<VelocityField> fields_;

  mutable std::mutex progress_mutex_;  // fillProgress() may be read from another thread
  FillProgress progress_;
};

void MixingRunImpl::startStirring(World world) {
  fill_.reset();
  stir_start_time_s_ = world.time();
  stir_start_step_ = world.stepCount();
  adoptStepper(GuardedStepper(std::move(world), stir_scene_, spec_.guard));
  phase_ = RunPhase::kStirring;
}

void MixingRunImpl::adoptStepper(GuardedStepper stepper) {
  stepper_.emplace(std::move(stepper));
  stepper_->onRollback = [this](std::int64_t step) { rollBackEvents(step); };
}

// After the stepper went back to own step `step`: the trajectory points and
// velocity fields recorded after it are dropped (they are recorded again
// on the way there). Samples are never after it (pin()).
void MixingRunImpl::rollBackEvents(std::int64_t step) {
  while (next_trajectory_ > 0 && trajectoryStep(next_trajectory_ - 1) > step) {
    for (Trajectory& t : trajectories_) t.points.pop_back();
    --next_trajectory_;
  }
  while (next_field_ > 0 && fieldStep(next_field_ - 1) > step) --next_field_;
  const std::int64_t na = static_cast<std::int64_t>(angles_deg_.size());
  while (!fields_.empty()) {
    const VelocityField& f = fields_.back();
    const auto a = std::lower_bound(angles_deg_.begin(), angles_deg_.end(), f.shaft_angle_deg);
    const std::int64_t flat = f.revolution * na + (a - angles_deg_.begin());
    if (flat < next_field_) break;
    fields_.pop_back();
  }
}

Result<Sample> MixingRunImpl::advanceImpl(Executor& executor, const std::atomic<bool>* cancel) {
  if (failure_) return *failure_;
  switch (phase_) {
    case RunPhase::kFinished:
      return invalidArgument("advance: the run has finished (" + std::to_string(total_samples_) +
                             " samples)");
    case RunPhase::kFilling: {
      Status s =
          fill_->run(executor, cancel, [this](const FillProgress& p) { publishProgress(p); });
      if (!s.ok()) return s.error();
      publishProgress(fill_->progress());
      settled_bed_ = fill_->bed();
      Result<World> w = worldFromBed(spec_, settled_bed_);
      if (!w.ok()) return Error{Error::Kind::kInternal, w.error().message};
      startStirring(std::move(w).value());
      break;
    }
    case RunPhase::kStirring:
      break;
  }
  const int k = next_sample_;
  const std::int64_t target = sampleStep(k);
  for (;;) {
    const std::int64_t s = stirStep();
    recordEvents(sampleStep(total_samples_ - 1));
    if (s >= target) break;
    const std::int64_t next =
        std::min({target, trajectoryStep(next_trajectory_), fieldStep(next_field_)});
    // Returns early, and OK, after going back to a snapshot: the loop
    // then records again from there.
    if (Status st = stepper_->advance(executor, next - s, cancel); !st.ok()) return st.error();
  }
  Sample sample = measure(k);
  samples_.push_back(sample);
  stepper_->pin();
  ++next_sample_;
  if (next_sample_ >= total_samples_) phase_ = RunPhase::kFinished;
  return sample;
}

// Records the trajectory points and velocity fields that fall on the current
// step (none past last_step, the step of the final sample).
void MixingRunImpl::recordEvents(std::int64_t last_step) {
  const std::int64_t s = stirStep();
  const World& w = world();
  while (trajectoryStep(next_trajectory_) <= std::min(s, last_step)) {
    const double t = w.time() - stir_start_time_s_;
    for (Trajectory& tr : trajectories_) {
      const Vec3 p = w.position(tr.particle);
      tr.points.push_back(TrajectoryPoint{t, p.x(), p.y(), p.z()});
    }
    ++next_trajectory_;
  }
  while (fieldStep(next_field_) <= std::min(s, last_step)) {
    std::vector<Vec3> x, v;
    for (int i = 0; i < w.size(); ++i) {
      if (w.lost(i)) continue;
      x.push_back(w.position(i));
      v.push_back(w.velocity(i));
    }
    // Mean XY velocity per cell of the analysis grid, over the whole tank
    // length (projected along the axis, Figs. 5-7).
    Result<analysis::VelocityField> f =
        analysis::binVelocityField(x, v, gridOf(spec_.analysis), analysis::SlabFilter::kAllZ);
    const std::int64_t na = static_cast<std::int64_t>(angles_deg_.size());
    if (f.ok()) {
      VelocityField out;
      out.revolution = static_cast<int>(next_field_ / na);
      // The requested angle; the field is taken at the nearest step, within
      // omega dt / 2 (~1e-4 degree) of it.
      out.shaft_angle_deg = angles_deg_[static_cast<std::size_t>(next_field_ % na)];
      out.nx = f->nx;
      out.ny = f->ny;
      out.x_min_m = f->x_min_m;
      out.y_min_m = f->y_min_m;
      out.dx_m = f->dx_m;
      out.dy_m = f->dy_m;
      out.vx_m_s = f->vx_m_s;
      out.vy_m_s = f->vy_m_s;
      out.count = f->count;
      fields_.push_back(std::move(out));
    }
    ++next_field_;
  }
}

Sample MixingRunImpl::measure(int index) {
  const World& w = world();
  std::vector<Eigen::Vector3d> x;
  std::vector<int> layer;
  for (int i = 0; i < w.size(); ++i) {
    if (w.lost(i)) continue;  // parked outside the tank: counted in particles_lost
    x.push_back(w.position(i));
    layer.push_back(w.tag(i) == 0 ? 0 : 1);
  }
  Sample s;
  s.index = index;
  s.revolution = static_cast<double>(index) / spec_.analysis.samples_per_revolution;
  s.sim_time_s = w.time() - stir_start_time_s_;
  s.particles_lost = w.lostCount();
  s.recoveries = stepper_->recoveries();
  s.pinches = stepper_->pinches();
  s.max_overlap_fraction = stepper_->peakOverlapFraction();
  // Equal grains: the volume fraction a_i of eq. (7) is the number fraction.
  Result<analysis::SeparationResult> r =
      analysis::separationIndex(x, layer, gridOf(spec_.analysis));
  if (r.ok()) {
    s.separation_index = r->separation_index;
    // Lacey M is undefined with one layer in the slab or one grain per
    // occupied cell; reported as 0 (segregated) then.
    s.lacey_index = r->lacey_index.value_or(0.0);
    s.particles_in_slab = r->particles_counted;
  }  // else no grain in the slab: S = M = 0 with particles_in_slab = 0 says so
  return s;
}

std::string MixingRunImpl::vtkSnapshot() const {
  const World& w = world();
  std::vector<Eigen::Vector3d> x, v;
  std::vector<Eigen::Quaterniond> q;
  std::vector<int> layer, id;
  for (int i = 0; i < w.size(); ++i) {
    if (w.lost(i)) continue;
    x.push_back(w.position(i));
    v.push_back(w.velocity(i));
    q.push_back(w.orientation(i));
    layer.push_back(w.tag(i));
    id.push_back(i);
  }
  analysis::ParticleSnapshotView view{
      x, q, v, layer, id, stepper_ ? w.time() - stir_start_time_s_ : w.time()};
  Result<std::string> s = analysis::vtkString(view);
  return s.ok() ? std::move(s).value() : std::string();
}

Result<std::vector<analysis::ProjectedEllipse>> MixingRunImpl::crossSection() const {
  const World& w = world();
  std::vector<Eigen::Vector3d> x;
  std::vector<Eigen::Quaterniond> q;
  std::vector<int> layer;
  for (int i = 0; i < w.size(); ++i) {
    if (w.lost(i)) continue;
    x.push_back(w.position(i));
    q.push_back(w.orientation(i));
    layer.push_back(w.tag(i));
  }
  const Eigen::Vector3d axes =
      spec_.shape.kind == ShapeKind::kSphere
          ? Eigen::Vector3d::Constant(grainBoundRadius(spec_))
          : Eigen::Vector3d(spec_.semi_axis_long_m, spec_.semi_axis_short_m,
                            spec_.semi_axis_short_m);
  return analysis::crossSectionXY(x, q, layer, axes, spec_.analysis.slab_center_z_m,
                                  spec_.analysis.cell_dz_m);
}

// Checkpoint layout (little-endian, x86-64 in-memory):
//   "USTIRCK1", u32 version, i32 phase,
//   i32 next_sample, i64 next_trajectory, i64 next_field, f64 wall_time_s,
//   f64 stir_start_time_s, i64 stir_start_step,
//   (version 2) i64 base_step, f64 base_time_s, f64 own time step,
//   step changes (u64 n, then n x StepChange),
//   samples (u64 n, then n x Sample; version 1: its Sample without recoveries, version 2
//   without pinches), trajectories (u64
//   n, then per track i32 particle and a vector of points), velocity fields (u64 n, then per field
//   i32 revolution, f64 angle, i32 nx ny, f64 x_min y_min dx dy, and vectors vx, vy, count),
//   FillProgress, then the state: BedFill::save() bytes while filling, else GuardedStepper bytes
//   (version 1: World bytes).
// Returns what is wrong with the bytes read, or "" (always "" on writing).
template <typename IO, typename Self>
std::string MixingRunImpl::checkpointFields(IO& io, Self& self, Stored& st) {
  io.pod(st.phase);
  io.pod(st.next_sample);
  io.pod(self.next_trajectory_);
  io.pod(self.next_field_);
  io.pod(self.wall_time_s_);
  io.pod(self.stir_start_time_s_);
  io.pod(self.stir_start_step_);
  if (st.version >= 2) {
    io.pod(self.base_step_);
    io.pod(self.base_time_s_);
    io.pod(st.own_dt);
    io.vec(self.step_changes_);
    if (st.version >= 3) {
      io.vec(self.samples_);
    } else if constexpr (IO::kReading) {
      std::vector<SampleV2> old;
      io.vec(old);
      for (const SampleV2& o : old)
        self.samples_.push_back(Sample{o.index, o.revolution, o.sim_time_s, o.separation_index,
                                       o.lacey_index, o.particles_in_slab, o.particles_lost,
                                       o.wall_time_s, o.recoveries, o.max_overlap_fraction, 0});
    }
  } else if constexpr (IO::kReading) {
    std::vector<SampleV1> old;
    io.vec(old);
    for (const SampleV1& o : old)
      self.samples_.push_back(Sample{o.index, o.revolution, o.sim_time_s, o.separation_index,
                                     o.lacey_index, o.particles_in_slab, o.particles_lost,
                                     o.wall_time_s, 0, 0.0, 0});
  }
  // The tracks are the spec's: their count and particles are checked, not
  // taken from the bytes.
  std::uint64_t n = self.trajectories_.size();
  io.pod(n);
  if constexpr (IO::kReading) {
    if (!io.ok() || n != self.trajectories_.size())
      return "trajectory count differs from the spec's (was it made with another spec?)";
  }
  for (auto& t : self.trajectories_) {
    std::int32_t id = static_cast<std::int32_t>(t.particle);
    io.pod(id);
    if constexpr (IO::kReading) {
      if (id != t.particle) return "trajectory particles differ from the spec's";
    }
    io.vec(t.points);
  }
  n = self.fields_.size();
  io.pod(n);
  if constexpr (IO::kReading) {
    if (!io.ok() || n > io.remaining()) return "truncated";
    self.fields_.assign(static_cast<std::size_t>(n), VelocityField{});
  }
  for (auto& f : self.fields_) {
    std::int32_t rev = static_cast<std::int32_t>(f.revolution);
    std::int32_t nx = static_cast<std::int32_t>(f.nx), ny = static_cast<std::int32_t>(f.ny);
    io.pod(rev);
    io.pod(f.shaft_angle_deg);
    io.pod(nx);
    io.pod(ny);
    io.pod(f.x_min_m);
    io.pod(f.y_min_m);
    io.pod(f.dx_m);
    io.pod(f.dy_m);
    io.vec(f.vx_m_s);
    io.vec(f.vy_m_s);
    io.vec(f.count);
    if constexpr (IO::kReading) {
      f.revolution = rev;
      f.nx = nx;
      f.ny = ny;
    }
  }
  io.pod(st.progress);
  io.vec(st.state);
  return "";
}

std::vector<std::uint8_t> MixingRunImpl::checkpoint() const {
  std::vector<std::uint8_t> out;
  byte_io::ByteWriter w(out);
  w.magic(kCheckpointMagic);
  w.pod(kCheckpointVersion);
  Stored st;
  st.phase = static_cast<std::int32_t>(phase_);
  st.next_sample = static_cast<std::int32_t>(next_sample_);
  st.progress = fillProgress();
  st.own_dt = dt_;
  st.state = stepper_ ? stepper_->serialize() : fill_->save();
  checkpointFields(w, *this, st);
  return out;
}

Status MixingRunImpl::initFromCheckpoint(const std::vector<std::uint8_t>& bytes) {
  auto corrupt = [](const std::string& why) {
    return Error{Error::Kind::kInternal, "checkpoint: " + why};
  };
  byte_io::ByteReader r(bytes);
  if (!r.magic(kCheckpointMagic)) return corrupt("bad magic (not a ustir run checkpoint)");
  std::uint32_t version = 0;
  r.pod(version);
  if (version < 1 || version > kCheckpointVersion)
    return corrupt("version " + std::to_string(version) + " is not supported");
  Stored st;
  st.version = version;
  if (const std::string why = checkpointFields(r, *this, st); !why.empty()) return corrupt(why);
  if (!r.ok() || r.remaining() != 0) return corrupt("truncated or inconsistent");
  const std::int32_t phase = st.phase, next_sample = st.next_sample;
  const FillProgress& progress = st.progress;
  const std::vector<std::uint8_t>& state = st.state;
  if (phase < static_cast<std::int32_t>(RunPhase::kFilling) ||
      phase > static_cast<std::int32_t>(RunPhase::kFinished) || next_sample < 0 ||
      next_sample > total_samples_ || samples_.size() != static_cast<std::size_t>(next_sample))
    return corrupt("inconsistent counters");
  next_sample_ = next_sample;
  phase_ = static_cast<RunPhase>(phase);
  publishProgress(progress);
  switch (phase_) {
    case RunPhase::kFilling: {
      Result<BedFill> f = BedFill::load(spec_, state);
      if (!f.ok()) return f.error();
      fill_.emplace(std::move(f).value());
      break;
    }
    case RunPhase::kStirring:
    case RunPhase::kFinished: {
      double own_dt = st.own_dt;
      if (version == 1) {
        Result<World> w = World::deserialize(stir_scene_, state);
        if (!w.ok()) return w.error();
        const std::int64_t steps = w->stepCount() - stir_start_step_;
        // Version 1 did not store the step; the stirring so far tells it.
        own_dt = steps > 0 ? (w->time() - stir_start_time_s_) / static_cast<double>(steps) : dt_;
        adoptStepper(GuardedStepper(std::move(w).value(), stir_scene_, spec_.guard, steps));
      } else {
        Result<GuardedStepper> g = GuardedStepper::restore(stir_scene_, spec_.guard, state);
        if (!g.ok()) return g.error();
        adoptStepper(std::move(g).value());
      }
      // Resumed at another step: the events from here on are counted at
      // the new one, from the time this step stands at.
      if (std::abs(own_dt - dt_) > 1e-9 * dt_) {
        const double at = base_time_s_ + static_cast<double>(stirStep() - base_step_) * own_dt;
        if (Status s = stepper_->setOwnTimeStep(dt_); !s.ok())
          return Error{Error::Kind::kInvalidArgument, "resume: " + s.error().message};
        base_step_ = stirStep();
        base_time_s_ = at;
        step_changes_.push_back(StepChange{at, own_dt, dt_});
      } else if (version >= 2 && own_dt != dt_) {
        // Equal to round-off: the stored step is the run's.
        dt_ = own_dt;
      }
      break;
    }
  }
  return okStatus();
}

}  // namespace

const World* runWorld(const MixingRun& run) {
  const auto* impl = dynamic_cast<const MixingRunImpl*>(&run);
  return impl ? &impl->world() : nullptr;
}

GuardedStepper* runStepper(MixingRun& run) {
  auto* impl = dynamic_cast<MixingRunImpl*>(&run);
  return impl ? impl->stepper() : nullptr;
}

Result<std::unique_ptr<MixingRun>> MixingRun::create(const MixingSpec& spec) {
  if (Status s = validate(spec); !s.ok()) return s.error();
  auto run = std::make_unique<MixingRunImpl>(spec);
  if (Status s = run->initFill(); !s.ok()) return s.error();
  return std::unique_ptr<MixingRun>(std::move(run));
}

Result<std::unique_ptr<MixingRun>> MixingRun::restore(const MixingSpec& spec,
                                                      const std::vector<std::uint8_t>& checkpoint) {
  if (Status s = validate(spec); !s.ok()) return s.error();
  auto run = std::make_unique<MixingRunImpl>(spec);
  if (Status s = run->initFromCheckpoint(checkpoint); !s.ok()) return s.error();
  return std::unique_ptr<MixingRun>(std::move(run));
}

Result<std::unique_ptr<MixingRun>> createMixingRunFromBed(const MixingSpec& spec,
                                                          const std::vector<std::uint8_t>& bed) {
  if (Status s = validate(spec); !s.ok()) return s.error();
  auto run = std::make_unique<MixingRunImpl>(spec);
  if (Status s = run->initFromBed(bed); !s.ok()) return s.error();
  return std::unique_ptr<MixingRun>(std::move(run));
}

}  // namespace ustir::core
