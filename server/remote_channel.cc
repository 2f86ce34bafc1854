#include "server/remote_channel.h"

#include <stdexcept>
#include <thread>

#include "server/worker_wire.h"

namespace ustir::server {

RemoteChannel::RemoteChannel(const std::string& server, RemoteOptions options)
    : server_(server), options_(std::move(options)) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options_.max_message_mb * 1'000'000);
  args.SetMaxSendMessageSize(options_.max_message_mb * 1'000'000);
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!options_.tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = options_.tls_ca_pem;
    credentials = grpc::SslCredentials(ssl);
  }
  stub_ = v1::WorkerService::NewStub(grpc::CreateCustomChannel(server, credentials, args));
}

void RemoteChannel::context(grpc::ClientContext& ctx, std::chrono::milliseconds deadline) const {
  ctx.set_deadline(std::chrono::system_clock::now() + deadline);
  if (!options_.token.empty()) ctx.AddMetadata("authorization", "Bearer " + options_.token);
}

template <typename Request, typename Call>
LeaseAnswer RemoteChannel::send(const Lease& lease, const Request& request, Call call) {
  bytes_sent_ += static_cast<std::int64_t>(request.ByteSizeLong());
  const auto give_up = std::chrono::steady_clock::now() + lease.lease_timeout;
  for (;;) {
    grpc::ClientContext ctx;
    // A checkpoint of many grains takes a while on a slow link: the call
    // may take as long as the lease lasts.
    context(ctx, lease.lease_timeout);
    v1::LeaseReply reply;
    const grpc::Status status = call(ctx, request, reply);
    if (status.ok()) {
      said_unreachable_ = false;
      return fromProto(reply.action());
    }
    const bool transient = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                           status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    if (options_.log && !said_unreachable_.exchange(true)) {
      options_.log("job " + std::to_string(lease.job_id) + ": ustird at " + server_ +
                   " did not take a report (" + status.error_message() + ")" +
                   (transient ? "; trying again until the lease expires" : ""));
    }
    if (!transient || std::chrono::steady_clock::now() >= give_up) return LeaseAnswer::kLost;
    std::this_thread::sleep_for(
        std::min(lease.heartbeat_interval, std::chrono::milliseconds(1000)));
  }
}

std::optional<Lease> RemoteChannel::lease(const WorkerInfo& worker,
                                          std::chrono::milliseconds wait) {
  v1::LeaseRequest request;
  *request.mutable_worker() = toProto(worker);
  grpc::ClientContext ctx;
  context(ctx, std::chrono::milliseconds(30000));
  v1::LeaseResponse response;
  const grpc::Status status = stub_->Lease(&ctx, request, &response);
  if (status.ok() && response.granted()) {
    said_unreachable_ = false;
    return fromProto(response);
  }
  // A worker ustird will never take (a wrong token, a bad name, a daemon
  // without the worker service) stops here rather than asking forever.
  const auto code = status.error_code();
  if (code == grpc::StatusCode::UNAUTHENTICATED || code == grpc::StatusCode::PERMISSION_DENIED ||
      code == grpc::StatusCode::INVALID_ARGUMENT || code == grpc::StatusCode::UNIMPLEMENTED ||
      code == grpc::StatusCode::RESOURCE_EXHAUSTED) {
    throw std::runtime_error("ustird at " + server_ +
                             " refused this worker: " + status.error_message());
  }
  if (!status.ok() && options_.log && !said_unreachable_.exchange(true)) {
    options_.log("ustird at " + server_ + " did not answer a lease request (" +
                 status.error_message() + "); asking again");
  }
  // Nothing to run (or no daemon): wait before asking again.
  std::this_thread::sleep_for(wait);
  return std::nullopt;
}

LeaseAnswer RemoteChannel::heartbeat(const Lease& lease) {
  // Not retried: the next heartbeat is the retry.
  grpc::ClientContext ctx;
  context(ctx, lease.heartbeat_interval * 2);
  v1::LeaseReply reply;
  const grpc::Status status = stub_->Heartbeat(&ctx, toProto(lease), &reply);
  return status.ok() ? fromProto(reply.action()) : LeaseAnswer::kGo;
}

LeaseAnswer RemoteChannel::running(const Lease& lease, int total_samples, bool resumed,
                                   bool filling) {
  v1::RunningReport r;
  *r.mutable_lease() = toProto(lease);
  r.set_total_samples(total_samples);
  r.set_resumed(resumed);
  r.set_filling(filling);
  return send(lease, r, [&](grpc::ClientContext& c, const auto& q, v1::LeaseReply& a) {
    return stub_->ReportRunning(&c, q, &a);
  });
}

LeaseAnswer RemoteChannel::fill(const Lease& lease, const core::FillProgress& progress) {
  v1::FillReport r;
  *r.mutable_lease() = toProto(lease);
  *r.mutable_progress() = toProto(progress);
  // Progress only: not retried, and one that does not get through costs
  // nothing (the heartbeat tells whether the lease stands).
  grpc::ClientContext ctx;
  context(ctx, lease.heartbeat_interval * 2);
  v1::LeaseReply reply;
  bytes_sent_ += static_cast<std::int64_t>(r.ByteSizeLong());
  const grpc::Status status = stub_->ReportFill(&ctx, r, &reply);
  return status.ok() ? fromProto(reply.action()) : LeaseAnswer::kGo;
}

LeaseAnswer RemoteChannel::bed(const Lease& lease, std::vector<std::uint8_t> data, int particles) {
  v1::BedReport r;
  *r.mutable_lease() = toProto(lease);
  r.set_data(std::string(data.begin(), data.end()));
  r.set_particles(particles);
  return send(lease, r, [&](grpc::ClientContext& c, const auto& q, v1::LeaseReply& a) {
    return stub_->ReportBed(&c, q, &a);
  });
}

LeaseAnswer RemoteChannel::sample(const Lease& lease, SampleReport report) {
  const v1::SampleReport r = toProto(lease, report);
  return send(lease, r, [&](grpc::ClientContext& c, const auto& q, v1::LeaseReply& a) {
    return stub_->ReportSample(&c, q, &a);
  });
}

LeaseAnswer RemoteChannel::finish(const Lease& lease, FinishReport report) {
  const v1::FinishReport r = toProto(lease, report);
  return send(lease, r, [&](grpc::ClientContext& c, const auto& q, v1::LeaseReply& a) {
    return stub_->Finish(&c, q, &a);
  });
}

LeaseAnswer RemoteChannel::handBack(const Lease& lease, int samples_done,
                                    std::vector<std::uint8_t> checkpoint) {
  v1::HandBackReport r;
  *r.mutable_lease() = toProto(lease);
  r.set_samples_done(samples_done);
  r.set_checkpoint(std::string(checkpoint.begin(), checkpoint.end()));
  return send(lease, r, [&](grpc::ClientContext& c, const auto& q, v1::LeaseReply& a) {
    return stub_->HandBack(&c, q, &a);
  });
}

}  // namespace ustir::server
