// JobServiceImpl: the gRPC callback-API shim (gRPC proposal L67) over
// service_impl.h. Handlers never block: unary calls answer from storage at
// once, and WatchJob / GetSnapshots are write reactors that are woken by the
// job's EventLog instead of waiting on it.
#pragma once

#include "server/job_manager.h"
#include "ustir/v1/jobs.grpc.pb.h"

namespace ustir::server {

class JobServiceImpl final : public v1::JobService::CallbackService {
 public:
  explicit JobServiceImpl(JobManager& jobs) : jobs_(jobs) {}

  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* ctx, const v1::JobSpec* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::JobId* request,
                                   v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx,
                                     const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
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

 private:
  JobManager& jobs_;
};

}  // namespace ustir::server
