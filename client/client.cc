#include "client/client.h"

#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/time_util.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "client/format.h"

namespace ustir::client {

using google::protobuf::util::TimeUtil;

namespace {

constexpr auto kUnaryDeadline = std::chrono::seconds(30);

std::string shapeText(const v1::ShapeModel& shape) {
  switch (shape.kind()) {
    case v1::SHAPE_KIND_UNSPECIFIED:
      return "default";
    case v1::SHAPE_KIND_SPHERE:
      return "sphere";
    case v1::SHAPE_KIND_ELLIPSOID:
      return "ellipsoid";
    case v1::SHAPE_KIND_MULTISPHERE:
      return shape.has_spheres() ? "multisphere:" + std::to_string(shape.spheres()) : "multisphere";
    case v1::ShapeKind_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::ShapeKind_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  return "?";
}

std::string progressBar(int done, int total, int width) {
  const double f = total > 0 ? std::min(1.0, static_cast<double>(done) / total) : 0.0;
  const int filled = static_cast<int>(std::lround(f * width));
  std::string bar(static_cast<std::size_t>(width) + 2, '.');
  bar.front() = '[';
  bar.back() = ']';
  for (int i = 0; i < filled; ++i) bar[static_cast<std::size_t>(i) + 1] = '#';
  return bar;
}

}  // namespace

const char* stateName(v1::JobState state) {
  switch (state) {
    case v1::JOB_STATE_UNSPECIFIED:
      return "unspecified";
    case v1::JOB_STATE_QUEUED:
      return "queued";
    case v1::JOB_STATE_RUNNING:
      return "running";
    case v1::JOB_STATE_DONE:
      return "done";
    case v1::JOB_STATE_FAILED:
      return "failed";
    case v1::JOB_STATE_CANCELLED:
      return "cancelled";
    case v1::JobState_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::JobState_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  return "?";
}

std::optional<v1::JobState> parseState(const std::string& text) {
  for (v1::JobState s : {v1::JOB_STATE_QUEUED, v1::JOB_STATE_RUNNING, v1::JOB_STATE_DONE,
                         v1::JOB_STATE_FAILED, v1::JOB_STATE_CANCELLED}) {
    if (text == stateName(s)) return s;
  }
  return std::nullopt;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::optional<double> parseDuration(const std::string& text) {
  if (text.empty()) return std::nullopt;
  double unit_s = 1.0;
  std::string digits = text;
  switch (text.back()) {
    case 's':
      unit_s = 1.0;
      break;
    case 'm':
      unit_s = 60.0;
      break;
    case 'h':
      unit_s = 3600.0;
      break;
    case 'd':
      unit_s = 86400.0;
      break;
    case 'w':
      unit_s = 7 * 86400.0;
      break;
    default:
      unit_s = 0.0;  // no unit: seconds
      break;
  }
  if (unit_s != 0.0) {
    digits.pop_back();
  } else {
    unit_s = 1.0;
  }
  if (digits.empty()) return std::nullopt;
  std::size_t used = 0;
  double value = 0;
  try {
    value = std::stod(digits, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != digits.size() || !(value > 0.0) || !std::isfinite(value * unit_s)) {
    return std::nullopt;
  }
  return value * unit_s;
}

std::optional<v1::ShapeModel> parseShape(const std::string& text) {
  v1::ShapeModel shape;
  if (text == "sphere") {
    shape.set_kind(v1::SHAPE_KIND_SPHERE);
  } else if (text == "ellipsoid") {
    shape.set_kind(v1::SHAPE_KIND_ELLIPSOID);
  } else if (text == "multisphere") {
    shape.set_kind(v1::SHAPE_KIND_MULTISPHERE);
  } else if (text.rfind("multisphere:", 0) == 0) {
    shape.set_kind(v1::SHAPE_KIND_MULTISPHERE);
    const std::string n = text.substr(12);
    if (n.empty() || n.find_first_not_of("0123456789") != std::string::npos || n.size() > 4) {
      return std::nullopt;
    }
    shape.set_spheres(std::stoi(n));
  } else {
    return std::nullopt;
  }
  return shape;
}

namespace {

std::shared_ptr<grpc::ChannelCredentials> channelCredentials(const Security& security) {
  if (security.tls_ca_pem.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = security.tls_ca_pem;
  return grpc::SslCredentials(ssl);
}

}  // namespace

Client::Client(const std::string& server, Output output, Security security)
    : server_(server),
      o_(output),
      token_(security.token),
      stub_(v1::JobService::NewStub(grpc::CreateChannel(server, channelCredentials(security)))),
      worker_stub_(
          v1::WorkerService::NewStub(grpc::CreateChannel(server, channelCredentials(security)))) {}

void Client::context(grpc::ClientContext& ctx) const {
  ctx.set_deadline(std::chrono::system_clock::now() + kUnaryDeadline);
  authorize(ctx);
}

void Client::authorize(grpc::ClientContext& ctx) const {
  if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
}

int Client::fail(const grpc::Status& status, const std::string& what) {
  switch (status.error_code()) {
    case grpc::StatusCode::UNAVAILABLE:
      o_.err << "ustir-client: cannot reach ustird at " << server_ << " (" << status.error_message()
             << "); is the daemon running? Set --server or USTIR_SERVER.\n";
      return kUnavailable;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      o_.err << "ustir-client: " << what << ": ustird at " << server_
             << " did not answer in time\n";
      return kUnavailable;
    case grpc::StatusCode::INVALID_ARGUMENT:
      o_.err << "ustir-client: " << what << ": invalid argument: " << status.error_message()
             << "\n";
      return kUsage;
    case grpc::StatusCode::NOT_FOUND:
      o_.err << "ustir-client: " << what << ": " << status.error_message() << "\n";
      return kFailed;
    case grpc::StatusCode::OK:
    case grpc::StatusCode::CANCELLED:
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::ALREADY_EXISTS:
    case grpc::StatusCode::PERMISSION_DENIED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::UNIMPLEMENTED:
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::DATA_LOSS:
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::DO_NOT_USE:
      break;
  }
  o_.err << "ustir-client: " << what << " failed: " << status.error_message() << " (code "
         << status.error_code() << ")\n";
  return kFailed;
}

void Client::printJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  o_.out << json << "\n";
}

int Client::submit(const v1::JobSpec& spec, bool follow) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::Job job;
  const grpc::Status status = stub_->SubmitJob(&ctx, spec, &job);
  if (!status.ok()) return fail(status, "submit");
  if (o_.json) {
    printJson(job);
  } else {
    o_.out << "submitted job " << job.id() << " (" << fixed(job.rpm(), 1) << " rpm, "
           << stateName(job.state()) << ")\n";
  }
  o_.out.flush();
  return follow ? watch(job.id()) : kOk;
}

int Client::watch(std::int64_t id) {
  grpc::ClientContext ctx;
  authorize(ctx);
  v1::JobId request;
  request.set_id(id);
  auto reader = stub_->WatchJob(&ctx, request);
  v1::JobEvent event;
  v1::JobState last = v1::JOB_STATE_UNSPECIFIED;
  std::string error;
  bool bar_open = false;
  auto endBar = [&] {
    if (bar_open) o_.out << "\n";
    bar_open = false;
  };
  // On a terminal a progress line redraws in place; elsewhere one line each.
  auto progressLine = [&](const std::string& line) {
    if (o_.tty) {
      o_.out << "\r" << line << "\x1b[K";
      bar_open = true;
    } else {
      o_.out << line << "\n";
    }
  };
  while (reader->Read(&event)) {
    if (o_.json) {
      printJson(event);
      o_.out.flush();
    }
    switch (event.event_case()) {
      case v1::JobEvent::kState:
        last = event.state().state();
        error = event.state().error();
        if (!o_.json) {
          endBar();
          o_.out << "job " << id << ": " << stateName(last);
          if (!error.empty()) o_.out << ": " << error;
          o_.out << "\n";
        }
        break;
      case v1::JobEvent::kSample:
        if (!o_.json) {
          const auto& s = event.sample().sample();
          const int total = event.sample().total_samples();
          std::ostringstream line;
          line << "job " << id << " " << progressBar(s.index() + 1, total, 24) << " sample "
               << s.index() + 1 << "/" << total << "  rev " << fixed(s.revolution(), 2) << "  S "
               << fixed(s.separation_index(), 4) << "  lost " << s.particles_lost();
          if (s.recoveries() > 0) {
            line << "  recovered " << s.recoveries();
            if (s.pinches() > 0) line << " (" << s.pinches() << " pinches)";
          }
          line << "  ETA " << duration(event.sample().eta_s());
          progressLine(line.str());
        }
        break;
      case v1::JobEvent::kFill:
        if (!o_.json) {
          std::ostringstream line;
          line << "job " << id << ": filling, " << event.fill().particles_poured()
               << " grains poured, t " << fixed(event.fill().sim_time_s(), 3) << " s, KE "
               << event.fill().kinetic_energy_j() << " J";
          progressLine(line.str());
        }
        break;
      case v1::JobEvent::EVENT_NOT_SET:
        break;
    }
    o_.out.flush();
  }
  endBar();
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return fail(status, "watch job " + std::to_string(id));
  switch (last) {
    case v1::JOB_STATE_DONE:
      return kOk;
    case v1::JOB_STATE_FAILED:
    case v1::JOB_STATE_CANCELLED:
      return kJobFailed;
    case v1::JOB_STATE_UNSPECIFIED:
    case v1::JOB_STATE_QUEUED:
    case v1::JOB_STATE_RUNNING:
    case v1::JobState_INT_MIN_SENTINEL_DO_NOT_USE_:
    case v1::JobState_INT_MAX_SENTINEL_DO_NOT_USE_:
      break;
  }
  o_.err << "ustir-client: watch job " << id << ": stream ended while " << stateName(last) << "\n";
  return kFailed;
}

int Client::list(const v1::ListJobsRequest& filter, bool all_pages) {
  v1::ListJobsRequest request = filter;
  v1::ListJobsResponse all;
  for (;;) {
    grpc::ClientContext ctx;
    context(ctx);
    v1::ListJobsResponse page;
    const grpc::Status status = stub_->ListJobs(&ctx, request, &page);
    if (!status.ok()) return fail(status, "list");
    for (const auto& j : page.jobs()) *all.add_jobs() = j;
    all.set_next_page_token(page.next_page_token());
    if (!all_pages || page.next_page_token().empty()) break;
    request.set_page_token(page.next_page_token());
  }
  if (o_.json) {
    printJson(all);
    return kOk;
  }
  o_.out << std::left << std::setw(6) << "ID" << std::setw(11) << "STATE" << std::setw(7) << "RPM"
         << std::setw(7) << "REVS" << std::setw(10) << "PARTICLES" << std::setw(15) << "SHAPE"
         << std::setw(10) << "SAMPLES" << std::setw(9) << "S"
         << "CREATED\n";
  for (const auto& j : all.jobs()) {
    const auto& spec = j.spec();
    o_.out << std::left << std::setw(6) << j.id() << std::setw(11) << stateName(j.state())
           << std::setw(7) << fixed(j.rpm(), 1) << std::setw(7)
           << (spec.has_revolutions() ? fixed(spec.revolutions(), 2) : "15*") << std::setw(10)
           << (spec.has_particle_count() ? std::to_string(spec.particle_count()) : "5000*")
           << std::setw(15) << shapeText(spec.shape()) << std::setw(10)
           << (std::to_string(j.samples_done()) + "/" + std::to_string(j.total_samples()))
           << std::setw(9)
           << (j.has_last_sample() ? fixed(j.last_sample().separation_index(), 4) : "-")
           << timeText(j.created()) << "\n";
  }
  if (!all.next_page_token().empty()) {
    o_.out << "(more: --page-token " << all.next_page_token() << " or --all)\n";
  }
  return kOk;
}

int Client::show(std::int64_t id) {
  v1::JobId request;
  request.set_id(id);
  v1::Job job;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->GetJob(&ctx, request, &job);
    if (!status.ok()) return fail(status, "show");
  }
  if (o_.json) {
    printJson(job);
    return kOk;
  }
  v1::SamplesResponse samples;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->GetSamples(&ctx, request, &samples);
    if (!status.ok()) return fail(status, "show");
  }
  const auto& spec = job.spec();
  o_.out << "job " << job.id() << ": " << stateName(job.state()) << "\n"
         << "  rpm          " << fixed(job.rpm(), 2) << "\n"
         << "  revolutions  " << (spec.has_revolutions() ? fixed(spec.revolutions(), 2) : "default")
         << "\n"
         << "  particles    "
         << (spec.has_particle_count() ? std::to_string(spec.particle_count()) : "default") << "\n"
         << "  shape        " << shapeText(spec.shape()) << "\n"
         << "  created      " << timeText(job.created()) << "\n"
         << "  started      " << timeText(job.started()) << "\n"
         << "  finished     " << timeText(job.finished()) << "\n"
         << "  samples      " << job.samples_done() << "/" << job.total_samples() << "\n";
  if (job.resume_count() > 0) o_.out << "  resumed      " << job.resume_count() << " time(s)\n";
  if (!job.worker().empty()) o_.out << "  worker       " << job.worker() << "\n";
  if (!job.error().empty()) o_.out << "  error        " << job.error() << "\n";
  for (const auto& h : job.step_history()) {
    if (h.kind() == v1::StepStretch::RESUMED) {
      o_.out << "  resumed at   t = " << fixed(h.start_s(), 4) << " s with a step of "
             << h.time_step_s() << " s (was " << h.previous_step_s() << " s)\n";
    } else {
      o_.out << "  finer        t = " << fixed(h.start_s(), 4) << " .. " << fixed(h.end_s(), 4)
             << " s at " << h.time_step_s() << " s (own " << h.previous_step_s()
             << " s) after a fault at t = " << fixed(h.fault_time_s(), 4) << " s: " << h.reason()
             << "\n";
    }
  }
  if (samples.samples_size() > 0) {
    o_.out << "\n  " << std::left << std::setw(7) << "#" << std::setw(9) << "REV" << std::setw(10)
           << "S" << std::setw(10) << "LACEY" << std::setw(8) << "IN_SLAB" << std::setw(6) << "LOST"
           << std::setw(11) << "SIM_T[s]"
           << "WALL[s]\n";
    for (const auto& s : samples.samples()) {
      o_.out << "  " << std::left << std::setw(7) << s.index() << std::setw(9)
             << fixed(s.revolution(), 3) << std::setw(10) << fixed(s.separation_index(), 4)
             << std::setw(10) << fixed(s.lacey_index(), 4) << std::setw(8) << s.particles_in_slab()
             << std::setw(6) << s.particles_lost() << std::setw(11) << fixed(s.sim_time_s(), 4)
             << fixed(s.wall_time_s(), 1) << "\n";
    }
  }
  return kOk;
}

int Client::cancel(std::int64_t id) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::JobId request;
  request.set_id(id);
  v1::Job job;
  const grpc::Status status = stub_->CancelJob(&ctx, request, &job);
  if (!status.ok()) return fail(status, "cancel");
  if (o_.json) {
    printJson(job);
  } else if (job.state() == v1::JOB_STATE_RUNNING) {
    o_.out << "job " << id << ": cancel requested; it stops within one sample\n";
  } else {
    o_.out << "job " << id << ": " << stateName(job.state()) << "\n";
  }
  return kOk;
}

int Client::workers() {
  grpc::ClientContext ctx;
  context(ctx);
  v1::ListWorkersResponse response;
  const grpc::Status status = worker_stub_->ListWorkers(&ctx, v1::ListWorkersRequest{}, &response);
  if (!status.ok()) return fail(status, "workers");
  if (o_.json) {
    printJson(response);
    return kOk;
  }
  const auto now = std::chrono::system_clock::now();
  const auto ago = [&](const google::protobuf::Timestamp& t) {
    const auto then = std::chrono::system_clock::time_point(std::chrono::seconds(t.seconds())) +
                      std::chrono::nanoseconds(t.nanos());
    return fixed(std::chrono::duration<double>(now - then).count(), 1) + " s ago";
  };
  o_.out << "worker                 host              threads  job     jobs taken  last heard\n";
  for (const auto& w : response.workers()) {
    char line[256];
    std::snprintf(line, sizeof line, "%-22s %-17s %7d  %-7s %10d  ", w.identity().name().c_str(),
                  w.identity().host().c_str(), w.identity().threads(),
                  w.job_id() ? std::to_string(w.job_id()).c_str() : "idle", w.jobs_taken());
    o_.out << line << ago(w.last_heartbeat()) << "\n";
  }
  if (response.workers().empty()) o_.out << "(none: ustird --workers 0 and no ustir-worker yet)\n";
  return kOk;
}

int Client::resume(std::int64_t id, std::optional<double> rayleigh_fraction,
                   std::optional<double> time_step_s) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::ResumeJobRequest request;
  request.set_job_id(id);
  if (rayleigh_fraction) request.set_rayleigh_fraction(*rayleigh_fraction);
  if (time_step_s) request.set_time_step_s(*time_step_s);
  v1::Job job;
  const grpc::Status status = stub_->ResumeJob(&ctx, request, &job);
  if (!status.ok()) return fail(status, "resume");
  if (o_.json) {
    printJson(job);
  } else {
    o_.out << "job " << id << ": " << stateName(job.state()) << ", resumes from sample "
           << job.samples_done() << " of " << job.total_samples() << "\n";
  }
  return kOk;
}

int Client::deleteJob(std::int64_t id) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::JobId request;
  request.set_id(id);
  v1::DeleteJobResponse response;
  const grpc::Status status = stub_->DeleteJob(&ctx, request, &response);
  if (!status.ok()) return fail(status, "delete");
  if (o_.json) {
    printJson(response);
  } else {
    o_.out << "job " << id << ": deleted; the database shrank by " << response.bytes_freed()
           << " bytes\n";
  }
  return kOk;
}

int Client::prune(double older_than_s) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::PruneJobsRequest request;
  request.set_older_than_s(older_than_s);
  v1::PruneJobsResponse response;
  const grpc::Status status = stub_->PruneJobs(&ctx, request, &response);
  if (!status.ok()) return fail(status, "prune");
  if (o_.json) {
    printJson(response);
  } else {
    o_.out << "deleted " << response.ids_size() << " finished job(s); the database shrank by "
           << response.bytes_freed() << " bytes\n";
  }
  return kOk;
}

int Client::fit(const std::vector<std::int64_t>& ids, std::optional<double> held_s0) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::FitJobsRequest request;
  for (auto id : ids) request.add_ids(id);
  if (held_s0) request.set_held_s0(*held_s0);
  v1::FitJobsResponse response;
  const grpc::Status status = stub_->FitJobs(&ctx, request, &response);
  if (!status.ok()) return fail(status, "fit");
  if (o_.json) {
    printJson(response);
    return kOk;
  }
  o_.out << "S = s0 + a exp(-b N)   (eq. 10; +- standard error)\n";
  o_.out << std::left << std::setw(6) << "JOB" << std::setw(7) << "RPM" << std::setw(5) << "N"
         << std::setw(19) << "s0" << std::setw(19) << "a" << std::setw(19) << "b"
         << "R^2\n";
  auto pm = [](double v, double se) { return fixed(v, 4) + " +- " + fixed(se, 4); };
  for (const auto& r : response.runs()) {
    o_.out << std::left << std::setw(6) << r.job_id() << std::setw(7) << fixed(r.rpm(), 1)
           << std::setw(5) << r.sample_count();
    if (!r.has_fit()) {
      o_.out << "not fitted: " << r.note() << "\n";
      continue;
    }
    const auto& f = r.fit();
    o_.out << std::setw(19) << pm(f.s0(), f.s0_se()) << std::setw(19) << pm(f.a(), f.a_se())
           << std::setw(19) << pm(f.b(), f.b_se()) << fixed(f.r_squared(), 4) << "\n";
  }
  if (response.has_s0()) {
    o_.out << "pooled over " << response.runs_size()
           << " runs (eq. 11, mean +- SD): s0 = " << pm(response.s0().mean(), response.s0().sd())
           << ", a = " << pm(response.a().mean(), response.a().sd())
           << ", b = " << pm(response.b().mean(), response.b().sd()) << "\n";
  } else {
    o_.out << "pooled coefficients (eq. 11) need at least 2 runs, each fitted\n";
  }
  if (!held_s0) return kOk;
  o_.out << "\nwith s0 held at " << fixed(*held_s0, 4) << ":\n"
         << std::setw(6) << "JOB" << std::setw(7) << "RPM" << std::setw(5) << "N" << std::setw(19)
         << "a" << std::setw(19) << "b"
         << "R^2\n";
  for (const auto& r : response.runs()) {
    const auto& f = r.held_fit();
    o_.out << std::left << std::setw(6) << r.job_id() << std::setw(7) << fixed(r.rpm(), 1)
           << std::setw(5) << r.sample_count() << std::setw(19) << pm(f.a(), f.a_se())
           << std::setw(19) << pm(f.b(), f.b_se()) << fixed(f.r_squared(), 4) << "\n";
  }
  if (response.has_held_a()) {
    o_.out << "pooled over " << response.runs_size() << " runs (eq. 11, mean +- SD): a = "
           << pm(response.held_a().mean(), response.held_a().sd())
           << ", b = " << pm(response.held_b().mean(), response.held_b().sd()) << "\n";
  }
  return kOk;
}

int Client::exportCsv(std::int64_t id, const std::string& path) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::JobId request;
  request.set_id(id);
  v1::SamplesResponse samples;
  const grpc::Status status = stub_->GetSamples(&ctx, request, &samples);
  if (!status.ok()) return fail(status, "export");
  std::ofstream file(path);
  if (!file) {
    o_.err << "ustir-client: export: cannot write " << path << "\n";
    return kFailed;
  }
  file << kSampleCsvColumns << "\n" << std::setprecision(10);
  for (const auto& s : samples.samples()) writeSampleCsv(file, s);
  if (!file.flush()) {
    o_.err << "ustir-client: export: error writing " << path << "\n";
    return kFailed;
  }
  o_.out << "wrote " << samples.samples_size() << " samples of job " << id << " to " << path
         << "\n";
  return kOk;
}

int Client::writeBytes(const std::string& path, const std::string& bytes, const std::string& what) {
  std::ofstream file(path, std::ios::binary);
  if (!file) {
    o_.err << "ustir-client: " << what << ": cannot write " << path << "\n";
    return kFailed;
  }
  file << bytes;
  if (!file.flush()) {
    o_.err << "ustir-client: " << what << ": error writing " << path << "\n";
    return kFailed;
  }
  return kOk;
}

int Client::exportPlot(std::int64_t id, const std::string& path, v1::ImageFormat format) {
  grpc::ClientContext ctx;
  context(ctx);
  v1::RenderPlotRequest request;
  request.set_id(id);
  request.set_format(format);
  v1::PlotImage image;
  const grpc::Status status = stub_->RenderSeparationPlot(&ctx, request, &image);
  if (!status.ok()) return fail(status, "export");
  if (const int code = writeBytes(path, image.image(), "export"); code != kOk) return code;
  o_.out << "wrote the S(N) plot of job " << id << " (" << image.points() << " points"
         << (image.fitted() ? ", eq. 10 fit" : "") << ") to " << path << "\n";
  if (!image.note().empty()) o_.out << "note: " << image.note() << "\n";
  return kOk;
}

int Client::exportVtk(std::int64_t id, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    o_.err << "ustir-client: export: cannot create " << dir << ": " << ec.message() << "\n";
    return kFailed;
  }
  grpc::ClientContext ctx;
  authorize(ctx);
  v1::JobId request;
  request.set_id(id);
  auto reader = stub_->GetSnapshots(&ctx, request);
  v1::Snapshot snapshot;
  int written = 0;
  while (reader->Read(&snapshot)) {
    const auto path = std::filesystem::path(dir) / ("job" + std::to_string(id) + "_rev" +
                                                    std::to_string(snapshot.revolution()) + ".vtk");
    std::ofstream file(path);
    file << snapshot.vtk();
    if (!file.flush()) {
      o_.err << "ustir-client: export: error writing " << path.string() << "\n";
      return kFailed;
    }
    o_.out << "wrote " << path.string() << "\n";
    ++written;
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return fail(status, "export");
  if (written == 0) {
    o_.out << "job " << id << " has no snapshots (submit with --snapshot-revs to keep some)\n";
  }
  return kOk;
}

}  // namespace ustir::client
