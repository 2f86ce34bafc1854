#include "server/service.h"

#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "server/event_log.h"
#include "server/service_impl.h"
#include "server/translate.h"
#include "server/worker_wire.h"

namespace ustir::server {

namespace {

// Answers with impl's status, or with `auth` (not OK) without running it.
template <typename F>
grpc::ServerUnaryReactor* answer(grpc::CallbackServerContext* ctx, const grpc::Status& auth,
                                 F&& impl) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  reactor->Finish(auth.ok() ? guarded(std::forward<F>(impl)) : auth);
  return reactor;
}

// The client a call comes from, for the per-client limits: its address
// without the port ("ipv4:127.0.0.1", "ipv6:[::1]").
std::string clientOf(const grpc::CallbackServerContext* ctx) {
  const std::string peer = ctx->peer();
  const auto colon = peer.rfind(':');
  const auto first = peer.find(':');
  return colon != std::string::npos && colon != first ? peer.substr(0, colon) : peer;
}

// Compares without an early exit, so that the time taken does not tell how
// much of a guessed token was right.
bool sameSecret(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i) {
    diff |= static_cast<unsigned char>(a[i] ^ (i < b.size() ? b[i] : 0));
  }
  return diff == 0;
}

// A stream that ends at once with a status (e.g. NOT_FOUND).
template <typename T>
class FinishedWriter final : public grpc::ServerWriteReactor<T> {
 public:
  explicit FinishedWriter(const grpc::Status& status) { this->Finish(status); }
  void OnDone() override { delete this; }
};

class WatchReactor;

// Lets an EventLog wake a reactor without owning it; OnDone detaches it.
class ReactorWaker final : public Waker {
 public:
  explicit ReactorWaker(WatchReactor* reactor) : reactor_(reactor) {}
  void wake() override;
  void detach() {
    std::lock_guard lock(mutex_);
    reactor_ = nullptr;
  }

 private:
  std::mutex mutex_;
  WatchReactor* reactor_;
};

// Streams a job's EventLog from the first event on, one write in flight at
// a time, at the client's pace: the job never waits for it, and a client
// that stops reading only holds its own cursor.
class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  // The stream holds one of client's slots in `watches` until it is done.
  WatchReactor(std::shared_ptr<EventLog> log, std::shared_ptr<StreamCounter> watches,
               std::string client)
      : log_(std::move(log)),
        waker_(std::make_shared<ReactorWaker>(this)),
        watches_(std::move(watches)),
        client_(std::move(client)) {
    pump();
  }

  void OnWriteDone(bool ok) override {
    {
      std::lock_guard lock(mutex_);
      writing_ = false;
      if (ok) ++cursor_;
    }
    if (!ok) {
      finishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "watcher went away"));
      return;
    }
    pump();
  }

  void OnCancel() override {
    std::unique_lock lock(mutex_);
    cancelled_ = true;
    if (writing_) return;  // OnWriteDone(false) follows and finishes
    lock.unlock();
    finishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "watch cancelled"));
  }

  void OnDone() override {
    waker_->detach();
    watches_->release(client_);
    delete this;
  }

  // Writes the next event if there is one and no write is in flight, ends
  // the stream if the log has ended, or waits to be woken.
  void pump() {
    std::unique_lock lock(mutex_);
    if (writing_ || finished_ || cancelled_) return;
    JobEvent event;
    switch (log_->poll(cursor_, &event, waker_)) {
      case EventLog::Poll::kReady:
        writing_ = true;
        message_ = toProto(event);
        lock.unlock();
        StartWrite(&message_);
        return;
      case EventLog::Poll::kPending:
        return;
      case EventLog::Poll::kEnded:
        break;
    }
    lock.unlock();
    switch (log_->end()) {
      case EventLog::End::kFinished:
      case EventLog::End::kNone:
        finishOnce(grpc::Status::OK);
        return;
      case EventLog::End::kAborted:
        finishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                "ustird is stopping; the job resumes when it starts again"));
        return;
    }
  }

 private:
  void finishOnce(const grpc::Status& status) {
    {
      std::lock_guard lock(mutex_);
      if (finished_) return;
      finished_ = true;
    }
    Finish(status);
  }

  std::shared_ptr<EventLog> log_;
  std::shared_ptr<ReactorWaker> waker_;
  std::shared_ptr<StreamCounter> watches_;
  std::string client_;
  std::mutex mutex_;
  std::size_t cursor_ = 0;
  bool writing_ = false;
  bool finished_ = false;
  bool cancelled_ = false;
  v1::JobEvent message_;
};

void ReactorWaker::wake() {
  std::lock_guard lock(mutex_);
  if (reactor_) reactor_->pump();
}

// Writes a fixed list of messages, one at a time.
template <typename T>
class ListWriter final : public grpc::ServerWriteReactor<T> {
 public:
  explicit ListWriter(std::vector<T> items) : items_(std::move(items)) { next(); }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      this->Finish(grpc::Status(grpc::StatusCode::CANCELLED, "reader went away"));
      return;
    }
    next();
  }
  void OnDone() override { delete this; }

 private:
  void next() {
    if (index_ < items_.size()) {
      this->StartWrite(&items_[index_++]);
    } else {
      this->Finish(grpc::Status::OK);
    }
  }
  std::vector<T> items_;
  std::size_t index_ = 0;
};

}  // namespace

bool StreamCounter::acquire(const std::string& client, int limit) {
  std::lock_guard lock(mutex_);
  int& open = open_[client];
  if (open >= limit) return false;
  ++open;
  return true;
}

void StreamCounter::release(const std::string& client) {
  std::lock_guard lock(mutex_);
  const auto it = open_.find(client);
  if (it != open_.end() && --it->second <= 0) open_.erase(it);
}

grpc::Status JobServiceImpl::authorize(const grpc::CallbackServerContext* ctx) const {
  return authorizeToken(ctx, options_.token);
}

grpc::Status authorizeToken(const grpc::CallbackServerContext* ctx, const std::string& token) {
  if (token.empty()) return grpc::Status::OK;
  const auto& metadata = ctx->client_metadata();
  const auto it = metadata.find("authorization");
  const std::string given =
      it == metadata.end() ? std::string() : std::string(it->second.data(), it->second.size());
  if (sameSecret(given, "Bearer " + token)) return grpc::Status::OK;
  return {grpc::StatusCode::UNAUTHENTICATED,
          it == metadata.end() ? "ustird requires a bearer token: set USTIR_TOKEN or --token-file"
                               : "the bearer token is not the one ustird was given"};
}

grpc::ServerUnaryReactor* JobServiceImpl::SubmitJob(grpc::CallbackServerContext* ctx,
                                                    const v1::JobSpec* request, v1::Job* response) {
  return answer(ctx, authorize(ctx),
                [&] { return submitJobImpl(jobs_, *request, response, clientOf(ctx)); });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetJob(grpc::CallbackServerContext* ctx,
                                                 const v1::JobId* request, v1::Job* response) {
  return answer(ctx, authorize(ctx), [&] { return getJobImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::ListJobs(grpc::CallbackServerContext* ctx,
                                                   const v1::ListJobsRequest* request,
                                                   v1::ListJobsResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return listJobsImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::ResumeJob(grpc::CallbackServerContext* ctx,
                                                    const v1::ResumeJobRequest* request,
                                                    v1::Job* response) {
  return answer(ctx, authorize(ctx), [&] { return resumeJobImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::CancelJob(grpc::CallbackServerContext* ctx,
                                                    const v1::JobId* request, v1::Job* response) {
  return answer(ctx, authorize(ctx), [&] { return cancelJobImpl(jobs_, *request, response); });
}

grpc::ServerWriteReactor<v1::JobEvent>* JobServiceImpl::WatchJob(grpc::CallbackServerContext* ctx,
                                                                 const v1::JobId* request) {
  if (grpc::Status auth = authorize(ctx); !auth.ok()) {
    return new FinishedWriter<v1::JobEvent>(auth);
  }
  std::shared_ptr<EventLog> log;
  const grpc::Status status = guarded([&] {
    log = jobs_.watch(request->id());
    return log ? grpc::Status::OK
               : grpc::Status(grpc::StatusCode::NOT_FOUND,
                              "no job " + std::to_string(request->id()));
  });
  if (!status.ok()) return new FinishedWriter<v1::JobEvent>(status);
  const std::string client = clientOf(ctx);
  if (!watches_->acquire(client, options_.max_watches_per_client)) {
    return new FinishedWriter<v1::JobEvent>(grpc::Status(
        grpc::StatusCode::RESOURCE_EXHAUSTED,
        "client " + client + " has " + std::to_string(options_.max_watches_per_client) +
            " watch streams open, the daemon's limit per client (--max-watches-per-client); "
            "close one first"));
  }
  return new WatchReactor(std::move(log), watches_, client);
}

grpc::ServerUnaryReactor* JobServiceImpl::FitJobs(grpc::CallbackServerContext* ctx,
                                                  const v1::FitJobsRequest* request,
                                                  v1::FitJobsResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return fitJobsImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetSamples(grpc::CallbackServerContext* ctx,
                                                     const v1::JobId* request,
                                                     v1::SamplesResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return getSamplesImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetTrajectories(grpc::CallbackServerContext* ctx,
                                                          const v1::JobId* request,
                                                          v1::TrajectoriesResponse* response) {
  return answer(ctx, authorize(ctx),
                [&] { return getTrajectoriesImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetVelocityFields(grpc::CallbackServerContext* ctx,
                                                            const v1::JobId* request,
                                                            v1::VelocityFieldsResponse* response) {
  return answer(ctx, authorize(ctx),
                [&] { return getVelocityFieldsImpl(jobs_, *request, response); });
}

grpc::ServerWriteReactor<v1::Snapshot>* JobServiceImpl::GetSnapshots(
    grpc::CallbackServerContext* ctx, const v1::JobId* request) {
  if (grpc::Status auth = authorize(ctx); !auth.ok()) return new FinishedWriter<v1::Snapshot>(auth);
  std::vector<v1::Snapshot> snapshots;
  const grpc::Status status =
      guarded([&] { return getSnapshotsImpl(jobs_, *request, &snapshots); });
  if (!status.ok()) return new FinishedWriter<v1::Snapshot>(status);
  return new ListWriter<v1::Snapshot>(std::move(snapshots));
}

grpc::ServerUnaryReactor* JobServiceImpl::RenderSeparationPlot(grpc::CallbackServerContext* ctx,
                                                               const v1::RenderPlotRequest* request,
                                                               v1::PlotImage* response) {
  return answer(ctx, authorize(ctx),
                [&] { return renderSeparationPlotImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::DeleteJob(grpc::CallbackServerContext* ctx,
                                                    const v1::JobId* request,
                                                    v1::DeleteJobResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return deleteJobImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::PruneJobs(grpc::CallbackServerContext* ctx,
                                                    const v1::PruneJobsRequest* request,
                                                    v1::PruneJobsResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return pruneJobsImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::SubmitStudy(grpc::CallbackServerContext* ctx,
                                                      const v1::SubmitStudyRequest* request,
                                                      v1::Study* response) {
  return answer(ctx, authorize(ctx),
                [&] { return submitStudyImpl(jobs_, *request, response, clientOf(ctx)); });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetStudy(grpc::CallbackServerContext* ctx,
                                                   const v1::GetStudyRequest* request,
                                                   v1::Study* response) {
  return answer(ctx, authorize(ctx), [&] { return getStudyImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::ListStudies(grpc::CallbackServerContext* ctx,
                                                      const v1::ListStudiesRequest* request,
                                                      v1::ListStudiesResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return listStudiesImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::RenderStudyPlot(grpc::CallbackServerContext* ctx,
                                                          const v1::RenderStudyPlotRequest* request,
                                                          v1::PlotImage* response) {
  return answer(ctx, authorize(ctx),
                [&] { return renderStudyPlotImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::CompareStudies(grpc::CallbackServerContext* ctx,
                                                         const v1::CompareStudiesRequest* request,
                                                         v1::CompareStudiesResponse* response) {
  return answer(ctx, authorize(ctx), [&] { return compareStudiesImpl(jobs_, *request, response); });
}

grpc::ServerUnaryReactor* JobServiceImpl::RenderComparisonPlot(
    grpc::CallbackServerContext* ctx, const v1::RenderComparisonPlotRequest* request,
    v1::PlotImage* response) {
  return answer(ctx, authorize(ctx),
                [&] { return renderComparisonPlotImpl(jobs_, *request, response); });
}

grpc::ServerWriteReactor<v1::ReportFile>* JobServiceImpl::RenderStudyReport(
    grpc::CallbackServerContext* ctx, const v1::RenderStudyReportRequest* request) {
  if (grpc::Status auth = authorize(ctx); !auth.ok())
    return new FinishedWriter<v1::ReportFile>(auth);
  std::vector<v1::ReportFile> files;
  const grpc::Status status =
      guarded([&] { return renderStudyReportImpl(jobs_, *request, &files); });
  if (!status.ok()) return new FinishedWriter<v1::ReportFile>(status);
  return new ListWriter<v1::ReportFile>(std::move(files));
}

grpc::ServerUnaryReactor* JobServiceImpl::RenderCrossSection(
    grpc::CallbackServerContext* ctx, const v1::RenderCrossSectionRequest* request,
    v1::PlotImage* response) {
  return answer(ctx, authorize(ctx),
                [&] { return renderCrossSectionImpl(jobs_, *request, response); });
}

// --- the worker protocol ---

namespace {

template <typename F>
grpc::ServerUnaryReactor* reply(grpc::CallbackServerContext* ctx, const std::string& token,
                                v1::LeaseReply* response, F&& call) {
  return answer(ctx, authorizeToken(ctx, token), [&] {
    response->set_action(toProto(call()));
    return grpc::Status::OK;
  });
}

grpc::Status invalid(const std::string& why) {
  return {grpc::StatusCode::INVALID_ARGUMENT, why};
}

}  // namespace

grpc::ServerUnaryReactor* WorkerServiceImpl::Lease(grpc::CallbackServerContext* ctx,
                                                   const v1::LeaseRequest* request,
                                                   v1::LeaseResponse* response) {
  return answer(ctx, authorizeToken(ctx, token_), [&] {
    if (request->worker().name().empty()) return invalid("worker.name: a worker needs a name");
    WorkerInfo worker = fromProto(request->worker());
    if (worker.name.rfind("local-", 0) == 0)
      return invalid("worker.name: 'local-' names ustird's own workers");
    const auto lease = jobs_.lease(worker, std::chrono::milliseconds(0));
    *response = lease ? toProto(*lease, true) : toProto(server::Lease{}, false);
    return grpc::Status::OK;
  });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::Heartbeat(grpc::CallbackServerContext* ctx,
                                                       const v1::LeaseRef* request,
                                                       v1::LeaseReply* response) {
  return reply(ctx, token_, response, [&] { return jobs_.heartbeat(leaseOf(*request)); });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ReportRunning(grpc::CallbackServerContext* ctx,
                                                           const v1::RunningReport* r,
                                                           v1::LeaseReply* response) {
  return reply(ctx, token_, response, [&] {
    return jobs_.running(leaseOf(r->lease()), r->total_samples(), r->resumed(), r->filling());
  });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ReportFill(grpc::CallbackServerContext* ctx,
                                                        const v1::FillReport* r,
                                                        v1::LeaseReply* response) {
  return reply(ctx, token_, response,
               [&] { return jobs_.fill(leaseOf(r->lease()), fromProto(r->progress())); });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ReportBed(grpc::CallbackServerContext* ctx,
                                                       const v1::BedReport* r,
                                                       v1::LeaseReply* response) {
  return reply(ctx, token_, response, [&] {
    return jobs_.bed(leaseOf(r->lease()), {r->data().begin(), r->data().end()}, r->particles());
  });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ReportSample(grpc::CallbackServerContext* ctx,
                                                          const v1::SampleReport* r,
                                                          v1::LeaseReply* response) {
  return reply(ctx, token_, response,
               [&] { return jobs_.sample(leaseOf(r->lease()), fromProto(*r)); });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::Finish(grpc::CallbackServerContext* ctx,
                                                    const v1::FinishReport* r,
                                                    v1::LeaseReply* response) {
  auto report = fromProto(*r);
  if (!report) {
    return answer(ctx, authorizeToken(ctx, token_),
                  [] { return invalid("state: a job ends DONE, FAILED or CANCELLED"); });
  }
  return reply(ctx, token_, response,
               [&] { return jobs_.finish(leaseOf(r->lease()), std::move(*report)); });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::HandBack(grpc::CallbackServerContext* ctx,
                                                      const v1::HandBackReport* r,
                                                      v1::LeaseReply* response) {
  return reply(ctx, token_, response, [&] {
    return jobs_.handBack(leaseOf(r->lease()), r->samples_done(),
                          {r->checkpoint().begin(), r->checkpoint().end()});
  });
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ListWorkers(grpc::CallbackServerContext* ctx,
                                                         const v1::ListWorkersRequest*,
                                                         v1::ListWorkersResponse* response) {
  return answer(ctx, authorizeToken(ctx, token_), [&] {
    for (const WorkerStatus& w : jobs_.workers()) *response->add_workers() = toProto(w);
    return grpc::Status::OK;
  });
}

}  // namespace ustir::server
