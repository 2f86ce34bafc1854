#include "server/service_impl.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <utility>

#include "core/analysis/exponential_fit.h"
#include "plot/plot.h"
#include "server/translate.h"

namespace ustir::server {

namespace {

grpc::Status notFound(std::int64_t id) {
  return {grpc::StatusCode::NOT_FOUND, "no job " + std::to_string(id)};
}

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 1000;

// Fit of eq. (10) to one job's samples. A finished run's fit is stored once
// and reused while its samples stand.
core::Result<core::analysis::ExponentialFit> fitRun(
    JobManager& jobs, const storage::JobRecord& record,
    const std::vector<storage::SampleRecord>& samples) {
  const auto cached = jobs.store().fit(record.id);
  if (cached && cached->sample_count == static_cast<int>(samples.size()) &&
      record.status == storage::JobStatus::kDone) {
    return toFit(*cached);
  }
  std::vector<double> n, s;
  for (const auto& sample : samples) {
    n.push_back(sample.revolution);
    s.push_back(sample.separation_index);
  }
  auto result = core::analysis::fitExponentialDecay(n, s);
  if (!result.ok()) return result;
  if (record.status == storage::JobStatus::kDone) {
    storage::FitRecord r = toRecord(record.id, *result);
    r.fitted_ms = nowMs();
    jobs.store().saveFit(r);
  }
  return result;
}

// A fresh directory under $TMPDIR, removed with its contents on scope exit:
// ustir::plot writes to a path, and concurrent calls must not share one.
class ScratchDir {
 public:
  ScratchDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ustird-plot-XXXXXX").string();
    if (mkdtemp(tmpl.data()) != nullptr) path_ = tmpl;
  }
  ~ScratchDir() {
    std::error_code ignored;
    if (!path_.empty()) std::filesystem::remove_all(path_, ignored);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  bool ok() const { return !path_.empty(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

constexpr int kMinImagePx = 100;
constexpr int kMaxImagePx = 4000;

grpc::Status checkImageSize(const char* field, int value) {
  if (value == 0 || (value >= kMinImagePx && value <= kMaxImagePx)) return grpc::Status::OK;
  return {grpc::StatusCode::INVALID_ARGUMENT,
          std::string(field) + " must be 0 (default) or in [" + std::to_string(kMinImagePx) + ", " +
              std::to_string(kMaxImagePx) + "], got " + std::to_string(value)};
}

}  // namespace

grpc::Status submitJobImpl(JobManager& jobs, const v1::JobSpec& spec, v1::Job* out,
                           const std::string& client) {
  // The spec is stored whole and read back by every GetJob and ListJobs.
  const std::size_t bytes = spec.ByteSizeLong();
  if (bytes > static_cast<std::size_t>(jobs.limits().max_spec_bytes)) {
    return {grpc::StatusCode::RESOURCE_EXHAUSTED,
            "the JobSpec is " + std::to_string(bytes) + " bytes, above the daemon's limit of " +
                std::to_string(jobs.limits().max_spec_bytes) +
                " bytes (--max-spec-bytes); list fewer trajectory particles, angles or snapshots"};
  }
  auto mixing = toMixingSpec(spec);
  if (!mixing.ok()) return toGrpcStatus(mixing.error());
  SubmitRefusal refusal = SubmitRefusal::kNone;
  auto id = jobs.submit(*mixing, encodeSpec(spec), &refusal, client);
  if (!id.ok()) {
    switch (refusal) {
      case SubmitRefusal::kOverLimit:
      case SubmitRefusal::kQueueFull:
        return {grpc::StatusCode::RESOURCE_EXHAUSTED, id.error().message};
      case SubmitRefusal::kStorageFailed:
        return {grpc::StatusCode::UNAVAILABLE, id.error().message};
      case SubmitRefusal::kNone:
        break;
    }
    return toGrpcStatus(id.error());
  }
  auto record = jobs.store().job(*id);
  if (!record) return notFound(*id);
  *out = toProto(*record);
  return grpc::Status::OK;
}

grpc::Status getJobImpl(JobManager& jobs, const v1::JobId& id, v1::Job* out) {
  auto record = jobs.store().job(id.id());
  if (!record) return notFound(id.id());
  *out = toProto(*record);
  for (const storage::StepRecord& r : jobs.store().stepHistory(id.id()))
    *out->add_step_history() = toProto(r);
  return grpc::Status::OK;
}

grpc::Status listJobsImpl(JobManager& jobs, const v1::ListJobsRequest& request,
                          v1::ListJobsResponse* out) {
  storage::JobFilter filter;
  // An open enum carries any number; one this build does not know would
  // otherwise map to "any state" and list every job.
  if (!v1::JobState_IsValid(request.state())) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            "state: unknown value " + std::to_string(request.state()) +
                " (0 = any, 1 queued, 2 running, 3 done, 4 failed, 5 cancelled)"};
  }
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

grpc::Status resumeJobImpl(JobManager& jobs, const v1::ResumeJobRequest& request, v1::Job* out) {
  const std::int64_t id = request.job_id();
  auto record = jobs.store().job(id);
  if (!record) return notFound(id);
  v1::JobSpec spec;
  if (!spec.ParseFromString(record->spec)) {
    return {grpc::StatusCode::FAILED_PRECONDITION,
            "job " + std::to_string(id) + ": its stored spec does not parse"};
  }
  switch (request.step_case()) {
    case v1::ResumeJobRequest::kRayleighFraction:
      spec.clear_time_step_s();
      spec.set_rayleigh_fraction(request.rayleigh_fraction());
      break;
    case v1::ResumeJobRequest::kTimeStepS:
      spec.set_time_step_s(request.time_step_s());
      break;
    case v1::ResumeJobRequest::STEP_NOT_SET:
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "step: set rayleigh_fraction or time_step_s, the step to carry on at"};
  }
  auto mixing = toMixingSpec(spec);
  if (!mixing.ok()) return toGrpcStatus(mixing.error());
  auto outcome = jobs.resume(id, *mixing, encodeSpec(spec));
  if (!outcome.ok()) return toGrpcStatus(outcome.error());
  switch (*outcome) {
    case storage::ResumeOutcome::kNotFound:
      return notFound(id);
    case storage::ResumeOutcome::kNotFailed:
      return {grpc::StatusCode::FAILED_PRECONDITION,
              "job " + std::to_string(id) + " has not failed: only a failed job resumes"};
    case storage::ResumeOutcome::kNoCheckpoint:
      return {grpc::StatusCode::FAILED_PRECONDITION,
              "job " + std::to_string(id) +
                  " kept no checkpoint (it failed before its first sample): submit it again"};
    case storage::ResumeOutcome::kQueued:
      break;
  }
  v1::JobId job;
  job.set_id(id);
  return getJobImpl(jobs, job, out);
}

grpc::Status deleteJobImpl(JobManager& jobs, const v1::JobId& id, v1::DeleteJobResponse* out) {
  switch (jobs.store().deleteJob(id.id())) {
    case storage::DeleteOutcome::kNotFound:
      return notFound(id.id());
    case storage::DeleteOutcome::kNotFinished:
      return {grpc::StatusCode::FAILED_PRECONDITION,
              "job " + std::to_string(id.id()) +
                  " is queued or running; cancel it first, then delete it"};
    case storage::DeleteOutcome::kDeleted:
      break;
  }
  const storage::SpaceReport space = jobs.store().reclaimSpace();
  out->set_id(id.id());
  out->set_bytes_freed((space.pages_before - space.pages_after) * space.page_size);
  return grpc::Status::OK;
}

grpc::Status pruneJobsImpl(JobManager& jobs, const v1::PruneJobsRequest& request,
                           v1::PruneJobsResponse* out) {
  const double age_s = request.older_than_s();
  // At most a century: keeps the cutoff in milliseconds far inside an int64.
  if (!(std::isfinite(age_s) && age_s > 0.0 && age_s <= 3.2e9)) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            "older_than_s must be in (0, 3.2e9] s, got " + std::to_string(age_s) + " s"};
  }
  const std::int64_t cutoff_ms = nowMs() - static_cast<std::int64_t>(age_s * 1000.0);
  for (const std::int64_t id : jobs.store().deleteFinishedBefore(cutoff_ms)) out->add_ids(id);
  const storage::SpaceReport space = jobs.store().reclaimSpace();
  out->set_bytes_freed((space.pages_before - space.pages_after) * space.page_size);
  return grpc::Status::OK;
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
    auto result = fitRun(jobs, *record, samples);
    if (!result.ok()) {
      core::Error e = result.error();
      e.message = "job " + std::to_string(id) + ": " + e.message;
      return toGrpcStatus(e);
    }
    const core::analysis::ExponentialFit fit = *result;
    *out->add_runs() = toProto(*record, fit);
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

grpc::Status renderSeparationPlotImpl(JobManager& jobs, const v1::RenderPlotRequest& request,
                                      v1::PlotImage* out) {
  const auto format = toPlotFormat(request.format());
  if (!format.ok()) return toGrpcStatus(format.error());
  if (auto s = checkImageSize("width_px", request.width_px()); !s.ok()) return s;
  if (auto s = checkImageSize("height_px", request.height_px()); !s.ok()) return s;
  const std::int64_t id = request.id();
  const auto record = jobs.store().job(id);
  if (!record) return notFound(id);
  const auto samples = jobs.store().samples(id);
  if (samples.empty()) {
    return {grpc::StatusCode::FAILED_PRECONDITION,
            "job " + std::to_string(id) + " has no samples yet; plot it once it is running"};
  }

  std::optional<core::analysis::ExponentialFit> fit;
  std::string note;
  if (auto result = fitRun(jobs, *record, samples); result.ok()) {
    fit = *result;
  } else {
    note = "eq. (10) not fitted: " + result.error().message;
  }
  std::ostringstream label_text;
  label_text << "job " << id << ", " << record->rpm << " rpm";
  const std::string label = label_text.str();
  const plot::SeparationSeries series[] = {toSeparationSeries(label, samples, fit)};

  plot::FigureOptions options;
  if (request.width_px() != 0) options.width_px = request.width_px();
  if (request.height_px() != 0) options.height_px = request.height_px();
  options.title =
      "Separation index S(N), " + label + (fit ? "" : ": points only, eq. (10) not fitted");

  const ScratchDir scratch;
  if (!scratch.ok()) {
    return {grpc::StatusCode::INTERNAL, "cannot create a temporary directory for the plot"};
  }
  const auto path = scratch.path() / (std::string("plot") + fileExtension(*format));
  const auto drawn = plot::plotSeparationCurve(path.string(), series, options);
  if (!drawn.ok()) {
    return {grpc::StatusCode::INTERNAL,
            "plotting job " + std::to_string(id) + ": " + drawn.error().message};
  }
  // Sized read (not istreambuf_iterator, which GCC 12 at -O3 flags with
  // -Wnull-dereference inside libstdc++).
  std::string bytes(std::filesystem::file_size(path), '\0');
  std::ifstream file(path, std::ios::binary);
  if (!file.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) {
    return {grpc::StatusCode::INTERNAL, "cannot read back the plot of job " + std::to_string(id)};
  }
  out->set_image(std::move(bytes));
  out->set_mime_type(mimeType(*format));
  out->set_points(drawn->data_marks);
  out->set_fitted(fit.has_value());
  out->set_note(note);
  return grpc::Status::OK;
}

}  // namespace ustir::server
