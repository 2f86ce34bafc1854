// The worker protocol's messages (ustir/v1/worker.proto) to and from the
// records of lease.h, both ways: the daemon's WorkerService reads what an
// ustir-worker's RemoteChannel writes. Every double crosses as itself, so a
// sample stored from a remote worker has the bits a local worker stores.
#pragma once

#include "server/lease.h"
#include "ustir/v1/worker.grpc.pb.h"

namespace ustir::server {

v1::LeaseRef toProto(const Lease& lease);
v1::LeaseResponse toProto(const Lease& lease, bool granted);
Lease fromProto(const v1::LeaseResponse& response);
Lease leaseOf(const v1::LeaseRef& ref);  // job id and generation only

v1::LeaseReply::Action toProto(LeaseAnswer answer);
LeaseAnswer fromProto(v1::LeaseReply::Action action);

v1::WorkerIdentity toProto(const WorkerInfo& worker);
WorkerInfo fromProto(const v1::WorkerIdentity& worker);
v1::WorkerInfo toProto(const WorkerStatus& status);

storage::SampleRecord fromProto(const v1::Sample& sample);
storage::StepRecord fromProto(const v1::StepStretch& stretch);
storage::TrajectoryRecord fromProto(const v1::Trajectory& trajectory);
storage::VelocityFieldRecord fromProto(const v1::VelocityField& field);
storage::SnapshotRecord fromProto(const v1::Snapshot& snapshot);
v1::CrossSection toProto(const storage::CrossSectionRecord& section);
storage::CrossSectionRecord fromProto(const v1::CrossSection& section);
v1::FillProgress toProto(const core::FillProgress& progress);
core::FillProgress fromProto(const v1::FillProgress& progress);

v1::SampleReport toProto(const Lease& lease, const SampleReport& report);
SampleReport fromProto(const v1::SampleReport& report);
v1::FinishReport toProto(const Lease& lease, const FinishReport& report);
// Fails (nullopt) on a state that does not end a job.
std::optional<FinishReport> fromProto(const v1::FinishReport& report);

}  // namespace ustir::server
