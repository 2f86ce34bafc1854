// The one place where the wire (ustir.v1 protobuf) meets the core
// (MixingSpec, Sample, ...) and storage (records): every proto<->core and
// proto<->storage mapping, and the single core::Error -> grpc::Status
// translation.
#pragma once

#include <grpcpp/support/status.h>

#include <optional>
#include <string>
#include <vector>

#include "core/analysis/exponential_fit.h"
#include "core/common/result.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "plot/plot.h"
#include "server/event_log.h"
#include "storage/records.h"
#include "ustir/v1/jobs.pb.h"

namespace ustir::server {

// The only core::Error -> gRPC status mapping (kInvalidArgument ->
// INVALID_ARGUMENT, ...). Storage errors are mapped in service.cc's guard.
grpc::Status toGrpcStatus(const core::Error& error);

// JobSpec -> MixingSpec: every set field replaces the MixingSpec default.
// Fails (naming the field) only on an enum value this build does not know;
// the physics is checked by core::validate.
core::Result<core::MixingSpec> toMixingSpec(const v1::JobSpec& spec);

// What storage keeps of a spec (the serialized JobSpec) and back.
std::string encodeSpec(const v1::JobSpec& spec);
core::Result<core::MixingSpec> decodeSpec(const std::string& bytes);

v1::JobState toProto(storage::JobStatus status);
std::optional<storage::JobStatus> toStatus(v1::JobState state);  // nullopt for UNSPECIFIED

v1::Job toProto(const storage::JobRecord& record);
v1::Sample toProto(const core::Sample& sample);
v1::Sample toProto(const storage::SampleRecord& sample);
v1::JobEvent toProto(const JobEvent& event);
v1::Trajectory toProto(const storage::TrajectoryRecord& trajectory);
v1::VelocityField toProto(const storage::VelocityFieldRecord& field);
v1::Snapshot toProto(const storage::SnapshotRecord& snapshot);
v1::FitCoefficients toProto(const storage::FitRecord& fit);
v1::MeanSd toProto(const core::analysis::MeanSd& value);
// Milliseconds since the Unix epoch -> Timestamp.
void setTime(std::int64_t ms, google::protobuf::Timestamp* out);

storage::FitRecord toRecord(std::int64_t job_id, const core::analysis::ExponentialFit& fit);
core::analysis::ExponentialFit toFit(const storage::FitRecord& record);

// One run's fit in FitJobsResponse: its job, shaft speed and coefficients.
v1::RunFit toProto(const storage::JobRecord& record, const core::analysis::ExponentialFit& fit);

// What a run produces -> what storage keeps, and back. recorded_ms is when
// the sample was taken (the core's Sample has no wall-clock time).
// The run's finer stretches and step changes, in time order.
std::vector<storage::StepRecord> stepHistoryOf(const core::MixingRun& run);
v1::StepStretch toProto(const storage::StepRecord& record);
storage::SampleRecord toRecord(std::int64_t job_id, const core::Sample& sample,
                               std::int64_t recorded_ms);
core::Sample toSample(const storage::SampleRecord& record);
std::vector<storage::TrajectoryRecord> toRecords(const std::vector<core::Trajectory>& trajectories);
std::vector<storage::VelocityFieldRecord> toRecords(const std::vector<core::VelocityField>& fields);
storage::CrossSectionRecord toRecord(double revolution,
                                     const std::vector<core::analysis::ProjectedEllipse>& bed);
std::vector<core::analysis::ProjectedEllipse> toEllipses(const storage::CrossSectionRecord& r);
core::analysis::VelocityField toField(const storage::VelocityFieldRecord& r);

// RenderPlotRequest.format -> the plot library's format (UNSPECIFIED = SVG);
// fails naming the field on a value this build does not know.
core::Result<plot::ImageFormat> toPlotFormat(v1::ImageFormat format);
const char* mimeType(plot::ImageFormat format);       // "image/svg+xml", "image/png"
const char* fileExtension(plot::ImageFormat format);  // ".svg", ".png"

// Stored samples (and their fit, when there is one) -> one S(N) series.
plot::SeparationSeries toSeparationSeries(std::string label,
                                          const std::vector<storage::SampleRecord>& samples,
                                          const std::optional<core::analysis::ExponentialFit>& fit);

}  // namespace ustir::server
