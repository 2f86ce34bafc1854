#include "server/translate.h"

#include <google/protobuf/util/time_util.h>

#include <algorithm>
#include <utility>

namespace ustir::server {

using google::protobuf::util::TimeUtil;

grpc::Status toGrpcStatus(const core::Error& error) {
  switch (error.kind) {
    case core::Error::Kind::kInvalidArgument:
      return {grpc::StatusCode::INVALID_ARGUMENT, error.message};
    case core::Error::Kind::kPhysics:
      return {grpc::StatusCode::FAILED_PRECONDITION, error.message};
    case core::Error::Kind::kCancelled:
      return {grpc::StatusCode::UNAVAILABLE, error.message};
    case core::Error::Kind::kInternal:
      return {grpc::StatusCode::INTERNAL, error.message};
  }
  return {grpc::StatusCode::UNKNOWN, error.message};
}

// --- JobSpec -> MixingSpec ---------------------------------------------------

// Copies a proto3 optional scalar over the default only when it is set.
#define USTIR_TAKE(from, to, field) \
  if ((from).has_##field()) (to).field = (from).field()

namespace {

void take(const v1::Material& from, core::Material& to) {
  USTIR_TAKE(from, to, density_kg_m3);
  USTIR_TAKE(from, to, poisson);
  USTIR_TAKE(from, to, shear_modulus_pa);
}

void take(const v1::ContactParams& from, core::ContactParams& to) {
  USTIR_TAKE(from, to, restitution);
  USTIR_TAKE(from, to, static_friction);
  USTIR_TAKE(from, to, rolling_friction);
}

void take(const v1::TankGeometry& from, core::TankGeometry& to) {
  USTIR_TAKE(from, to, tank_radius_m);
  USTIR_TAKE(from, to, tank_height_m);
  USTIR_TAKE(from, to, tank_length_m);
  USTIR_TAKE(from, to, lid);
  USTIR_TAKE(from, to, shaft_radius_m);
  USTIR_TAKE(from, to, shaft_z_min_m);
  USTIR_TAKE(from, to, shaft_z_max_m);
  USTIR_TAKE(from, to, blade_count);
  USTIR_TAKE(from, to, blade_reach_m);
  USTIR_TAKE(from, to, blade_arc_radius_m);
  USTIR_TAKE(from, to, blade_width_m);
  USTIR_TAKE(from, to, blade_thickness_m);
  USTIR_TAKE(from, to, blade_first_z_m);
  USTIR_TAKE(from, to, blade_pitch_m);
  USTIR_TAKE(from, to, blade_stagger_deg);
}

void take(const v1::AnalysisSpec& from, core::AnalysisSpec& to) {
  USTIR_TAKE(from, to, grid_nx);
  USTIR_TAKE(from, to, grid_ny);
  USTIR_TAKE(from, to, cell_dx_m);
  USTIR_TAKE(from, to, cell_dy_m);
  USTIR_TAKE(from, to, cell_dz_m);
  USTIR_TAKE(from, to, grid_x_min_m);
  USTIR_TAKE(from, to, grid_y_min_m);
  USTIR_TAKE(from, to, slab_center_z_m);
  USTIR_TAKE(from, to, samples_per_revolution);
  // Repeated fields: the MixingSpec defaults are empty lists, so "unset"
  // and "empty" coincide.
  to.trajectory_particles.assign(from.trajectory_particles().begin(),
                                 from.trajectory_particles().end());
  USTIR_TAKE(from, to, trajectory_random_count);
  USTIR_TAKE(from, to, trajectory_interval_s);
  to.velocity_field_angles_deg.assign(from.velocity_field_angles_deg().begin(),
                                      from.velocity_field_angles_deg().end());
  to.snapshot_revolutions.assign(from.snapshot_revolutions().begin(),
                                 from.snapshot_revolutions().end());
}

}  // namespace

core::Result<core::MixingSpec> toMixingSpec(const v1::JobSpec& in) {
  core::MixingSpec out;
  take(in.tank(), out.tank);
  USTIR_TAKE(in, out, particle_count);
  USTIR_TAKE(in, out, semi_axis_long_m);
  USTIR_TAKE(in, out, semi_axis_short_m);
  // An open proto3 enum can carry any number: reject unknown ones first, so
  // the switch below stays exhaustive without a default.
  if (!v1::ShapeKind_IsValid(in.shape().kind())) {
    return core::invalidArgument("shape.kind: unknown value " + std::to_string(in.shape().kind()));
  }
  switch (in.shape().kind()) {
    case v1::SHAPE_KIND_UNSPECIFIED:
      break;
    case v1::SHAPE_KIND_SPHERE:
      out.shape.kind = core::ShapeKind::kSphere;
      break;
    case v1::SHAPE_KIND_MULTISPHERE:
      out.shape.kind = core::ShapeKind::kMultisphere;
      break;
    case v1::SHAPE_KIND_ELLIPSOID:
      out.shape.kind = core::ShapeKind::kEllipsoid;
      break;
    case v1::ShapeKind_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::ShapeKind_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  if (in.shape().has_spheres()) out.shape.spheres = in.shape().spheres();
  take(in.particle_material(), out.particle_material);
  take(in.wall_material(), out.wall_material);
  take(in.particle_particle(), out.particle_particle);
  take(in.particle_wall(), out.particle_wall);
  USTIR_TAKE(in, out, rpm);
  USTIR_TAKE(in, out, revolutions);
  USTIR_TAKE(in, out, time_step_s);
  USTIR_TAKE(in, out, rayleigh_fraction);
  USTIR_TAKE(in, out, seed);
  if (!v1::FillMode_IsValid(in.fill())) {
    return core::invalidArgument("fill: unknown value " + std::to_string(in.fill()));
  }
  switch (in.fill()) {
    case v1::FILL_MODE_UNSPECIFIED:
      break;
    case v1::FILL_MODE_LAYERED:
      out.fill = core::FillMode::kLayered;
      break;
    case v1::FILL_MODE_ALL_AT_ONCE:
      out.fill = core::FillMode::kAllAtOnce;
      break;
    case v1::FillMode_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::FillMode_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  take(in.analysis(), out.analysis);
  return out;
}

#undef USTIR_TAKE

std::string encodeSpec(const v1::JobSpec& spec) {
  return spec.SerializeAsString();
}

core::Result<core::MixingSpec> decodeSpec(const std::string& bytes) {
  v1::JobSpec spec;
  if (!spec.ParseFromString(bytes)) {
    return core::Error{core::Error::Kind::kInternal, "stored JobSpec does not parse"};
  }
  return toMixingSpec(spec);
}

// --- states ------------------------------------------------------------------

v1::JobState toProto(storage::JobStatus status) {
  switch (status) {
    case storage::JobStatus::kQueued:
      return v1::JOB_STATE_QUEUED;
    case storage::JobStatus::kRunning:
      return v1::JOB_STATE_RUNNING;
    case storage::JobStatus::kDone:
      return v1::JOB_STATE_DONE;
    case storage::JobStatus::kFailed:
      return v1::JOB_STATE_FAILED;
    case storage::JobStatus::kCancelled:
      return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

std::optional<storage::JobStatus> toStatus(v1::JobState state) {
  switch (state) {
    case v1::JOB_STATE_QUEUED:
      return storage::JobStatus::kQueued;
    case v1::JOB_STATE_RUNNING:
      return storage::JobStatus::kRunning;
    case v1::JOB_STATE_DONE:
      return storage::JobStatus::kDone;
    case v1::JOB_STATE_FAILED:
      return storage::JobStatus::kFailed;
    case v1::JOB_STATE_CANCELLED:
      return storage::JobStatus::kCancelled;
    case v1::JOB_STATE_UNSPECIFIED:
    case v1::JobState_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::JobState_INT_MAX_SENTINEL_DO_NOT_USE_:
      return std::nullopt;
  }
  return std::nullopt;
}

// --- records -> proto ----------------------------------------------------------

void setTime(std::int64_t ms, google::protobuf::Timestamp* out) {
  *out = TimeUtil::MillisecondsToTimestamp(ms);
}

v1::Job toProto(const storage::JobRecord& r) {
  v1::Job job;
  job.set_id(r.id);
  job.set_state(toProto(r.status));
  // Stored by encodeSpec; a spec that no longer parses shows as empty.
  (void)job.mutable_spec()->ParseFromString(r.spec);
  setTime(r.created_ms, job.mutable_created());
  if (r.started_ms) setTime(r.started_ms, job.mutable_started());
  if (r.finished_ms) setTime(r.finished_ms, job.mutable_finished());
  job.set_error(r.error);
  job.set_samples_done(r.samples_done);
  job.set_total_samples(r.total_samples);
  if (r.last_sample) *job.mutable_last_sample() = toProto(*r.last_sample);
  job.set_resume_count(r.resume_count);
  job.set_rpm(r.rpm);
  job.set_study_id(r.study_id);
  job.set_worker(r.worker);
  return job;
}

namespace {
// core::Sample and storage::SampleRecord carry the same fields.
template <typename S>
v1::Sample sampleToProto(const S& s) {
  v1::Sample out;
  out.set_index(s.index);
  out.set_revolution(s.revolution);
  out.set_sim_time_s(s.sim_time_s);
  out.set_separation_index(s.separation_index);
  out.set_lacey_index(s.lacey_index);
  out.set_particles_in_slab(s.particles_in_slab);
  out.set_particles_lost(s.particles_lost);
  out.set_wall_time_s(s.wall_time_s);
  out.set_recoveries(s.recoveries);
  out.set_max_overlap_fraction(s.max_overlap_fraction);
  out.set_pinches(s.pinches);
  return out;
}
}  // namespace

v1::Sample toProto(const core::Sample& s) {
  return sampleToProto(s);
}
v1::Sample toProto(const storage::SampleRecord& s) {
  return sampleToProto(s);
}

v1::JobEvent toProto(const JobEvent& e) {
  v1::JobEvent out;
  out.set_job_id(e.job_id);
  setTime(e.time_ms, out.mutable_time());
  if (const auto* st = std::get_if<StateEvent>(&e.body)) {
    out.mutable_state()->set_state(toProto(st->status));
    out.mutable_state()->set_error(st->error);
  } else if (const auto* s = std::get_if<SampleEvent>(&e.body)) {
    *out.mutable_sample()->mutable_sample() = toProto(s->sample);
    out.mutable_sample()->set_total_samples(s->total_samples);
    out.mutable_sample()->set_eta_s(s->eta_s);
  } else if (const auto* f = std::get_if<FillEvent>(&e.body)) {
    out.mutable_fill()->set_particles_poured(f->fill.particles_poured);
    out.mutable_fill()->set_kinetic_energy_j(f->fill.kinetic_energy_j);
    out.mutable_fill()->set_sim_time_s(f->fill.sim_time_s);
  }
  return out;
}

v1::Trajectory toProto(const storage::TrajectoryRecord& t) {
  v1::Trajectory out;
  out.set_particle(t.particle);
  for (const auto& p : t.points) {
    auto* q = out.add_points();
    q->set_t_s(p.t_s);
    q->set_x_m(p.x_m);
    q->set_y_m(p.y_m);
    q->set_z_m(p.z_m);
  }
  return out;
}

v1::VelocityField toProto(const storage::VelocityFieldRecord& f) {
  v1::VelocityField out;
  out.set_revolution(f.revolution);
  out.set_shaft_angle_deg(f.shaft_angle_deg);
  out.set_nx(f.nx);
  out.set_ny(f.ny);
  out.set_x_min_m(f.x_min_m);
  out.set_y_min_m(f.y_min_m);
  out.set_dx_m(f.dx_m);
  out.set_dy_m(f.dy_m);
  out.mutable_vx_m_s()->Add(f.vx_m_s.begin(), f.vx_m_s.end());
  out.mutable_vy_m_s()->Add(f.vy_m_s.begin(), f.vy_m_s.end());
  out.mutable_count()->Add(f.count.begin(), f.count.end());
  return out;
}

v1::Snapshot toProto(const storage::SnapshotRecord& s) {
  v1::Snapshot out;
  out.set_revolution(s.revolution);
  out.set_vtk(s.vtk);
  return out;
}

v1::FitCoefficients toProto(const storage::FitRecord& f) {
  v1::FitCoefficients out;
  out.set_s0(f.s0);
  out.set_a(f.a);
  out.set_b(f.b);
  out.set_s0_se(f.s0_se);
  out.set_a_se(f.a_se);
  out.set_b_se(f.b_se);
  out.set_r_squared(f.r_squared);
  return out;
}

v1::MeanSd toProto(const core::analysis::MeanSd& value) {
  v1::MeanSd out;
  out.set_mean(value.mean);
  out.set_sd(value.sd);
  return out;
}

storage::FitRecord toRecord(std::int64_t job_id, const core::analysis::ExponentialFit& fit) {
  storage::FitRecord r;
  r.job_id = job_id;
  r.sample_count = fit.points;
  r.s0 = fit.s0;
  r.a = fit.a;
  r.b = fit.b;
  r.s0_se = fit.s0_se;
  r.a_se = fit.a_se;
  r.b_se = fit.b_se;
  r.r_squared = fit.r_squared;
  return r;
}

core::analysis::ExponentialFit toFit(const storage::FitRecord& r) {
  core::analysis::ExponentialFit fit;
  fit.s0 = r.s0;
  fit.a = r.a;
  fit.b = r.b;
  fit.s0_se = r.s0_se;
  fit.a_se = r.a_se;
  fit.b_se = r.b_se;
  fit.r_squared = r.r_squared;
  fit.points = r.sample_count;
  return fit;
}

v1::RunFit toProto(const storage::JobRecord& record, const core::analysis::ExponentialFit& fit) {
  v1::RunFit out;
  out.set_job_id(record.id);
  out.set_rpm(record.rpm);
  out.set_sample_count(fit.points);
  *out.mutable_fit() = toProto(toRecord(record.id, fit));
  return out;
}

// --- core <-> records ------------------------------------------------------------

storage::SampleRecord toRecord(std::int64_t job_id, const core::Sample& s,
                               std::int64_t recorded_ms) {
  storage::SampleRecord r;
  r.job_id = job_id;
  r.index = s.index;
  r.revolution = s.revolution;
  r.sim_time_s = s.sim_time_s;
  r.separation_index = s.separation_index;
  r.lacey_index = s.lacey_index;
  r.particles_in_slab = s.particles_in_slab;
  r.particles_lost = s.particles_lost;
  r.wall_time_s = s.wall_time_s;
  r.recorded_ms = recorded_ms;
  r.recoveries = s.recoveries;
  r.max_overlap_fraction = s.max_overlap_fraction;
  r.pinches = s.pinches;
  return r;
}

core::Sample toSample(const storage::SampleRecord& r) {
  core::Sample s;
  s.index = r.index;
  s.revolution = r.revolution;
  s.sim_time_s = r.sim_time_s;
  s.separation_index = r.separation_index;
  s.lacey_index = r.lacey_index;
  s.particles_in_slab = r.particles_in_slab;
  s.particles_lost = r.particles_lost;
  s.wall_time_s = r.wall_time_s;
  s.recoveries = r.recoveries;
  s.max_overlap_fraction = r.max_overlap_fraction;
  s.pinches = r.pinches;
  return s;
}

std::vector<storage::StepRecord> stepHistoryOf(const core::MixingRun& run) {
  std::vector<storage::StepRecord> out;
  for (const core::FineStretch& f : run.fineStretches()) {
    storage::StepRecord r;
    r.kind = storage::StepRecord::Kind::kFiner;
    r.start_s = f.start_s;
    r.end_s = f.end_s;
    r.time_step_s = f.time_step_s;
    r.previous_step_s = f.own_step_s;
    r.fault_time_s = f.fault_time_s;
    r.reason = f.reason;
    out.push_back(std::move(r));
  }
  for (const core::StepChange& c : run.stepChanges()) {
    storage::StepRecord r;
    r.kind = storage::StepRecord::Kind::kResumed;
    r.start_s = r.end_s = c.at_s;
    r.time_step_s = c.to_s;
    r.previous_step_s = c.from_s;
    out.push_back(std::move(r));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.start_s < b.start_s; });
  return out;
}

v1::StepStretch toProto(const storage::StepRecord& r) {
  v1::StepStretch out;
  out.set_kind(r.kind == storage::StepRecord::Kind::kFiner ? v1::StepStretch::FINER
                                                           : v1::StepStretch::RESUMED);
  out.set_start_s(r.start_s);
  out.set_end_s(r.end_s);
  out.set_time_step_s(r.time_step_s);
  out.set_previous_step_s(r.previous_step_s);
  out.set_fault_time_s(r.fault_time_s);
  out.set_reason(r.reason);
  return out;
}

std::vector<storage::TrajectoryRecord> toRecords(const std::vector<core::Trajectory>& ts) {
  std::vector<storage::TrajectoryRecord> out;
  out.reserve(ts.size());
  for (const auto& t : ts) {
    storage::TrajectoryRecord r;
    r.particle = t.particle;
    r.points.reserve(t.points.size());
    for (const auto& p : t.points) r.points.push_back({p.t_s, p.x_m, p.y_m, p.z_m});
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<storage::VelocityFieldRecord> toRecords(const std::vector<core::VelocityField>& fs) {
  std::vector<storage::VelocityFieldRecord> out;
  out.reserve(fs.size());
  for (const auto& f : fs) {
    out.push_back({f.revolution, f.shaft_angle_deg, f.nx, f.ny, f.x_min_m, f.y_min_m, f.dx_m,
                   f.dy_m, f.vx_m_s, f.vy_m_s, f.count});
  }
  return out;
}

// --- plots -------------------------------------------------------------------

core::Result<plot::ImageFormat> toPlotFormat(v1::ImageFormat format) {
  if (!v1::ImageFormat_IsValid(format)) {
    return core::invalidArgument("format: unknown value " + std::to_string(format));
  }
  switch (format) {
    case v1::IMAGE_FORMAT_UNSPECIFIED:
    case v1::IMAGE_FORMAT_SVG:
      return plot::ImageFormat::kSvg;
    case v1::IMAGE_FORMAT_PNG:
      return plot::ImageFormat::kPng;
    case v1::ImageFormat_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::ImageFormat_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  return core::invalidArgument("format: unknown value " + std::to_string(format));
}

const char* mimeType(plot::ImageFormat format) {
  switch (format) {
    case plot::ImageFormat::kSvg:
      return "image/svg+xml";
    case plot::ImageFormat::kPng:
      return "image/png";
  }
  return "application/octet-stream";
}

const char* fileExtension(plot::ImageFormat format) {
  switch (format) {
    case plot::ImageFormat::kSvg:
      return ".svg";
    case plot::ImageFormat::kPng:
      return ".png";
  }
  return "";
}

plot::SeparationSeries toSeparationSeries(
    std::string label, const std::vector<storage::SampleRecord>& samples,
    const std::optional<core::analysis::ExponentialFit>& fit) {
  plot::SeparationSeries series;
  series.label = std::move(label);
  series.revolutions.reserve(samples.size());
  series.separation_index.reserve(samples.size());
  for (const auto& s : samples) {
    series.revolutions.push_back(s.revolution);
    series.separation_index.push_back(s.separation_index);
  }
  series.fit = fit;
  return series;
}

storage::CrossSectionRecord toRecord(double revolution,
                                     const std::vector<core::analysis::ProjectedEllipse>& bed) {
  storage::CrossSectionRecord r;
  r.revolution = revolution;
  r.ellipses.reserve(bed.size());
  for (const auto& e : bed)
    r.ellipses.push_back({e.cx_m, e.cy_m, e.semi_major_m, e.semi_minor_m, e.angle_rad, e.layer});
  return r;
}

std::vector<core::analysis::ProjectedEllipse> toEllipses(const storage::CrossSectionRecord& r) {
  std::vector<core::analysis::ProjectedEllipse> out;
  out.reserve(r.ellipses.size());
  for (const auto& e : r.ellipses)
    out.push_back({e.cx_m, e.cy_m, e.semi_major_m, e.semi_minor_m, e.angle_rad, e.layer});
  return out;
}

core::analysis::VelocityField toField(const storage::VelocityFieldRecord& r) {
  core::analysis::VelocityField f;
  f.nx = r.nx;
  f.ny = r.ny;
  f.x_min_m = r.x_min_m;
  f.y_min_m = r.y_min_m;
  f.dx_m = r.dx_m;
  f.dy_m = r.dy_m;
  f.vx_m_s = r.vx_m_s;
  f.vy_m_s = r.vy_m_s;
  f.count = r.count;
  return f;
}

}  // namespace ustir::server
