#include "server/service_impl.h"

#include <algorithm>
#include <charconv>
#include <string>

#include "core/analysis/exponential_fit.h"
#include "server/translate.h"

namespace ustir::server {

namespace {

grpc::Status notFound(std::int64_t id) {
  return {grpc::StatusCode::NOT_FOUND, "no job " + std::to_string(id)};
}

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 1000;

}  // namespace

grpc::Status submitJobImpl(JobManager& jobs, const v1::JobSpec& spec, v1::Job* out) {
  auto mixing = toMixingSpec(spec);
  if (!mixing.ok()) return toGrpcStatus(mixing.error());
  auto id = jobs.submit(*mixing, encodeSpec(spec));
  if (!id.ok()) return toGrpcStatus(id.error());
  auto record = jobs.store().job(*id);
  if (!record) return notFound(*id);
  *out = toProto(*record);
  return grpc::Status::OK;
}

grpc::Status getJobImpl(JobManager& jobs, const v1::JobId& id, v1::Job* out) {
  auto record = jobs.store().job(id.id());
  if (!record) return notFound(id.id());
  *out = toProto(*record);
  return grpc::Status::OK;
}

grpc::Status listJobsImpl(JobManager& jobs, const v1::ListJobsRequest& request,
                          v1::ListJobsResponse* out) {
  storage::JobFilter filter;
  filter.status = toStatus(request.state());
  if (request.has_rpm()) filter.rpm = request.rpm();
  if (request.page_size() < 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "page_size must be >= 0"};
  }
  const int page =
      request.page_size() == 0 ? kDefaultPageSize : std::min(request.page_size(), kMaxPageSize);
  // The page token is the last id of the previous page (keyset paging: stable
  // while jobs are being added).
  if (!request.page_token().empty()) {
    const std::string& token = request.page_token();
    const auto [end, ec] =
        std::from_chars(token.data(), token.data() + token.size(), filter.after_id);
    if (ec != std::errc() || end != token.data() + token.size() || filter.after_id < 0) {
      return {grpc::StatusCode::INVALID_ARGUMENT, "page_token '" + token + "' is not valid"};
    }
  }
  filter.limit = page + 1;  // one more tells whether there is a next page
  auto rows = jobs.store().listJobs(filter);
  const bool more = static_cast<int>(rows.size()) > page;
  if (more) rows.resize(static_cast<std::size_t>(page));
  for (const auto& r : rows) *out->add_jobs() = toProto(r);
  if (more) out->set_next_page_token(std::to_string(rows.back().id));
  return grpc::Status::OK;
}

grpc::Status cancelJobImpl(JobManager& jobs, const v1::JobId& id, v1::Job* out) {
  switch (jobs.cancel(id.id())) {
    case CancelOutcome::kNotFound:
      return notFound(id.id());
    case CancelOutcome::kCancelled:
    case CancelOutcome::kCancelling:
    case CancelOutcome::kAlreadyFinished:
      break;
  }
  return getJobImpl(jobs, id, out);
}

grpc::Status fitJobsImpl(JobManager& jobs, const v1::FitJobsRequest& request,
                         v1::FitJobsResponse* out) {
  if (request.ids().empty()) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "ids: give at least one job id"};
  }
  std::vector<core::analysis::ExponentialFit> fits;
  for (const std::int64_t id : request.ids()) {
    const auto record = jobs.store().job(id);
    if (!record) return notFound(id);
    const auto samples = jobs.store().samples(id);
    // A finished run's fit is stored once and reused while its samples stand.
    auto cached = jobs.store().fit(id);
    core::analysis::ExponentialFit fit;
    if (cached && cached->sample_count == static_cast<int>(samples.size()) &&
        record->status == storage::JobStatus::kDone) {
      fit = toFit(*cached);
    } else {
      std::vector<double> n, s;
      for (const auto& sample : samples) {
        n.push_back(sample.revolution);
        s.push_back(sample.separation_index);
      }
      auto result = core::analysis::fitExponentialDecay(n, s);
      if (!result.ok()) {
        core::Error e = result.error();
        e.message = "job " + std::to_string(id) + ": " + e.message;
        return toGrpcStatus(e);
      }
      fit = *result;
      if (record->status == storage::JobStatus::kDone) {
        storage::FitRecord r = toRecord(id, fit);
        r.fitted_ms = nowMs();
        jobs.store().saveFit(r);
      }
    }
    auto* run = out->add_runs();
    run->set_job_id(id);
    run->set_rpm(record->rpm);
    run->set_sample_count(fit.points);
    *run->mutable_fit() = toProto(toRecord(id, fit));
    fits.push_back(fit);
  }
  // Eq. (11) needs two runs at least; with one the pooled fields stay unset.
  if (fits.size() >= 2) {
    auto pooled = core::analysis::poolFits(fits);
    if (!pooled.ok()) return toGrpcStatus(pooled.error());
    *out->mutable_s0() = toProto(pooled->s0);
    *out->mutable_a() = toProto(pooled->a);
    *out->mutable_b() = toProto(pooled->b);
  }
  return grpc::Status::OK;
}

grpc::Status getSamplesImpl(JobManager& jobs, const v1::JobId& id, v1::SamplesResponse* out) {
  if (!jobs.store().job(id.id())) return notFound(id.id());
  for (const auto& s : jobs.store().samples(id.id())) *out->add_samples() = toProto(s);
  return grpc::Status::OK;
}

grpc::Status getTrajectoriesImpl(JobManager& jobs, const v1::JobId& id,
                                 v1::TrajectoriesResponse* out) {
  if (!jobs.store().job(id.id())) return notFound(id.id());
  for (const auto& t : jobs.store().trajectories(id.id())) *out->add_trajectories() = toProto(t);
  return grpc::Status::OK;
}

grpc::Status getVelocityFieldsImpl(JobManager& jobs, const v1::JobId& id,
                                   v1::VelocityFieldsResponse* out) {
  if (!jobs.store().job(id.id())) return notFound(id.id());
  for (const auto& f : jobs.store().velocityFields(id.id())) *out->add_fields() = toProto(f);
  return grpc::Status::OK;
}

grpc::Status getSnapshotsImpl(JobManager& jobs, const v1::JobId& id,
                              std::vector<v1::Snapshot>* out) {
  if (!jobs.store().job(id.id())) return notFound(id.id());
  for (const auto& s : jobs.store().snapshots(id.id())) out->push_back(toProto(s));
  return grpc::Status::OK;
}

}  // namespace ustir::server
