// The JobService as plain functions over the JobManager (after TensorFlow
// Serving's *_impl.cc): each takes a request, fills a response and returns a
// status. service.cc wires them to gRPC's callback API; tests call them
// directly too.
#pragma once

#include <grpcpp/support/status.h>

#include <string>
#include <vector>

#include "server/job_manager.h"
#include "ustir/v1/jobs.pb.h"

namespace ustir::server {

// client names the submitter for the per-client queue limit (empty: none).
grpc::Status submitJobImpl(JobManager& jobs, const v1::JobSpec& spec, v1::Job* out,
                           const std::string& client = {});
grpc::Status getJobImpl(JobManager& jobs, const v1::JobId& id, v1::Job* out);
grpc::Status listJobsImpl(JobManager& jobs, const v1::ListJobsRequest& request,
                          v1::ListJobsResponse* out);
grpc::Status cancelJobImpl(JobManager& jobs, const v1::JobId& id, v1::Job* out);
grpc::Status resumeJobImpl(JobManager& jobs, const v1::ResumeJobRequest& request, v1::Job* out);
grpc::Status fitJobsImpl(JobManager& jobs, const v1::FitJobsRequest& request,
                         v1::FitJobsResponse* out);
grpc::Status getSamplesImpl(JobManager& jobs, const v1::JobId& id, v1::SamplesResponse* out);
grpc::Status getTrajectoriesImpl(JobManager& jobs, const v1::JobId& id,
                                 v1::TrajectoriesResponse* out);
grpc::Status getVelocityFieldsImpl(JobManager& jobs, const v1::JobId& id,
                                   v1::VelocityFieldsResponse* out);
grpc::Status getSnapshotsImpl(JobManager& jobs, const v1::JobId& id,
                              std::vector<v1::Snapshot>* out);
// Draws S(N) with ustir::plot into a private temporary directory and
// returns the file's bytes; the fit curve when eq. (10) fits the samples.
grpc::Status renderSeparationPlotImpl(JobManager& jobs, const v1::RenderPlotRequest& request,
                                      v1::PlotImage* out);

grpc::Status submitStudyImpl(JobManager& jobs, const v1::SubmitStudyRequest& request,
                             v1::Study* out, const std::string& client = {});
// The study's jobs with their fits of eq. (10), free and with s0 held, and
// eq. (11) over the done ones, beside the paper's Table 2.
grpc::Status getStudyImpl(JobManager& jobs, const v1::GetStudyRequest& request, v1::Study* out);
grpc::Status listStudiesImpl(JobManager& jobs, const v1::ListStudiesRequest& request,
                             v1::ListStudiesResponse* out);
// Fig. 9 of a study: every job's S(N) and fit, the paper's curve dashed.
grpc::Status renderStudyPlotImpl(JobManager& jobs, const v1::RenderStudyPlotRequest& request,
                                 v1::PlotImage* out);
// Studies side by side: every study's combinations, each one's b against
// the first combination of the first study (the reference).
grpc::Status compareStudiesImpl(JobManager& jobs, const v1::CompareStudiesRequest& request,
                                v1::CompareStudiesResponse* out);
// CompareStudies drawn (plot::plotSpread): a row per combination, a dot
// per seed's b; FAILED_PRECONDITION while no job is done with a fit.
grpc::Status renderComparisonPlotImpl(JobManager& jobs,
                                      const v1::RenderComparisonPlotRequest& request,
                                      v1::PlotImage* out);

// The study's report page (index.html) and its figures, one file each.
grpc::Status renderStudyReportImpl(JobManager& jobs, const v1::RenderStudyReportRequest& request,
                                   std::vector<v1::ReportFile>* out);

// One job's bed along the axis at its first (or last) sample.
grpc::Status renderCrossSectionImpl(JobManager& jobs, const v1::RenderCrossSectionRequest& request,
                                    v1::PlotImage* out);

grpc::Status deleteJobImpl(JobManager& jobs, const v1::JobId& id, v1::DeleteJobResponse* out);
grpc::Status pruneJobsImpl(JobManager& jobs, const v1::PruneJobsRequest& request,
                           v1::PruneJobsResponse* out);

// Runs an impl, turning a storage or other exception into INTERNAL so that a
// failing disk answers the call instead of taking down the daemon.
template <typename F>
grpc::Status guarded(F&& impl) {
  try {
    return impl();
  } catch (const std::exception& e) {
    return {grpc::StatusCode::INTERNAL, e.what()};
  }
}

}  // namespace ustir::server
