// ustir-web: a live page of ustird's jobs in the browser. A gRPC client of
// ustird serving HTTP on loopback: the page (page.h) at /, and a small JSON
// API it polls.
// - GET /api/jobs: every job (ListJobs), protobuf JSON, oldest first.
// - GET /api/jobs/ID: {"job": Job, "samples": SamplesResponse, "fit":
//   FitCoefficients or null}.
// - GET /api/jobs/ID/plot.svg: S(N) with its fit, drawn by ustird.
// - GET /api/jobs/ID/bed.svg: the bed along the axis at the first sample
//   (?at=end: at the last).
// - POST /api/jobs: submit (form fields rpm, revs, particles, shape);
//   answers {"id": ID}.
// - POST /api/jobs/ID/cancel: cancel.
// Errors are the daemon's message with an HTTP status: 400 for a refused
// argument, 404 for an unknown job, 502 when ustird cannot be reached.
#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <httplib.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "ustir/v1/jobs.grpc.pb.h"
#include "web/page.h"

namespace {

using ustir::v1::JobService;

constexpr auto kDeadline = std::chrono::seconds(10);
constexpr int kMaxJobsListed = 1000;

std::string json(const google::protobuf::Message& m) {
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(m, &out, o);
  return out;
}

int httpStatus(const grpc::Status& s) {
  switch (s.error_code()) {
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return 400;
    case grpc::StatusCode::NOT_FOUND:
      return 404;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return 403;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return 502;
    case grpc::StatusCode::OK:
    case grpc::StatusCode::CANCELLED:
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::ALREADY_EXISTS:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::UNIMPLEMENTED:
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::DATA_LOSS:
    case grpc::StatusCode::DO_NOT_USE:
      break;
  }
  return 500;
}

void fail(httplib::Response& res, const grpc::Status& s) {
  res.status = httpStatus(s);
  res.set_content(s.error_message(), "text/plain; charset=utf-8");
}

class Backend {
 public:
  Backend(const std::string& server, std::string token)
      : stub_(JobService::NewStub(grpc::CreateChannel(server, grpc::InsecureChannelCredentials()))),
        token_(std::move(token)) {}

  template <typename Call>
  grpc::Status call(Call&& c) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + kDeadline);
    if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
    return c(*stub_, ctx);
  }

 private:
  std::unique_ptr<JobService::Stub> stub_;
  std::string token_;
};

// A positive number from a form field, or nullopt.
std::optional<double> number(const httplib::Request& req, const char* name) {
  if (!req.has_param(name)) return std::nullopt;
  const std::string v = req.get_param_value(name);
  try {
    std::size_t used = 0;
    const double d = std::stod(v, &used);
    if (used == v.size()) return d;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ustir-web: a live page of ustird's jobs (list, S(N) with its fit as samples arrive, "
      "submit and cancel), served over HTTP for a browser on this machine."};
  std::string server = "127.0.0.1:50051", listen = "127.0.0.1:8080", port_file, token_file;
  app.add_option("--server", server, "ustird address HOST:PORT")
      ->envname("USTIR_SERVER")
      ->capture_default_str();
  app.add_option("--listen", listen, "HTTP address HOST:PORT (port 0: any free one)")
      ->capture_default_str();
  app.add_option("--port-file", port_file, "write the HTTP port here once listening");
  app.add_option("--token-file", token_file, "file holding ustird's bearer token")
      ->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);

  std::string token;
  if (!token_file.empty()) {
    std::ifstream in(token_file);
    std::getline(in, token);
  }
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos) {
    std::cerr << "ustir-web: --listen: expected HOST:PORT, got '" << listen << "'\n";
    return 2;
  }
  const std::string host = listen.substr(0, colon);
  int port = 0;
  try {
    port = std::stoi(listen.substr(colon + 1));
  } catch (const std::exception&) {
    port = -1;
  }
  if (port < 0 || port > 65535) {
    std::cerr << "ustir-web: --listen: bad port in '" << listen << "'\n";
    return 2;
  }

  Backend backend(server, token);
  httplib::Server http;
  http.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(ustir::web::kPage, "text/html; charset=utf-8");
  });
  http.Get("/api/jobs", [&](const httplib::Request&, httplib::Response& res) {
    ustir::v1::ListJobsRequest req;
    req.set_page_size(kMaxJobsListed);
    ustir::v1::ListJobsResponse jobs;
    const grpc::Status s = backend.call(
        [&](JobService::Stub& st, grpc::ClientContext& c) { return st.ListJobs(&c, req, &jobs); });
    if (!s.ok()) return fail(res, s);
    std::string out = "[";
    for (int i = 0; i < jobs.jobs_size(); ++i) out += (i ? "," : "") + json(jobs.jobs(i));
    res.set_content(out + "]", "application/json");
  });
  http.Get(R"(/api/jobs/(\d+))", [&](const httplib::Request& req, httplib::Response& res) {
    ustir::v1::JobId id;
    id.set_id(std::stoll(req.matches[1]));
    ustir::v1::Job job;
    ustir::v1::SamplesResponse samples;
    grpc::Status s = backend.call(
        [&](JobService::Stub& st, grpc::ClientContext& c) { return st.GetJob(&c, id, &job); });
    if (s.ok())
      s = backend.call([&](JobService::Stub& st, grpc::ClientContext& c) {
        return st.GetSamples(&c, id, &samples);
      });
    if (!s.ok()) return fail(res, s);
    ustir::v1::FitJobsRequest fit_req;
    fit_req.add_ids(id.id());
    ustir::v1::FitJobsResponse fit;
    // Too few samples for eq. (10) is not an error of the page.
    const bool fitted = backend
                            .call([&](JobService::Stub& st, grpc::ClientContext& c) {
                              return st.FitJobs(&c, fit_req, &fit);
                            })
                            .ok() &&
                        fit.runs_size() == 1;
    res.set_content("{\"job\":" + json(job) + ",\"samples\":" + json(samples) + ",\"fit\":" +
                        (fitted ? json(fit.runs(0).fit()) : std::string("null")) + "}",
                    "application/json");
  });
  http.Get(R"(/api/jobs/(\d+)/plot\.svg)",
           [&](const httplib::Request& req, httplib::Response& res) {
             ustir::v1::RenderPlotRequest r;
             r.set_id(std::stoll(req.matches[1]));
             r.set_format(ustir::v1::IMAGE_FORMAT_SVG);
             ustir::v1::PlotImage image;
             const grpc::Status s = backend.call([&](JobService::Stub& st, grpc::ClientContext& c) {
               return st.RenderSeparationPlot(&c, r, &image);
             });
             if (!s.ok()) return fail(res, s);
             res.set_content(image.image(), image.mime_type().c_str());
           });
  http.Get(R"(/api/jobs/(\d+)/bed\.svg)", [&](const httplib::Request& req, httplib::Response& res) {
    ustir::v1::RenderCrossSectionRequest r;
    r.set_id(std::stoll(req.matches[1]));
    r.set_format(ustir::v1::IMAGE_FORMAT_SVG);
    r.set_last(req.has_param("at") && req.get_param_value("at") == "end");
    ustir::v1::PlotImage image;
    const grpc::Status s = backend.call([&](JobService::Stub& st, grpc::ClientContext& c) {
      return st.RenderCrossSection(&c, r, &image);
    });
    if (!s.ok()) return fail(res, s);
    res.set_content(image.image(), image.mime_type().c_str());
  });
  http.Post("/api/jobs", [&](const httplib::Request& req, httplib::Response& res) {
    ustir::v1::JobSpec spec;
    const auto rpm = number(req, "rpm");
    if (!rpm) {
      res.status = 400;
      return res.set_content("rpm: give the shaft speed in rev/min", "text/plain");
    }
    spec.set_rpm(*rpm);
    if (auto revs = number(req, "revs")) spec.set_revolutions(*revs);
    if (auto n = number(req, "particles")) spec.set_particle_count(static_cast<int>(*n));
    const std::string shape = req.has_param("shape") ? req.get_param_value("shape") : "";
    if (shape == "sphere") {
      spec.mutable_shape()->set_kind(ustir::v1::SHAPE_KIND_SPHERE);
    } else if (shape == "ellipsoid") {
      spec.mutable_shape()->set_kind(ustir::v1::SHAPE_KIND_ELLIPSOID);
    } else if (shape.rfind("multisphere", 0) == 0) {
      spec.mutable_shape()->set_kind(ustir::v1::SHAPE_KIND_MULTISPHERE);
      if (shape.size() > 12) spec.mutable_shape()->set_spheres(std::atoi(shape.c_str() + 12));
    } else if (!shape.empty()) {
      res.status = 400;
      return res.set_content("shape: sphere, ellipsoid or multisphere:N, got '" + shape + "'",
                             "text/plain");
    }
    spec.mutable_analysis()->set_samples_per_revolution(4);
    ustir::v1::Job job;
    const grpc::Status s = backend.call(
        [&](JobService::Stub& st, grpc::ClientContext& c) { return st.SubmitJob(&c, spec, &job); });
    if (!s.ok()) return fail(res, s);
    res.set_content("{\"id\":" + std::to_string(job.id()) + "}", "application/json");
  });
  http.Post(R"(/api/jobs/(\d+)/cancel)", [&](const httplib::Request& req, httplib::Response& res) {
    ustir::v1::JobId id;
    id.set_id(std::stoll(req.matches[1]));
    ustir::v1::Job job;
    const grpc::Status s = backend.call(
        [&](JobService::Stub& st, grpc::ClientContext& c) { return st.CancelJob(&c, id, &job); });
    if (!s.ok()) return fail(res, s);
    res.set_content(json(job), "application/json");
  });

  const int bound =
      port == 0 ? http.bind_to_any_port(host) : (http.bind_to_port(host, port) ? port : -1);
  if (bound <= 0) {
    std::cerr << "ustir-web: cannot listen on " << listen << "\n";
    return 1;
  }
  if (!port_file.empty()) {
    std::ofstream(port_file + ".tmp") << bound << "\n";
    std::rename((port_file + ".tmp").c_str(), port_file.c_str());
  }
  std::cerr << "ustir-web: http://" << host << ":" << bound << "/ (ustird at " << server << ")\n";
  return http.listen_after_bind() ? 0 : 1;
}
