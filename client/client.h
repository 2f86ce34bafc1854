// The ustir-client commands, each a thin function over one or two RPCs of
// ustir.v1.JobService. Output goes to the given streams: human tables by
// default, protobuf's own JSON mapping with --json. Each returns the process
// exit code.
#pragma once

#include <grpcpp/grpcpp.h>

#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ustir/v1/jobs.grpc.pb.h"
#include "ustir/v1/worker.grpc.pb.h"

namespace ustir::client {

enum ExitCode : int {
  kOk = 0,
  kFailed = 1,       // the server answered with an error
  kUsage = 2,        // a bad argument, CLI11's parse errors included
  kUnavailable = 3,  // the daemon cannot be reached
  kJobFailed = 4,    // watch/--follow: the job ended failed or cancelled
};

struct Output {
  std::ostream& out;
  std::ostream& err;
  bool json = false;
  bool tty = false;  // draw a live progress bar instead of one line per event
};

// How to reach a daemon beyond plain loopback.
struct Security {
  std::string tls_ca_pem;  // non-empty: TLS, trusting these PEM roots
  std::string token;       // non-empty: sent as "authorization: Bearer <token>"
};

class Client {
 public:
  Client(const std::string& server, Output output, Security security = {});

  int submit(const v1::JobSpec& spec, bool follow);
  int watch(std::int64_t id);
  int list(const v1::ListJobsRequest& filter, bool all_pages);
  int show(std::int64_t id);
  int cancel(std::int64_t id);
  // A failed job carries on from its last checkpoint at the step given
  // (exactly one of the two: a fraction of the Rayleigh time, or s).
  int resume(std::int64_t id, std::optional<double> rayleigh_fraction,
             std::optional<double> time_step_s);
  // held_s0: also fit each run with s0 held there (eq. 10 in a and b).
  int fit(const std::vector<std::int64_t>& ids, std::optional<double> held_s0 = std::nullopt);
  int exportCsv(std::int64_t id, const std::string& path);
  int exportVtk(std::int64_t id, const std::string& dir);
  // S(N) drawn by ustird (RenderSeparationPlot), written as it comes.
  int exportPlot(std::int64_t id, const std::string& path, v1::ImageFormat format);
  int deleteJob(std::int64_t id);
  int prune(double older_than_s);

  // The workers ustird has seen in the last hour (its own threads and
  // ustir-worker processes): host, threads, current job, last heartbeat.
  int workers();

  // --- studies (study.cc) ---
  int studySubmit(const v1::SubmitStudyRequest& request, bool follow);
  // Polls the study until every job has ended, printing each job's
  // progress as it changes; kJobFailed if one failed or was cancelled.
  int studyWatch(std::int64_t id);
  int studyList();
  // Cancels every job of the study that has not ended (queued ones at
  // once, running ones within a sample).
  int studyCancel(std::int64_t id);
  // Per job the fits of eq. (10) beside Table 2; eq. (11) pooled; and for
  // a sweep, b per combination of the varied settings with the spread
  // between seeds. held: the s0 of the held fits (GetStudyRequest).
  int studyShow(const v1::GetStudyRequest& request);
  int studyExportPlot(const v1::RenderStudyPlotRequest& request, const std::string& path);
  // Studies side by side (a sensitivity study run one quantity at a
  // time): every combination's b (s0 held) with its seeds' spread and its
  // change against the first study's; csv, when not empty, gets the rows.
  int studyCompare(const v1::CompareStudiesRequest& request, const std::string& csv);
  // The comparison drawn by ustird (one row per combination, a dot per seed).
  int studyComparePlot(const v1::RenderComparisonPlotRequest& request, const std::string& path);
  // Every sample of every job, with the job's settings as columns.
  int studyExportCsv(std::int64_t id, const std::string& path);
  // The study's page (index.html) and its figures, drawn by ustird, into dir.
  int studyExportReport(const v1::RenderStudyReportRequest& request, const std::string& dir);

 private:
  int fail(const grpc::Status& status, const std::string& what);
  void context(grpc::ClientContext& ctx) const;    // deadline and token
  void authorize(grpc::ClientContext& ctx) const;  // the token only (streams)
  void printJson(const google::protobuf::Message& message);
  // bytes into the file at path (binary); kOk, or kFailed with the reason
  // on stderr under `what` (the command's name).
  int writeBytes(const std::string& path, const std::string& bytes, const std::string& what);

  bool getStudy(const v1::GetStudyRequest& request, v1::Study* out, const char* what, int* code);

  std::string server_;
  Output o_;
  std::string token_;
  std::unique_ptr<v1::JobService::Stub> stub_;
  std::unique_ptr<v1::WorkerService::Stub> worker_stub_;
};

// "sphere", "ellipsoid", "multisphere" or "multisphere:N" -> ShapeModel.
std::optional<v1::ShapeModel> parseShape(const std::string& text);
// "queued", "running", "done", "failed", "cancelled".
std::optional<v1::JobState> parseState(const std::string& text);
const char* stateName(v1::JobState state);
// The whole file ("" if it cannot be read).
std::string readFile(const std::string& path);
// "90" or "90s", "15m", "12h", "30d", "2w" -> seconds; nullopt if not one of
// those or not > 0.
std::optional<double> parseDuration(const std::string& text);

}  // namespace ustir::client
