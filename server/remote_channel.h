// RemoteChannel: the JobChannel of an ustir-worker process, over gRPC to
// ustird's WorkerService. A report that does not get through (the daemon
// restarting, the network) is tried again until the lease would have
// expired; then the lease is taken as lost: the daemon has queued the job
// again, and the next worker resumes it from its last stored checkpoint.
#pragma once

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <string>

#include "server/lease.h"
#include "ustir/v1/worker.grpc.pb.h"

namespace ustir::server {

struct RemoteOptions {
  std::string token;         // sent as "authorization: Bearer <token>" when set
  std::string tls_ca_pem;    // non-empty: TLS, trusting these roots
  int max_message_mb = 256;  // as ustird's --max-message-mb
  std::function<void(const std::string&)> log;
};

class RemoteChannel final : public JobChannel {
 public:
  // lease() throws std::runtime_error when ustird refuses this worker for
  // good (UNAUTHENTICATED, PERMISSION_DENIED, INVALID_ARGUMENT,
  // UNIMPLEMENTED; RESOURCE_EXHAUSTED: a lease larger than
  // --max-message-mb); a daemon that cannot be reached is asked again.
  RemoteChannel(const std::string& server, RemoteOptions options);

  std::optional<Lease> lease(const WorkerInfo& worker, std::chrono::milliseconds wait) override;
  LeaseAnswer heartbeat(const Lease& lease) override;
  LeaseAnswer running(const Lease& lease, int total_samples, bool resumed, bool filling) override;
  LeaseAnswer fill(const Lease& lease, const core::FillProgress& progress) override;
  LeaseAnswer bed(const Lease& lease, std::vector<std::uint8_t> data, int particles) override;
  LeaseAnswer sample(const Lease& lease, SampleReport report) override;
  LeaseAnswer finish(const Lease& lease, FinishReport report) override;
  LeaseAnswer handBack(const Lease& lease, int samples_done,
                       std::vector<std::uint8_t> checkpoint) override;

  // Bytes of the request messages sent so far (samples and checkpoints).
  std::int64_t bytesSent() const { return bytes_sent_.load(); }

 private:
  // Sends until answered or the lease has surely expired (kLost then).
  template <typename Request, typename Call>
  LeaseAnswer send(const Lease& lease, const Request& request, Call call);
  void context(grpc::ClientContext& ctx, std::chrono::milliseconds deadline) const;

  std::string server_;
  RemoteOptions options_;
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  std::atomic<std::int64_t> bytes_sent_{0};
  std::atomic<bool> said_unreachable_{false};
};

}  // namespace ustir::server
