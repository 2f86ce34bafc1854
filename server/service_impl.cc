#include "server/service_impl.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <sstream>
#include <string>
#include <utility>

#include "core/analysis/exponential_fit.h"
#include "core/study/paper_table.h"
#include "plot/plot.h"
#include "server/translate.h"

namespace ustir::server {

namespace {

grpc::Status notFound(std::int64_t id) {
  return {grpc::StatusCode::NOT_FOUND, "no job " + std::to_string(id)};
}

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 1000;

// A job's samples as eq. (10)'s N (revolutions) and S.
void curveOf(const std::vector<storage::SampleRecord>& samples, std::vector<double>& n,
             std::vector<double>& s) {
  for (const auto& sample : samples) {
    n.push_back(sample.revolution);
    s.push_back(sample.separation_index);
  }
}

// Eq. (10) with s0 held at held_s0 (a and b fitted) to a job's samples.
core::Result<core::analysis::ExponentialFit> heldFit(
    const std::vector<storage::SampleRecord>& samples, double held_s0) {
  std::vector<double> n, s;
  curveOf(samples, n, s);
  return core::analysis::fitExponentialDecayFixedAsymptote(n, s, held_s0);
}

// The s0 a held fit may be given: in [0, 1).
core::Status checkHeldS0(double held_s0) {
  if (!std::isfinite(held_s0) || held_s0 < 0.0 || held_s0 >= 1.0) {
    return core::invalidArgument("held_s0 must be in [0, 1), got " + std::to_string(held_s0));
  }
  return core::okStatus();
}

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
  curveOf(samples, n, s);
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

// Keyset paging: page_size 0 = the default, clamped to the maximum; the
// token is the last id of the previous page (stable while rows are added).
grpc::Status pageOf(int page_size, const std::string& token, int* page, std::int64_t* after) {
  if (page_size < 0) return {grpc::StatusCode::INVALID_ARGUMENT, "page_size must be >= 0"};
  *page = page_size == 0 ? kDefaultPageSize : std::min(page_size, kMaxPageSize);
  *after = 0;
  if (token.empty()) return grpc::Status::OK;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), *after);
  if (ec != std::errc() || end != token.data() + token.size() || *after < 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "page_token '" + token + "' is not valid"};
  }
  return grpc::Status::OK;
}

// A refused submit: over a limit or the queue full is RESOURCE_EXHAUSTED,
// storage that failed UNAVAILABLE, anything else by the error's kind.
grpc::Status submitRefused(SubmitRefusal refusal, const core::Error& error) {
  switch (refusal) {
    case SubmitRefusal::kOverLimit:
    case SubmitRefusal::kQueueFull:
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, error.message};
    case SubmitRefusal::kStorageFailed:
      return {grpc::StatusCode::UNAVAILABLE, error.message};
    case SubmitRefusal::kNone:
      break;
  }
  return toGrpcStatus(error);
}

// Runs draw(path) for a fresh path with the format's extension in a
// private temporary directory and returns the file's bytes and the marks
// drawn.
template <typename Draw>
grpc::Status drawToBytes(plot::ImageFormat format, const std::string& what, Draw&& draw,
                         std::string* bytes, int* marks) {
  const ScratchDir scratch;
  if (!scratch.ok()) {
    return {grpc::StatusCode::INTERNAL, "cannot create a temporary directory for the plot"};
  }
  const auto path = scratch.path() / (std::string("plot") + fileExtension(format));
  const core::Result<plot::PlotInfo> drawn = draw(path.string());
  if (!drawn.ok()) {
    return {grpc::StatusCode::INTERNAL, "plotting " + what + ": " + drawn.error().message};
  }
  // Sized read (not istreambuf_iterator, which GCC 12 at -O3 flags with
  // -Wnull-dereference inside libstdc++).
  bytes->assign(std::filesystem::file_size(path), '\0');
  std::ifstream file(path, std::ios::binary);
  if (!file.read(bytes->data(), static_cast<std::streamsize>(bytes->size()))) {
    return {grpc::StatusCode::INTERNAL, "cannot read back the plot of " + what};
  }
  if (marks) *marks = drawn->data_marks;
  return grpc::Status::OK;
}

// S(N) of these series, into out (image, mime type, points).
grpc::Status drawSeparation(std::span<const plot::SeparationSeries> series,
                            const plot::FigureOptions& options, plot::ImageFormat format,
                            const std::string& what, v1::PlotImage* out) {
  std::string bytes;
  int marks = 0;
  grpc::Status st = drawToBytes(
      format, what,
      [&](const std::string& path) { return plot::plotSeparationCurve(path, series, options); },
      &bytes, &marks);
  if (!st.ok()) return st;
  out->set_image(std::move(bytes));
  out->set_mime_type(mimeType(format));
  out->set_points(marks);
  return grpc::Status::OK;
}

// The paper's fit of eq. (10) at rpm (Table 2), where it gives one, as
// the series' dashed reference curve; returns whether it did.
bool addPaperCurve(plot::SeparationSeries& s, double rpm) {
  const core::PaperFit* p = core::paperFitAt(rpm);
  if (!p) return false;
  core::analysis::ExponentialFit paper;
  paper.s0 = p->s0;
  paper.a = p->a;
  paper.b = p->b;
  paper.r_squared = p->r_squared;
  s.reference = paper;
  s.reference_label = "paper, Table 2";
  return true;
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
  if (!id.ok()) return submitRefused(refusal, id.error());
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
  int page = 0;
  if (grpc::Status st = pageOf(request.page_size(), request.page_token(), &page, &filter.after_id);
      !st.ok())
    return st;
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
  const bool held = request.has_held_s0();
  const double held_s0 = request.held_s0();
  if (held) {
    if (auto valid = checkHeldS0(held_s0); !valid.ok()) return toGrpcStatus(valid.error());
  }
  std::vector<core::analysis::ExponentialFit> fits;
  std::vector<double> held_a, held_b;
  for (const std::int64_t id : request.ids()) {
    const auto record = jobs.store().job(id);
    if (!record) return notFound(id);
    const auto samples = jobs.store().samples(id);
    const auto failed = [id](const core::Error& error, const std::string& which) {
      core::Error e = error;
      e.message = "job " + std::to_string(id) + ": " + which + e.message;
      return toGrpcStatus(e);
    };
    auto result = fitRun(jobs, *record, samples);
    if (!result.ok() && !held) return failed(result.error(), "");
    v1::RunFit* run = out->add_runs();
    if (result.ok()) {
      *run = toProto(*record, *result);
      fits.push_back(*result);
    } else {
      run->set_job_id(id);
      run->set_rpm(record->rpm);
      run->set_sample_count(static_cast<std::int32_t>(samples.size()));
      run->set_note("eq. (10) free fit: " + result.error().message);
    }
    if (held) {
      auto h = heldFit(samples, held_s0);
      if (!h.ok()) return failed(h.error(), "s0-held fit: ");
      *run->mutable_held_fit() = toProto(toRecord(id, *h));
      held_a.push_back(h->a);
      held_b.push_back(h->b);
    }
  }
  if (held_a.size() >= 2) {
    auto a = core::analysis::meanSd(held_a);
    auto b = core::analysis::meanSd(held_b);
    if (!a.ok()) return toGrpcStatus(a.error());
    if (!b.ok()) return toGrpcStatus(b.error());
    *out->mutable_held_a() = toProto(*a);
    *out->mutable_held_b() = toProto(*b);
  }
  // Eq. (11) needs two runs at least, every one with its free fit; else the
  // pooled fields stay unset.
  if (fits.size() >= 2 && fits.size() == static_cast<std::size_t>(request.ids_size())) {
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
  plot::SeparationSeries series[] = {toSeparationSeries(label, samples, fit)};
  const bool paper = addPaperCurve(series[0], record->rpm);

  plot::FigureOptions options;
  if (request.width_px() != 0) options.width_px = request.width_px();
  if (request.height_px() != 0) options.height_px = request.height_px();
  options.title = "Separation index S(N), " + label +
                  (fit ? "" : ": points only, eq. (10) not fitted") +
                  (paper ? "; paper dashed" : "");

  if (grpc::Status st = drawSeparation(series, options, *format, "job " + std::to_string(id), out);
      !st.ok())
    return st;
  out->set_fitted(fit.has_value());
  out->set_note(note);
  return grpc::Status::OK;
}

// --- studies ------------------------------------------------------------------

namespace {

constexpr std::size_t kMaxStudyNameBytes = 200;
// Points per study at most (each is a job; the daemon's queue limit applies too).
constexpr int kMaxStudyPoints = 1000;
constexpr int kMaxSettingsPerPoint = 32;
constexpr std::size_t kMaxSettingBytes = 200;

std::string fixedText(double v, int digits) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(digits);
  out << v;
  return out.str();
}

grpc::Status studyNotFound(std::int64_t id) {
  return {grpc::StatusCode::NOT_FOUND, "no study " + std::to_string(id)};
}

// A setting's name is an option of `ustir-client submit` without its
// dashes; its value any printable text.
grpc::Status checkSetting(const v1::StudySetting& s, const std::string& where) {
  const std::string& n = s.name();
  const bool name_ok = !n.empty() && n.size() <= 64 &&
                       std::isalnum(static_cast<unsigned char>(n[0])) &&
                       std::all_of(n.begin(), n.end(), [](char c) {
                         return std::islower(static_cast<unsigned char>(c)) ||
                                std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '_';
                       });
  if (!name_ok) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            where + ".name must be 1-64 of [a-z0-9-_], got '" + n.substr(0, 64) + "'"};
  }
  const std::string& v = s.value();
  if (v.empty() || v.size() > kMaxSettingBytes || !std::all_of(v.begin(), v.end(), [](char c) {
        return static_cast<unsigned char>(c) >= 0x20;
      })) {
    return {grpc::StatusCode::INVALID_ARGUMENT, where + ".value must be 1-" +
                                                    std::to_string(kMaxSettingBytes) +
                                                    " printable bytes (setting '" + n + "')"};
  }
  return grpc::Status::OK;
}

// Settings as storage keeps them: "name=value" lines.
std::string encodePoint(const google::protobuf::RepeatedPtrField<v1::StudySetting>& settings) {
  std::string out;
  for (const v1::StudySetting& s : settings) {
    if (!out.empty()) out += '\n';
    out += s.name() + "=" + s.value();
  }
  return out;
}

void decodePoint(const std::string& text,
                 google::protobuf::RepeatedPtrField<v1::StudySetting>* out) {
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    v1::StudySetting* s = out->Add();
    s->set_name(line.substr(0, eq));
    s->set_value(line.substr(eq + 1));
  }
}

// The outline of a job's tank for its pictures (the default one if its
// stored spec no longer parses).
plot::TankOutline tankOutlineOf(const storage::JobRecord& job) {
  plot::TankOutline tank;
  if (auto spec = decodeSpec(job.spec); spec.ok()) {
    tank.radius_m = spec->tank.tank_radius_m;
    tank.wall_top_y_m = spec->tank.tank_height_m - spec->tank.tank_radius_m;
  }
  return tank;
}

v1::FitCoefficients paperCoefficients(const core::PaperFit& p) {
  v1::FitCoefficients f;
  f.set_s0(p.s0);
  f.set_a(p.a);
  f.set_b(p.b);
  f.set_r_squared(p.r_squared);
  return f;
}

void countStates(const storage::StudyRecord& r, v1::Study* out) {
  for (const storage::JobRecord& j : r.jobs) {
    switch (j.status) {
      case storage::JobStatus::kQueued:
        out->set_queued(out->queued() + 1);
        break;
      case storage::JobStatus::kRunning:
        out->set_running(out->running() + 1);
        break;
      case storage::JobStatus::kDone:
        out->set_done(out->done() + 1);
        break;
      case storage::JobStatus::kFailed:
        out->set_failed(out->failed() + 1);
        break;
      case storage::JobStatus::kCancelled:
        out->set_cancelled(out->cancelled() + 1);
        break;
    }
  }
}

// The study's jobs and counts, without fits.
v1::Study studySummary(const storage::StudyRecord& r) {
  v1::Study out;
  out.set_id(r.id);
  out.set_name(r.name);
  setTime(r.created_ms, out.mutable_created());
  for (const storage::JobRecord& j : r.jobs) {
    v1::StudyJob* sj = out.add_jobs();
    *sj->mutable_job() = toProto(j);
    decodePoint(j.study_point, sj->mutable_settings());
    if (const core::PaperFit* p = core::paperFitAt(j.rpm))
      *sj->mutable_paper() = paperCoefficients(*p);
    sj->set_bed_reused(j.bed_reused);
  }
  countStates(r, &out);
  return out;
}

// What the fits of one study need: the s0 held, and the fits themselves.
struct StudyFits {
  std::vector<std::optional<core::analysis::ExponentialFit>> free, held;
  std::vector<std::vector<storage::SampleRecord>> samples;
  double held_s0 = 0.0;
};

core::Result<StudyFits> fitStudy(JobManager& jobs, const storage::StudyRecord& r,
                                 std::optional<double> held_s0, bool held_s0_own, v1::Study* out) {
  StudyFits fits;
  const std::size_t n = r.jobs.size();
  fits.free.resize(n);
  fits.held.resize(n);
  fits.samples.resize(n);
  std::vector<std::string> notes(n);
  double own_sum = 0.0;
  int own_count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    fits.samples[i] = jobs.store().samples(r.jobs[i].id);
    auto free = fitRun(jobs, r.jobs[i], fits.samples[i]);
    if (free.ok()) {
      fits.free[i] = *free;
      own_sum += free->s0;
      ++own_count;
    } else {
      notes[i] = "free fit: " + free.error().message;
    }
  }
  if (held_s0) {
    fits.held_s0 = *held_s0;
  } else if (held_s0_own) {
    if (own_count == 0) {
      return core::Error{core::Error::Kind::kInvalidArgument,
                         "held_s0_own: no job of study " + std::to_string(r.id) +
                             " has a free fit yet to take s0 from"};
    }
    fits.held_s0 = own_sum / own_count;
  } else {
    fits.held_s0 = core::paperPooledS0();
  }
  if (auto valid = checkHeldS0(fits.held_s0); !valid.ok()) return valid.error();
  out->set_held_s0(fits.held_s0);
  for (std::size_t i = 0; i < n; ++i) {
    auto held = heldFit(fits.samples[i], fits.held_s0);
    if (held.ok()) {
      fits.held[i] = *held;
    } else {
      notes[i] +=
          std::string(notes[i].empty() ? "" : "; ") + "s0-held fit: " + held.error().message;
    }
    v1::StudyJob* sj = out->mutable_jobs(static_cast<int>(i));
    if (fits.free[i]) *sj->mutable_fit() = toProto(toRecord(r.jobs[i].id, *fits.free[i]));
    if (fits.held[i]) *sj->mutable_held_fit() = toProto(toRecord(r.jobs[i].id, *fits.held[i]));
    sj->set_fit_note(notes[i]);
  }
  return fits;
}

// Eq. (11) over the done jobs' fits (two at least), and the paper's.
void poolStudy(const storage::StudyRecord& r, const StudyFits& fits, v1::Study* out) {
  std::vector<core::analysis::ExponentialFit> free;
  std::vector<double> held_a, held_b;
  for (std::size_t i = 0; i < r.jobs.size(); ++i) {
    if (r.jobs[i].status != storage::JobStatus::kDone) continue;
    if (fits.free[i]) free.push_back(*fits.free[i]);
    if (fits.held[i]) {
      held_a.push_back(fits.held[i]->a);
      held_b.push_back(fits.held[i]->b);
    }
  }
  if (free.size() >= 2) {
    if (auto pooled = core::analysis::poolFits(free); pooled.ok()) {
      *out->mutable_s0() = toProto(pooled->s0);
      *out->mutable_a() = toProto(pooled->a);
      *out->mutable_b() = toProto(pooled->b);
    }
  }
  if (held_a.size() >= 2) {
    if (auto a = core::analysis::meanSd(held_a); a.ok()) *out->mutable_held_a() = toProto(*a);
    if (auto b = core::analysis::meanSd(held_b); b.ok()) *out->mutable_held_b() = toProto(*b);
  }
  std::vector<double> ps0, pa, pb;
  for (const core::PaperFit& p : core::kPaperTable2) {
    ps0.push_back(p.s0);
    pa.push_back(p.a);
    pb.push_back(p.b);
  }
  *out->mutable_paper_s0() = toProto(*core::analysis::meanSd(ps0));
  *out->mutable_paper_a() = toProto(*core::analysis::meanSd(pa));
  *out->mutable_paper_b() = toProto(*core::analysis::meanSd(pb));
}

std::string pointLabel(const storage::JobRecord& j) {
  std::string label = "job " + std::to_string(j.id);
  std::string point = j.study_point;
  std::replace(point.begin(), point.end(), '\n', ' ');
  if (!point.empty()) label += ": " + point;
  return label;
}

// Fig. 9's series: every job with samples, its fit (free or s0-held),
// and the paper's curve at its rpm.
std::vector<plot::SeparationSeries> studySeries(const storage::StudyRecord& r,
                                                const StudyFits& fits, bool held, int* fitted,
                                                int* with_samples) {
  std::vector<plot::SeparationSeries> series;
  for (std::size_t i = 0; i < r.jobs.size(); ++i) {
    if (fits.samples[i].empty()) continue;
    ++*with_samples;
    const auto& fit = held ? fits.held[i] : fits.free[i];
    if (fit) ++*fitted;
    plot::SeparationSeries s = toSeparationSeries(pointLabel(r.jobs[i]), fits.samples[i], fit);
    addPaperCurve(s, r.jobs[i].rpm);
    series.push_back(std::move(s));
  }
  return series;
}

std::string studyPlotTitle(const storage::StudyRecord& r, bool held, double held_s0) {
  std::ostringstream title;
  title << "Study " << r.id << (r.name.empty() ? "" : " (" + r.name + ")") << ": S(N), eq. (10) "
        << (held ? "with s0 held at " + fixedText(held_s0, 4) : std::string("free fits"))
        << "; paper dashed";
  return title.str();
}

// Mean and sample sd of values (sd 0 for one value); unset for none.
std::optional<v1::MeanSd> spreadOf(const std::vector<double>& values) {
  if (values.empty()) return std::nullopt;
  double mean = 0.0;
  for (double v : values) mean += v;
  mean /= static_cast<double>(values.size());
  double ss = 0.0;
  for (double v : values) ss += (v - mean) * (v - mean);
  v1::MeanSd out;
  out.set_mean(mean);
  out.set_sd(values.size() >= 2 ? std::sqrt(ss / static_cast<double>(values.size() - 1)) : 0.0);
  return out;
}

// Study.combinations from a study whose fits are in: the jobs with the
// same settings but for the seed, pooled over the done jobs' s0-held fits.
void combineStudy(v1::Study* study) {
  struct Pool {
    std::vector<double> b, a, r2, s0;
  };
  std::map<std::string, int> index;  // the settings but the seed, as text -> combination
  std::vector<Pool> pools;
  for (const v1::StudyJob& j : study->jobs()) {
    std::string key;
    for (const v1::StudySetting& s : j.settings())
      if (s.name() != "seed") key += s.name() + "=" + s.value() + "\n";
    const auto [it, fresh] = index.try_emplace(key, study->combinations_size());
    if (fresh) {
      v1::StudyCombination* c = study->add_combinations();
      for (const v1::StudySetting& s : j.settings())
        if (s.name() != "seed") *c->add_settings() = s;
      if (j.has_paper()) *c->mutable_paper() = j.paper();
      pools.emplace_back();
    }
    v1::StudyCombination* c = study->mutable_combinations(it->second);
    Pool& pool = pools[static_cast<std::size_t>(it->second)];
    c->set_jobs(c->jobs() + 1);
    if (j.job().has_last_sample()) {
      c->set_lost(c->lost() + j.job().last_sample().particles_lost());
      c->set_recoveries(c->recoveries() + j.job().last_sample().recoveries());
    }
    if (j.job().state() != v1::JOB_STATE_DONE) continue;
    if (j.has_fit()) pool.s0.push_back(j.fit().s0());
    if (!j.has_held_fit()) continue;
    c->set_fitted(c->fitted() + 1);
    const v1::JobSpec& spec = j.job().spec();
    c->add_seeds(spec.has_seed() ? spec.seed() : core::MixingSpec{}.seed);
    c->add_held_b(j.held_fit().b());
    pool.b.push_back(j.held_fit().b());
    pool.a.push_back(j.held_fit().a());
    pool.r2.push_back(j.held_fit().r_squared());
  }
  for (int k = 0; k < study->combinations_size(); ++k) {
    v1::StudyCombination* c = study->mutable_combinations(k);
    const Pool& pool = pools[static_cast<std::size_t>(k)];
    if (auto b = spreadOf(pool.b)) *c->mutable_b() = *b;
    if (auto a = spreadOf(pool.a)) *c->mutable_a() = *a;
    if (auto s0 = spreadOf(pool.s0)) *c->mutable_free_s0() = *s0;
    if (auto r2 = spreadOf(pool.r2)) c->set_r_squared(r2->mean());
  }
}

}  // namespace

grpc::Status submitStudyImpl(JobManager& jobs, const v1::SubmitStudyRequest& request,
                             v1::Study* out, const std::string& client) {
  if (request.name().size() > kMaxStudyNameBytes) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "name is " + std::to_string(request.name().size()) +
                                                    " bytes, at most " +
                                                    std::to_string(kMaxStudyNameBytes)};
  }
  if (request.points().empty()) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "points: a study needs at least one job"};
  }
  // Each point becomes a job: the queue bounds how many (checked again,
  // exactly, by submitStudy); this bounds the work done before that.
  if (request.points_size() > kMaxStudyPoints) {
    return {grpc::StatusCode::RESOURCE_EXHAUSTED,
            "the study has " + std::to_string(request.points_size()) + " points, at most " +
                std::to_string(kMaxStudyPoints)};
  }
  std::vector<StudyPointSpec> points;
  points.reserve(request.points_size());
  for (int i = 0; i < request.points_size(); ++i) {
    const v1::StudyPoint& p = request.points(i);
    const std::string where = "points[" + std::to_string(i) + "]";
    if (p.settings_size() > kMaxSettingsPerPoint) {
      return {grpc::StatusCode::INVALID_ARGUMENT,
              where + ".settings: at most " + std::to_string(kMaxSettingsPerPoint)};
    }
    for (int k = 0; k < p.settings_size(); ++k) {
      if (grpc::Status st =
              checkSetting(p.settings(k), where + ".settings[" + std::to_string(k) + "]");
          !st.ok())
        return st;
    }
    const std::size_t bytes = p.spec().ByteSizeLong();
    if (bytes > static_cast<std::size_t>(jobs.limits().max_spec_bytes)) {
      return {grpc::StatusCode::RESOURCE_EXHAUSTED,
              where + ".spec is " + std::to_string(bytes) + " bytes, above the daemon's limit of " +
                  std::to_string(jobs.limits().max_spec_bytes) + " bytes (--max-spec-bytes)"};
    }
    auto mixing = toMixingSpec(p.spec());
    if (!mixing.ok()) {
      core::Error e = mixing.error();
      e.message = where + ".spec: " + e.message;
      return toGrpcStatus(e);
    }
    points.push_back({*mixing, encodeSpec(p.spec()), encodePoint(p.settings())});
  }
  SubmitRefusal refusal = SubmitRefusal::kNone;
  auto id = jobs.submitStudy(request.name(), points, &refusal, client);
  if (!id.ok()) return submitRefused(refusal, id.error());
  const auto record = jobs.store().study(*id);
  if (!record) return studyNotFound(*id);
  *out = studySummary(*record);
  return grpc::Status::OK;
}

grpc::Status getStudyImpl(JobManager& jobs, const v1::GetStudyRequest& request, v1::Study* out) {
  const auto record = jobs.store().study(request.id());
  if (!record) return studyNotFound(request.id());
  *out = studySummary(*record);
  auto fits =
      fitStudy(jobs, *record,
               request.has_held_s0() ? std::optional<double>(request.held_s0()) : std::nullopt,
               request.held_s0_own(), out);
  if (!fits.ok()) return toGrpcStatus(fits.error());
  poolStudy(*record, *fits, out);
  combineStudy(out);
  return grpc::Status::OK;
}

grpc::Status listStudiesImpl(JobManager& jobs, const v1::ListStudiesRequest& request,
                             v1::ListStudiesResponse* out) {
  int page = 0;
  std::int64_t after = 0;
  if (grpc::Status st = pageOf(request.page_size(), request.page_token(), &page, &after); !st.ok())
    return st;
  auto rows = jobs.store().listStudies(after, page + 1);
  const bool more = static_cast<int>(rows.size()) > page;
  if (more) rows.resize(page);
  for (const storage::StudyRecord& r : rows) *out->add_studies() = studySummary(r);
  if (more) out->set_next_page_token(std::to_string(rows.back().id));
  return grpc::Status::OK;
}

grpc::Status renderStudyPlotImpl(JobManager& jobs, const v1::RenderStudyPlotRequest& request,
                                 v1::PlotImage* out) {
  const auto format = toPlotFormat(request.format());
  if (!format.ok()) return toGrpcStatus(format.error());
  if (auto s = checkImageSize("width_px", request.width_px()); !s.ok()) return s;
  if (auto s = checkImageSize("height_px", request.height_px()); !s.ok()) return s;
  const auto record = jobs.store().study(request.id());
  if (!record) return studyNotFound(request.id());
  v1::Study study = studySummary(*record);
  const bool held = request.has_held_s0() || request.held_s0_own();
  auto fits =
      fitStudy(jobs, *record,
               request.has_held_s0() ? std::optional<double>(request.held_s0()) : std::nullopt,
               request.held_s0_own(), &study);
  if (!fits.ok()) return toGrpcStatus(fits.error());
  int fitted = 0, with_samples = 0;
  const std::vector<plot::SeparationSeries> series =
      studySeries(*record, *fits, held, &fitted, &with_samples);
  if (with_samples == 0) {
    return {
        grpc::StatusCode::FAILED_PRECONDITION,
        "study " + std::to_string(request.id()) + " has no samples yet; plot it once a job runs"};
  }
  plot::FigureOptions options;
  if (request.width_px() != 0) options.width_px = request.width_px();
  if (request.height_px() != 0) options.height_px = request.height_px();
  options.title = studyPlotTitle(*record, held, fits->held_s0);
  if (grpc::Status st =
          drawSeparation(series, options, *format, "study " + std::to_string(request.id()), out);
      !st.ok())
    return st;
  out->set_fitted(fitted == with_samples);
  if (fitted < with_samples) {
    out->set_note(std::to_string(with_samples - fitted) + " of " + std::to_string(with_samples) +
                  " jobs not fitted yet (too few samples)");
  }
  return grpc::Status::OK;
}

namespace {

constexpr int kMaxComparedStudies = 64;

// A row's label in the comparison's picture: "study N: " and the
// settings that tell its combination from the others (those with one
// value in every row are left out), or the study's name where none do.
std::vector<std::string> comparisonLabels(const v1::CompareStudiesResponse& table) {
  std::map<std::string, std::set<std::string>> values;  // setting -> the values it takes
  for (const v1::StudyComparisonRow& r : table.rows())
    for (const v1::StudySetting& s : r.combination().settings()) values[s.name()].insert(s.value());
  std::vector<std::string> labels;
  for (const v1::StudyComparisonRow& r : table.rows()) {
    std::string text;
    for (const v1::StudySetting& s : r.combination().settings()) {
      if (values[s.name()].size() < 2) continue;
      if (!text.empty()) text += ' ';
      text += s.name() + "=" + s.value();
    }
    if (text.empty()) text = r.study_name();
    labels.push_back("study " + std::to_string(r.study_id()) + (text.empty() ? "" : ": " + text));
  }
  return labels;
}

}  // namespace

grpc::Status compareStudiesImpl(JobManager& jobs, const v1::CompareStudiesRequest& request,
                                v1::CompareStudiesResponse* out) {
  if (request.ids_size() == 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            "ids: give one study at least (the first is the reference)"};
  }
  if (request.ids_size() > kMaxComparedStudies) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "ids: " + std::to_string(request.ids_size()) +
                                                    " studies, at most " +
                                                    std::to_string(kMaxComparedStudies)};
  }
  for (int i = 0; i < request.ids_size(); ++i) {
    v1::GetStudyRequest get;
    get.set_id(request.ids(i));
    if (request.has_held_s0()) get.set_held_s0(request.held_s0());
    v1::Study study;
    if (grpc::Status st = getStudyImpl(jobs, get, &study); !st.ok())
      return {st.error_code(), "ids[" + std::to_string(i) + "]: " + st.error_message()};
    out->set_held_s0(study.held_s0());
    for (const v1::StudyCombination& c : study.combinations()) {
      v1::StudyComparisonRow* row = out->add_rows();
      row->set_study_id(study.id());
      row->set_study_name(study.name());
      *row->mutable_combination() = c;
    }
  }
  if (out->rows_size() == 0) return grpc::Status::OK;
  const v1::StudyCombination ref = out->rows(0).combination();
  for (v1::StudyComparisonRow& row : *out->mutable_rows()) {
    const v1::StudyCombination& c = row.combination();
    if (ref.fitted() == 0 || c.fitted() == 0 || ref.b().mean() == 0.0) continue;
    const double d = c.b().mean() - ref.b().mean();
    row.set_b_change(d / ref.b().mean());
    if (ref.fitted() < 2 || c.fitted() < 2) continue;
    const double se = std::sqrt(c.b().sd() * c.b().sd() / c.fitted() +
                                ref.b().sd() * ref.b().sd() / ref.fitted());
    if (se > 0.0) row.set_b_change_se(d / se);
  }
  return grpc::Status::OK;
}

grpc::Status renderComparisonPlotImpl(JobManager& jobs,
                                      const v1::RenderComparisonPlotRequest& request,
                                      v1::PlotImage* out) {
  const auto format = toPlotFormat(request.format());
  if (!format.ok()) return toGrpcStatus(format.error());
  if (auto s = checkImageSize("width_px", request.width_px()); !s.ok()) return s;
  if (auto s = checkImageSize("height_px", request.height_px()); !s.ok()) return s;
  v1::CompareStudiesRequest compare;
  *compare.mutable_ids() = request.ids();
  if (request.has_held_s0()) compare.set_held_s0(request.held_s0());
  v1::CompareStudiesResponse table;
  if (grpc::Status st = compareStudiesImpl(jobs, compare, &table); !st.ok()) return st;
  std::vector<plot::SpreadRow> rows;
  std::map<std::int64_t, int> group;  // study id -> colour
  int fitted = 0;
  std::optional<double> paper_b;
  bool one_paper_b = true;
  const std::vector<std::string> labels = comparisonLabels(table);
  for (const v1::StudyComparisonRow& r : table.rows()) {
    const v1::StudyCombination& c = r.combination();
    plot::SpreadRow row;
    row.label = labels[rows.size()];
    row.values.assign(c.held_b().begin(), c.held_b().end());
    row.group = group.try_emplace(r.study_id(), static_cast<int>(group.size())).first->second;
    fitted += c.fitted();
    rows.push_back(std::move(row));
    const std::optional<double> pb =
        c.has_paper() ? std::optional<double>(c.paper().b()) : std::nullopt;
    if (&r == &table.rows(0)) {
      paper_b = pb;
    } else if (pb != paper_b) {
      one_paper_b = false;
    }
  }
  if (fitted == 0) {
    return {grpc::StatusCode::FAILED_PRECONDITION,
            "no job of these studies is done with an s0-held fit yet; compare them once one is"};
  }
  std::optional<plot::SpreadBand> band;
  const v1::StudyCombination& ref = table.rows(0).combination();
  if (ref.fitted() > 0) {
    band = plot::SpreadBand{ref.b().mean(), ref.b().sd(),
                            "reference (study " + std::to_string(table.rows(0).study_id()) +
                                "): mean +- sd over " + std::to_string(ref.fitted()) + " seeds"};
  }
  std::optional<plot::SpreadLine> line;
  if (paper_b && one_paper_b) {
    line = plot::SpreadLine{*paper_b, "paper, Table 2: b = " + fixedText(*paper_b, 4)};
  }
  plot::FigureOptions options;
  options.width_px = request.width_px() != 0 ? request.width_px() : 1000;
  options.height_px = request.height_px() != 0
                          ? request.height_px()
                          : std::min(4000, 180 + 28 * static_cast<int>(rows.size()));
  options.title =
      "b per revolution (eq. 10, s0 held at " + fixedText(table.held_s0(), 4) + "), seed by seed";
  std::string bytes;
  int marks = 0;
  grpc::Status st = drawToBytes(
      *format, "the comparison",
      [&](const std::string& path) {
        return plot::plotSpread(path, rows, "b (per revolution)", band, line, options);
      },
      &bytes, &marks);
  if (!st.ok()) return st;
  out->set_image(std::move(bytes));
  out->set_mime_type(mimeType(*format));
  out->set_points(marks);
  return grpc::Status::OK;
}

namespace {

// Per-job figures are drawn for this many jobs of a study at most (a sweep
// of hundreds of jobs gets its table and S(N) whole, and these).
constexpr std::size_t kReportJobFigures = 12;
constexpr std::size_t kReportFieldsPerJob = 4;

std::string htmlEscape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string cell(double v, bool has) {
  return has ? fixedText(v, 4) : "-";
}

}  // namespace

grpc::Status renderStudyReportImpl(JobManager& jobs, const v1::RenderStudyReportRequest& request,
                                   std::vector<v1::ReportFile>* out) {
  const auto record = jobs.store().study(request.id());
  if (!record) return studyNotFound(request.id());
  v1::Study study = studySummary(*record);
  auto fits =
      fitStudy(jobs, *record,
               request.has_held_s0() ? std::optional<double>(request.held_s0()) : std::nullopt,
               request.held_s0_own(), &study);
  if (!fits.ok()) return toGrpcStatus(fits.error());
  poolStudy(*record, *fits, &study);
  const std::string what = "study " + std::to_string(record->id);

  auto addSvg = [&](const std::string& name, auto&& draw) -> grpc::Status {
    v1::ReportFile f;
    f.set_name(name);
    f.set_mime_type(mimeType(plot::ImageFormat::kSvg));
    int marks = 0;
    if (grpc::Status st =
            drawToBytes(plot::ImageFormat::kSvg, what + " " + name, draw, f.mutable_data(), &marks);
        !st.ok())
      return st;
    out->push_back(std::move(f));
    return grpc::Status::OK;
  };

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>ustir study " << record->id
       << "</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
          "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px;"
          "text-align:right}td.l,th.l{text-align:left}img{max-width:100%}</style></head><body>\n"
       << "<h1>Study " << record->id
       << (record->name.empty() ? "" : ": " + htmlEscape(record->name)) << "</h1>\n<p>"
       << study.jobs_size() << " jobs: " << study.done() << " done, " << study.running()
       << " running, " << study.queued() << " queued, " << study.failed() << " failed, "
       << study.cancelled()
       << " cancelled. Each scene and seed starts from one bed, poured once.</p>\n";

  // S(N): free fits and s0-held fits.
  int fitted = 0, with_samples = 0;
  const auto free_series = studySeries(*record, *fits, false, &fitted, &with_samples);
  if (with_samples > 0) {
    int f2 = 0, w2 = 0;
    const auto held_series = studySeries(*record, *fits, true, &f2, &w2);
    plot::FigureOptions free_opts, held_opts;
    free_opts.title = studyPlotTitle(*record, false, fits->held_s0);
    held_opts.title = studyPlotTitle(*record, true, fits->held_s0);
    if (auto st = addSvg("separation.svg",
                         [&](const std::string& path) {
                           return plot::plotSeparationCurve(path, free_series, free_opts);
                         });
        !st.ok())
      return st;
    if (auto st = addSvg("separation-s0-held.svg",
                         [&](const std::string& path) {
                           return plot::plotSeparationCurve(path, held_series, held_opts);
                         });
        !st.ok())
      return st;
    html << "<h2>Separation index S(N), eq. (10)</h2>\n<img src=\"separation.svg\">\n"
         << "<img src=\"separation-s0-held.svg\">\n";
  } else {
    html << "<p>No samples yet.</p>\n";
  }

  // The table beside Table 2.
  html << "<h2>Fits beside the paper's Table 2</h2>\n<table><tr><th>job</th><th class=l>point</th>"
          "<th class=l>state</th><th>revs</th><th>lost</th><th>s0</th><th>a</th><th>b</th>"
          "<th>R&sup2;</th><th>a (s0 held at "
       << fixedText(fits->held_s0, 4)
       << ")</th><th>b (s0 held)</th><th>paper a</th><th>paper b</th><th>b held vs paper</th>"
          "</tr>\n";
  for (int k = 0; k < study.jobs_size(); ++k) {
    const v1::StudyJob& j = study.jobs(k);
    const v1::Job& job = j.job();
    std::string point;
    for (const auto& st : j.settings()) point += st.name() + "=" + st.value() + " ";
    html << "<tr><td>" << job.id() << "</td><td class=l>" << htmlEscape(point)
         << "</td><td class=l>"
         << storage::toString(record->jobs[static_cast<std::size_t>(k)].status) << "</td><td>"
         << (job.has_last_sample() ? fixedText(job.last_sample().revolution(), 2) : "-")
         << "</td><td>"
         << (job.has_last_sample() ? std::to_string(job.last_sample().particles_lost()) : "-")
         << "</td><td>" << cell(j.fit().s0(), j.has_fit()) << "</td><td>"
         << cell(j.fit().a(), j.has_fit()) << "</td><td>" << cell(j.fit().b(), j.has_fit())
         << "</td><td>" << cell(j.fit().r_squared(), j.has_fit()) << "</td><td>"
         << (j.has_held_fit()
                 ? fixedText(j.held_fit().a(), 4) + " &plusmn; " + fixedText(j.held_fit().a_se(), 4)
                 : "-")
         << "</td><td>"
         << (j.has_held_fit()
                 ? fixedText(j.held_fit().b(), 4) + " &plusmn; " + fixedText(j.held_fit().b_se(), 4)
                 : "-")
         << "</td><td>" << (j.has_paper() ? fixedText(j.paper().a(), 4) : "-") << "</td><td>"
         << (j.has_paper() ? fixedText(j.paper().b(), 4) : "-") << "</td><td>"
         << (j.has_paper() && j.has_held_fit()
                 ? fixedText(100.0 * (j.held_fit().b() - j.paper().b()) / j.paper().b(), 1) + "%"
                 : "-")
         << "</td></tr>\n";
  }
  html << "</table>\n<p>Eq. (11) over the done jobs: ";
  if (study.has_s0()) {
    html << "free s0 = " << fixedText(study.s0().mean(), 4) << " &plusmn; "
         << fixedText(study.s0().sd(), 4) << ", a = " << fixedText(study.a().mean(), 4)
         << " &plusmn; " << fixedText(study.a().sd(), 4)
         << ", b = " << fixedText(study.b().mean(), 4) << " &plusmn; "
         << fixedText(study.b().sd(), 4) << "; ";
  }
  if (study.has_held_b()) {
    html << "s0 held: a = " << fixedText(study.held_a().mean(), 4) << " &plusmn; "
         << fixedText(study.held_a().sd(), 4) << ", b = " << fixedText(study.held_b().mean(), 4)
         << " &plusmn; " << fixedText(study.held_b().sd(), 4) << "; ";
  }
  html << "paper: s0 = " << fixedText(study.paper_s0().mean(), 4) << " &plusmn; "
       << fixedText(study.paper_s0().sd(), 4) << ", a = " << fixedText(study.paper_a().mean(), 4)
       << " &plusmn; " << fixedText(study.paper_a().sd(), 4)
       << ", b = " << fixedText(study.paper_b().mean(), 4) << " &plusmn; "
       << fixedText(study.paper_b().sd(), 4) << ".</p>\n";

  // Per job: the bed at the start and the end, trajectories, velocity fields.
  for (std::size_t i = 0; i < record->jobs.size() && i < kReportJobFigures; ++i) {
    const storage::JobRecord& job = record->jobs[i];
    const plot::TankOutline tank = tankOutlineOf(job);
    const std::string prefix = "job-" + std::to_string(job.id);
    std::vector<std::string> images;
    const auto sections = jobs.store().crossSections(job.id);
    for (std::size_t k = 0; k < sections.size(); ++k) {
      const std::string name =
          prefix + (k == 0                     ? "-bed-start.svg"
                    : k + 1 == sections.size() ? "-bed-end.svg"
                                               : "-bed-" + std::to_string(k) + ".svg");
      const auto ellipses = toEllipses(sections[k]);
      plot::FigureOptions o;
      o.title = "Job " + std::to_string(job.id) +
                ": the bed along the axis at N = " + fixedText(sections[k].revolution, 2);
      if (auto st = addSvg(name,
                           [&](const std::string& path) {
                             return plot::plotCrossSection(path, ellipses, tank,
                                                           plot::ParticleGlyph::kEllipse, o);
                           });
          !st.ok())
        return st;
      images.push_back(name);
    }
    const auto trajectories = jobs.store().trajectories(job.id);
    if (!trajectories.empty()) {
      std::vector<plot::TrajectoryPath> paths;
      for (const auto& t : trajectories) {
        plot::TrajectoryPath p;
        p.label = "particle " + std::to_string(t.particle);
        for (const auto& pt : t.points) {
          p.x_m.push_back(pt.x_m);
          p.y_m.push_back(pt.y_m);
        }
        paths.push_back(std::move(p));
      }
      plot::FigureOptions o;
      o.title = "Job " + std::to_string(job.id) + ": trajectories (Fig. 4)";
      const std::string name = prefix + "-trajectories.svg";
      if (auto st = addSvg(name,
                           [&](const std::string& path) {
                             return plot::plotTrajectories(path, paths, tank, o);
                           });
          !st.ok())
        return st;
      images.push_back(name);
    }
    const auto fields = jobs.store().velocityFields(job.id);
    for (std::size_t k = 0; k < fields.size() && k < kReportFieldsPerJob; ++k) {
      const core::analysis::VelocityField field = toField(fields[k]);
      plot::FigureOptions o;
      o.title = "Job " + std::to_string(job.id) + ": mean velocity, revolution " +
                std::to_string(fields[k].revolution) + ", shaft at " +
                fixedText(fields[k].shaft_angle_deg, 0) + " deg (Figs. 5-7)";
      const std::string name = prefix + "-velocity-" + std::to_string(k) + ".svg";
      if (auto st = addSvg(name,
                           [&](const std::string& path) {
                             return plot::plotVelocityField(path, field, tank, o);
                           });
          !st.ok())
        return st;
      images.push_back(name);
    }
    if (images.empty()) continue;
    html << "<h2>Job " << job.id << ": " << htmlEscape(pointLabel(job)) << "</h2>\n";
    for (const auto& name : images) html << "<img src=\"" << name << "\" width=\"540\">\n";
  }
  if (record->jobs.size() > kReportJobFigures) {
    html << "<p>Figures of the first " << kReportJobFigures << " jobs only; every job is in the "
         << "table and in S(N).</p>\n";
  }
  html << "</body></html>\n";
  v1::ReportFile index;
  index.set_name("index.html");
  index.set_mime_type("text/html");
  index.set_data(html.str());
  out->push_back(std::move(index));
  return grpc::Status::OK;
}

grpc::Status renderCrossSectionImpl(JobManager& jobs, const v1::RenderCrossSectionRequest& request,
                                    v1::PlotImage* out) {
  const auto format = toPlotFormat(request.format());
  if (!format.ok()) return toGrpcStatus(format.error());
  if (auto s = checkImageSize("width_px", request.width_px()); !s.ok()) return s;
  if (auto s = checkImageSize("height_px", request.height_px()); !s.ok()) return s;
  const auto record = jobs.store().job(request.id());
  if (!record) return notFound(request.id());
  const auto sections = jobs.store().crossSections(request.id());
  if (sections.empty()) {
    return {
        grpc::StatusCode::FAILED_PRECONDITION,
        "job " + std::to_string(request.id()) +
            " has no stored cross-section yet (one is kept with its first and its last sample)"};
  }
  const storage::CrossSectionRecord& section = request.last() ? sections.back() : sections.front();
  const plot::TankOutline tank = tankOutlineOf(*record);
  plot::FigureOptions options;
  if (request.width_px() != 0) options.width_px = request.width_px();
  if (request.height_px() != 0) options.height_px = request.height_px();
  options.title = "Job " + std::to_string(request.id()) +
                  ": the bed along the axis at N = " + fixedText(section.revolution, 2);
  const auto ellipses = toEllipses(section);
  std::string bytes;
  int marks = 0;
  if (grpc::Status st = drawToBytes(
          *format, "job " + std::to_string(request.id()),
          [&](const std::string& path) {
            return plot::plotCrossSection(path, ellipses, tank, plot::ParticleGlyph::kEllipse,
                                          options);
          },
          &bytes, &marks);
      !st.ok())
    return st;
  out->set_image(std::move(bytes));
  out->set_mime_type(mimeType(*format));
  out->set_points(marks);
  return grpc::Status::OK;
}

}  // namespace ustir::server
