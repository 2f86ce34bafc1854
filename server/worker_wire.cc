#include "server/worker_wire.h"

#include "server/translate.h"

namespace ustir::server {

namespace {

std::vector<std::uint8_t> bytesOf(const std::string& s) {
  return {s.begin(), s.end()};
}

std::string stringOf(const std::vector<std::uint8_t>& b) {
  return {b.begin(), b.end()};
}

}  // namespace

v1::LeaseRef toProto(const Lease& lease) {
  v1::LeaseRef out;
  out.set_job_id(lease.job_id);
  out.set_generation(lease.generation);
  return out;
}

Lease leaseOf(const v1::LeaseRef& ref) {
  Lease lease;
  lease.job_id = ref.job_id();
  lease.generation = ref.generation();
  return lease;
}

v1::LeaseResponse toProto(const Lease& lease, bool granted) {
  v1::LeaseResponse out;
  out.set_granted(granted);
  if (!granted) return out;
  *out.mutable_lease() = toProto(lease);
  out.set_spec(lease.spec);
  out.set_checkpoint(stringOf(lease.checkpoint));
  out.set_bed(stringOf(lease.bed));
  out.set_pours_bed(lease.pours_bed);
  out.set_heartbeat_interval_ms(static_cast<std::int32_t>(lease.heartbeat_interval.count()));
  out.set_lease_timeout_ms(static_cast<std::int32_t>(lease.lease_timeout.count()));
  return out;
}

Lease fromProto(const v1::LeaseResponse& r) {
  Lease lease = leaseOf(r.lease());
  lease.spec = r.spec();
  lease.checkpoint = bytesOf(r.checkpoint());
  lease.bed = bytesOf(r.bed());
  lease.pours_bed = r.pours_bed();
  lease.heartbeat_interval = std::chrono::milliseconds(std::max(50, r.heartbeat_interval_ms()));
  lease.lease_timeout = std::chrono::milliseconds(std::max(100, r.lease_timeout_ms()));
  return lease;
}

v1::LeaseReply::Action toProto(LeaseAnswer answer) {
  switch (answer) {
    case LeaseAnswer::kGo:
      return v1::LeaseReply::GO;
    case LeaseAnswer::kCancel:
      return v1::LeaseReply::CANCEL;
    case LeaseAnswer::kHandBack:
      return v1::LeaseReply::HAND_BACK;
    case LeaseAnswer::kLost:
      return v1::LeaseReply::LOST;
  }
  return v1::LeaseReply::LOST;
}

LeaseAnswer fromProto(v1::LeaseReply::Action action) {
  // An action this build does not know is taken as LOST: stop, store nothing.
  if (action == v1::LeaseReply::GO) return LeaseAnswer::kGo;
  if (action == v1::LeaseReply::CANCEL) return LeaseAnswer::kCancel;
  if (action == v1::LeaseReply::HAND_BACK) return LeaseAnswer::kHandBack;
  return LeaseAnswer::kLost;
}

v1::WorkerIdentity toProto(const WorkerInfo& w) {
  v1::WorkerIdentity out;
  out.set_name(w.name);
  out.set_host(w.host);
  out.set_threads(w.threads);
  return out;
}

WorkerInfo fromProto(const v1::WorkerIdentity& w) {
  return {w.name(), w.host(), std::max(1, w.threads()), false};
}

v1::WorkerInfo toProto(const WorkerStatus& s) {
  v1::WorkerInfo out;
  *out.mutable_identity() = toProto(s.info);
  out.set_local(s.info.local);
  out.set_job_id(s.job_id);
  out.set_jobs_taken(s.jobs_taken);
  setTime(s.first_seen_ms, out.mutable_first_seen());
  setTime(s.last_heartbeat_ms, out.mutable_last_heartbeat());
  return out;
}

storage::SampleRecord fromProto(const v1::Sample& s) {
  storage::SampleRecord r;
  r.index = s.index();
  r.revolution = s.revolution();
  r.sim_time_s = s.sim_time_s();
  r.separation_index = s.separation_index();
  r.lacey_index = s.lacey_index();
  r.particles_in_slab = s.particles_in_slab();
  r.particles_lost = s.particles_lost();
  r.wall_time_s = s.wall_time_s();
  r.recoveries = s.recoveries();
  r.max_overlap_fraction = s.max_overlap_fraction();
  r.pinches = s.pinches();
  return r;
}

storage::StepRecord fromProto(const v1::StepStretch& s) {
  storage::StepRecord r;
  r.kind = s.kind() == v1::StepStretch::RESUMED ? storage::StepRecord::Kind::kResumed
                                                : storage::StepRecord::Kind::kFiner;
  r.start_s = s.start_s();
  r.end_s = s.end_s();
  r.time_step_s = s.time_step_s();
  r.previous_step_s = s.previous_step_s();
  r.fault_time_s = s.fault_time_s();
  r.reason = s.reason();
  return r;
}

storage::TrajectoryRecord fromProto(const v1::Trajectory& t) {
  storage::TrajectoryRecord r;
  r.particle = t.particle();
  r.points.reserve(static_cast<std::size_t>(t.points_size()));
  for (const auto& p : t.points()) r.points.push_back({p.t_s(), p.x_m(), p.y_m(), p.z_m()});
  return r;
}

storage::VelocityFieldRecord fromProto(const v1::VelocityField& f) {
  storage::VelocityFieldRecord r;
  r.revolution = f.revolution();
  r.shaft_angle_deg = f.shaft_angle_deg();
  r.nx = f.nx();
  r.ny = f.ny();
  r.x_min_m = f.x_min_m();
  r.y_min_m = f.y_min_m();
  r.dx_m = f.dx_m();
  r.dy_m = f.dy_m();
  r.vx_m_s.assign(f.vx_m_s().begin(), f.vx_m_s().end());
  r.vy_m_s.assign(f.vy_m_s().begin(), f.vy_m_s().end());
  r.count.assign(f.count().begin(), f.count().end());
  return r;
}

storage::SnapshotRecord fromProto(const v1::Snapshot& s) {
  return {s.revolution(), s.vtk()};
}

v1::CrossSection toProto(const storage::CrossSectionRecord& c) {
  v1::CrossSection out;
  out.set_revolution(c.revolution);
  for (const auto& e : c.ellipses) {
    auto* q = out.add_ellipses();
    q->set_cx_m(e.cx_m);
    q->set_cy_m(e.cy_m);
    q->set_semi_major_m(e.semi_major_m);
    q->set_semi_minor_m(e.semi_minor_m);
    q->set_angle_rad(e.angle_rad);
    q->set_layer(e.layer);
  }
  return out;
}

storage::CrossSectionRecord fromProto(const v1::CrossSection& c) {
  storage::CrossSectionRecord r;
  r.revolution = c.revolution();
  for (const auto& e : c.ellipses()) {
    r.ellipses.push_back(
        {e.cx_m(), e.cy_m(), e.semi_major_m(), e.semi_minor_m(), e.angle_rad(), e.layer()});
  }
  return r;
}

v1::FillProgress toProto(const core::FillProgress& p) {
  v1::FillProgress out;
  out.set_particles_poured(p.particles_poured);
  out.set_kinetic_energy_j(p.kinetic_energy_j);
  out.set_sim_time_s(p.sim_time_s);
  return out;
}

core::FillProgress fromProto(const v1::FillProgress& p) {
  return {p.particles_poured(), p.kinetic_energy_j(), p.sim_time_s()};
}

v1::SampleReport toProto(const Lease& lease, const SampleReport& r) {
  v1::SampleReport out;
  *out.mutable_lease() = toProto(lease);
  *out.mutable_sample() = toProto(r.sample);
  out.set_total_samples(r.total_samples);
  out.set_eta_s(r.eta_s);
  out.set_checkpoint(stringOf(r.checkpoint));
  for (const auto& s : r.step_history) *out.add_step_history() = toProto(s);
  if (r.cross_section) {
    *out.mutable_cross_section() = toProto(*r.cross_section);
  }
  if (r.snapshot) {
    *out.mutable_snapshot() = toProto(*r.snapshot);
  }
  return out;
}

SampleReport fromProto(const v1::SampleReport& r) {
  SampleReport out;
  out.sample = fromProto(r.sample());
  out.total_samples = r.total_samples();
  out.eta_s = r.eta_s();
  out.checkpoint = bytesOf(r.checkpoint());
  for (const auto& s : r.step_history()) out.step_history.push_back(fromProto(s));
  if (r.has_cross_section()) out.cross_section = fromProto(r.cross_section());
  if (r.has_snapshot()) out.snapshot = fromProto(r.snapshot());
  return out;
}

v1::FinishReport toProto(const Lease& lease, const FinishReport& r) {
  v1::FinishReport out;
  *out.mutable_lease() = toProto(lease);
  out.set_state(toProto(r.status));
  out.set_error(r.error);
  for (const auto& t : r.trajectories) *out.add_trajectories() = toProto(t);
  for (const auto& f : r.velocity_fields) *out.add_velocity_fields() = toProto(f);
  for (const auto& s : r.step_history) *out.add_step_history() = toProto(s);
  return out;
}

std::optional<FinishReport> fromProto(const v1::FinishReport& r) {
  const auto status = toStatus(r.state());
  if (!status || !storage::isTerminal(*status)) return std::nullopt;
  FinishReport out;
  out.status = *status;
  out.error = r.error();
  for (const auto& t : r.trajectories()) out.trajectories.push_back(fromProto(t));
  for (const auto& f : r.velocity_fields()) out.velocity_fields.push_back(fromProto(f));
  for (const auto& s : r.step_history()) out.step_history.push_back(fromProto(s));
  return out;
}

}  // namespace ustir::server
