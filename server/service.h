// JobServiceImpl: the gRPC callback-API shim (gRPC proposal L67) over
// service_impl.h. Handlers never block: unary calls answer from storage at
// once, and WatchJob / GetSnapshots are write reactors that are woken by the
// job's EventLog instead of waiting on it.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "server/job_manager.h"
#include "ustir/v1/jobs.grpc.pb.h"
#include "ustir/v1/worker.grpc.pb.h"

namespace ustir::server {

struct ServiceOptions {
  // When set, every call must carry "authorization: Bearer <token>";
  // others are UNAUTHENTICATED.
  std::string token;
  // Open WatchJob streams per client (its address) at most: each holds a
  // reactor and a cursor for as long as the client keeps it open.
  int max_watches_per_client = 16;
};

// Open streams per client, counted as they open and close.
class StreamCounter {
 public:
  // Takes a slot for client unless it holds `limit` already.
  bool acquire(const std::string& client, int limit);
  void release(const std::string& client);

 private:
  std::mutex mutex_;
  std::map<std::string, int> open_;
};

// OK, or UNAUTHENTICATED when `token` is set and the call does not carry it
// as "authorization: Bearer <token>".
grpc::Status authorizeToken(const grpc::CallbackServerContext* ctx, const std::string& token);

class JobServiceImpl final : public v1::JobService::CallbackService {
 public:
  explicit JobServiceImpl(JobManager& jobs, ServiceOptions options = {})
      : jobs_(jobs), options_(std::move(options)) {}

  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* ctx, const v1::JobSpec* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::JobId* request,
                                   v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx,
                                     const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerUnaryReactor* ResumeJob(grpc::CallbackServerContext* ctx,
                                      const v1::ResumeJobRequest* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* ctx, const v1::JobId* request,
                                      v1::Job* response) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* ctx,
                                                   const v1::JobId* request) override;
  grpc::ServerUnaryReactor* FitJobs(grpc::CallbackServerContext* ctx,
                                    const v1::FitJobsRequest* request,
                                    v1::FitJobsResponse* response) override;
  grpc::ServerUnaryReactor* GetSamples(grpc::CallbackServerContext* ctx, const v1::JobId* request,
                                       v1::SamplesResponse* response) override;
  grpc::ServerUnaryReactor* GetTrajectories(grpc::CallbackServerContext* ctx,
                                            const v1::JobId* request,
                                            v1::TrajectoriesResponse* response) override;
  grpc::ServerUnaryReactor* GetVelocityFields(grpc::CallbackServerContext* ctx,
                                              const v1::JobId* request,
                                              v1::VelocityFieldsResponse* response) override;
  grpc::ServerWriteReactor<v1::Snapshot>* GetSnapshots(grpc::CallbackServerContext* ctx,
                                                       const v1::JobId* request) override;
  grpc::ServerUnaryReactor* RenderSeparationPlot(grpc::CallbackServerContext* ctx,
                                                 const v1::RenderPlotRequest* request,
                                                 v1::PlotImage* response) override;

  grpc::ServerUnaryReactor* DeleteJob(grpc::CallbackServerContext* ctx, const v1::JobId* request,
                                      v1::DeleteJobResponse* response) override;
  grpc::ServerUnaryReactor* PruneJobs(grpc::CallbackServerContext* ctx,
                                      const v1::PruneJobsRequest* request,
                                      v1::PruneJobsResponse* response) override;

  grpc::ServerUnaryReactor* SubmitStudy(grpc::CallbackServerContext* ctx,
                                        const v1::SubmitStudyRequest* request,
                                        v1::Study* response) override;
  grpc::ServerUnaryReactor* GetStudy(grpc::CallbackServerContext* ctx,
                                     const v1::GetStudyRequest* request,
                                     v1::Study* response) override;
  grpc::ServerUnaryReactor* ListStudies(grpc::CallbackServerContext* ctx,
                                        const v1::ListStudiesRequest* request,
                                        v1::ListStudiesResponse* response) override;
  grpc::ServerUnaryReactor* RenderStudyPlot(grpc::CallbackServerContext* ctx,
                                            const v1::RenderStudyPlotRequest* request,
                                            v1::PlotImage* response) override;
  grpc::ServerUnaryReactor* CompareStudies(grpc::CallbackServerContext* ctx,
                                           const v1::CompareStudiesRequest* request,
                                           v1::CompareStudiesResponse* response) override;
  grpc::ServerUnaryReactor* RenderComparisonPlot(grpc::CallbackServerContext* ctx,
                                                 const v1::RenderComparisonPlotRequest* request,
                                                 v1::PlotImage* response) override;
  grpc::ServerUnaryReactor* RenderCrossSection(grpc::CallbackServerContext* ctx,
                                               const v1::RenderCrossSectionRequest* request,
                                               v1::PlotImage* response) override;
  grpc::ServerWriteReactor<v1::ReportFile>* RenderStudyReport(
      grpc::CallbackServerContext* ctx, const v1::RenderStudyReportRequest* request) override;

 private:
  // OK, or UNAUTHENTICATED when a token is required and the call lacks it.
  grpc::Status authorize(const grpc::CallbackServerContext* ctx) const;

  JobManager& jobs_;
  ServiceOptions options_;
  std::shared_ptr<StreamCounter> watches_ = std::make_shared<StreamCounter>();
};

// The worker protocol (worker.proto) over the manager's JobChannel: the
// calls of ustir-worker processes. Every handler answers at once (Lease too:
// an empty queue is granted = false, and the worker asks again).
class WorkerServiceImpl final : public v1::WorkerService::CallbackService {
 public:
  WorkerServiceImpl(JobManager& jobs, std::string token) : jobs_(jobs), token_(std::move(token)) {}

  grpc::ServerUnaryReactor* Lease(grpc::CallbackServerContext* ctx, const v1::LeaseRequest* request,
                                  v1::LeaseResponse* response) override;
  grpc::ServerUnaryReactor* Heartbeat(grpc::CallbackServerContext* ctx, const v1::LeaseRef* request,
                                      v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* ReportRunning(grpc::CallbackServerContext* ctx,
                                          const v1::RunningReport* request,
                                          v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* ReportFill(grpc::CallbackServerContext* ctx,
                                       const v1::FillReport* request,
                                       v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* ReportBed(grpc::CallbackServerContext* ctx,
                                      const v1::BedReport* request,
                                      v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* ReportSample(grpc::CallbackServerContext* ctx,
                                         const v1::SampleReport* request,
                                         v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* Finish(grpc::CallbackServerContext* ctx,
                                   const v1::FinishReport* request,
                                   v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* HandBack(grpc::CallbackServerContext* ctx,
                                     const v1::HandBackReport* request,
                                     v1::LeaseReply* response) override;
  grpc::ServerUnaryReactor* ListWorkers(grpc::CallbackServerContext* ctx,
                                        const v1::ListWorkersRequest* request,
                                        v1::ListWorkersResponse* response) override;

 private:
  JobManager& jobs_;
  std::string token_;
};

}  // namespace ustir::server
