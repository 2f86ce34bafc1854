// ustird: the ustir job daemon. gRPC on 127.0.0.1:50051 by default, jobs in
// a SQLite file under the XDG data directory, N worker threads each with its
// own thread pool. SIGINT/SIGTERM: stop accepting, checkpoint running jobs,
// exit 0; the next start resumes them.
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <pthread.h>
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <thread>

#include "core/study/fill.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "plot/plot.h"
#include "server/db_lock.h"
#include "server/job_manager.h"
#include "server/service.h"
#include "server/translate.h"
#include "storage/job_store.h"

namespace {

// $XDG_DATA_HOME/ustir/ustir.db, else ~/.local/share/ustir/ustir.db.
std::string defaultDbPath() {
  std::filesystem::path base;
  if (const char* xdg = std::getenv("XDG_DATA_HOME"); xdg && *xdg) {
    base = xdg;
  } else if (const char* home = std::getenv("HOME"); home && *home) {
    base = std::filesystem::path(home) / ".local" / "share";
  } else {
    base = ".";
  }
  return (base / "ustir" / "ustir.db").string();
}

// A whole file without trailing white space ("" if it cannot be read).
std::string readTrimmed(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  return text;
}

// Whether HOST:PORT can only be reached from this machine.
bool isLoopback(const std::string& listen) {
  const auto colon = listen.rfind(':');
  std::string host = colon == std::string::npos ? listen : listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

void logToStderr(const std::string& line) {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  localtime_r(&t, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%d %H:%M:%S", &tm);
  std::cerr << stamp << " " << line << std::endl;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ustird: the ustir DEM mixing job daemon (gRPC service ustir.v1.JobService)"};
  std::string listen = "127.0.0.1:50051";
  std::string db_path = defaultDbPath();
  int workers = 1;
  int threads = 0;
  std::string port_file;
  app.add_option("--listen", listen, "HOST:PORT to serve gRPC on (port 0 picks a free one)")
      ->capture_default_str();
  app.add_option("--db", db_path, "SQLite database file")->capture_default_str();
  app.add_option("--workers", workers,
                 "local workers: jobs run at once in this process (0: none, only "
                 "ustir-worker processes run jobs)")
      ->capture_default_str()
      ->check(CLI::Range(0, 256));
  app.add_option("--threads", threads,
                 "threads per job of a local worker (default: hardware cores / workers)")
      ->check(CLI::Range(0, 1024));
  double lease_timeout_s = 15, heartbeat_s = 2;
  int max_message_mb = 256;
  const std::string worker_group = "Remote workers (ustir-worker)";
  app.add_option("--lease-timeout", lease_timeout_s,
                 "seconds without word from a remote worker before its job goes back to the "
                 "queue, to resume from its last checkpoint elsewhere")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 3600.0))
      ->group(worker_group);
  app.add_option("--heartbeat-interval", heartbeat_s,
                 "seconds between a remote worker's heartbeats (below --lease-timeout)")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 600.0))
      ->group(worker_group);
  app.add_option("--max-message-mb", max_message_mb,
                 "largest gRPC message taken or sent [MB]: a worker's sample carries the run's "
                 "checkpoint (about 1 MB per 1000 grains)")
      ->capture_default_str()
      ->check(CLI::Range(4, 2000))
      ->group(worker_group);
  app.add_option("--port-file", port_file,
                 "write the port actually bound to this file once serving (for --listen :0)");

  // What one job may cost; admitJob (server/admission.h) checks every spec
  // against these at submit and before a stored job runs.
  ustir::server::JobManagerOptions options;
  ustir::server::DaemonLimits& limits = options.limits;
  std::int64_t max_job_memory_mb = limits.max_memory_bytes / 1'000'000;
  std::int64_t max_db_mb = 0;
  const std::string limits_group = "Limits (a job above one is refused at submit)";
  app.add_option("--max-particles", limits.max_particles, "grains per job")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{2}, std::int64_t{10'000'000}))
      ->group(limits_group);
  app.add_option("--max-steps", limits.max_steps,
                 "time steps per job (fill at its time-out + stirring)")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{1'000'000'000'000}))
      ->group(limits_group);
  app.add_option("--max-grain-steps", limits.max_grain_steps, "time steps x grains per job")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 1e16))
      ->group(limits_group);
  app.add_option("--max-samples", limits.max_samples, "separation-index samples per job")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{100'000'000}))
      ->group(limits_group);
  app.add_option("--max-trajectory-points", limits.max_trajectory_points,
                 "trajectory points per job, all tracked particles together")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{0}, std::int64_t{1'000'000'000}))
      ->group(limits_group);
  app.add_option("--max-grid-cells", limits.max_grid_cells, "separation grid cells, nx x ny")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{100'000'000}))
      ->group(limits_group);
  app.add_option("--max-velocity-cells", limits.max_velocity_cells,
                 "velocity-field cells per job, all fields together")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{0}, std::int64_t{1'000'000'000}))
      ->group(limits_group);
  app.add_option("--max-job-memory-mb", max_job_memory_mb, "estimated memory of one job [MB]")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{10'000'000}))
      ->group(limits_group);
  app.add_option("--max-queued", options.max_queued, "jobs waiting for a worker")
      ->capture_default_str()
      ->check(CLI::Range(1, 1'000'000))
      ->group(limits_group);
  app.add_option("--max-resumes", options.max_resumes,
                 "times a job is resumed after the daemon died running it, then failed")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000))
      ->group(limits_group);
  app.add_option("--max-db-mb", max_db_mb,
                 "cap on the database file [MB]; a write past it fails the job (0 = none)")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{0}, std::int64_t{100'000'000}))
      ->group(limits_group);
  app.add_option("--max-queued-per-client", options.max_queued_per_client,
                 "jobs waiting for a worker from one client address")
      ->capture_default_str()
      ->check(CLI::Range(1, 1'000'000))
      ->group(limits_group);
  ustir::server::ServiceOptions service_options;
  app.add_option("--max-watches-per-client", service_options.max_watches_per_client,
                 "open WatchJob streams from one client address")
      ->capture_default_str()
      ->check(CLI::Range(1, 100'000))
      ->group(limits_group);
  app.add_option("--max-spec-bytes", limits.max_spec_bytes, "size of one serialized JobSpec [B]")
      ->capture_default_str()
      ->check(CLI::Range(std::int64_t{256}, std::int64_t{16'000'000}))
      ->group(limits_group);

  const std::string security_group = "Security (required for a --listen beyond loopback)";
  std::string tls_cert, tls_key, token_file;
  bool insecure = false;
  app.add_option("--tls-cert", tls_cert, "PEM certificate chain to serve TLS with")
      ->check(CLI::ExistingFile)
      ->group(security_group);
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile)
      ->group(security_group);
  app.add_option("--token-file", token_file,
                 "file holding the bearer token every call must carry (authorization: Bearer)")
      ->check(CLI::ExistingFile)
      ->group(security_group);
  app.add_flag("--insecure", insecure,
               "allow a --listen beyond loopback without TLS and a token (a trusted network)")
      ->group(security_group);
  CLI11_PARSE(app, argc, argv);
  limits.max_memory_bytes = max_job_memory_mb * 1'000'000;

  if (tls_cert.empty() != tls_key.empty()) {
    std::cerr << "ustird: --tls-cert and --tls-key go together\n";
    return 2;
  }
  if (!token_file.empty()) {
    service_options.token = readTrimmed(token_file);
    if (service_options.token.empty()) {
      std::cerr << "ustird: --token-file " << token_file << " is empty or unreadable\n";
      return 2;
    }
  }
  // Beyond loopback anyone on the network can submit, cancel and delete:
  // without TLS a token would travel in clear, so both are required.
  if (!isLoopback(listen) && !insecure && (tls_cert.empty() || service_options.token.empty())) {
    std::cerr << "ustird: --listen " << listen
              << " is reachable beyond this machine; give --tls-cert, --tls-key and "
                 "--token-file, or --insecure on a trusted network\n";
    return 2;
  }

  if (threads == 0) {
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    threads = std::max(1, cores / std::max(1, workers));
  }

  // Signals go to one thread that sigwait()s; block them before any thread
  // (gRPC's, the workers') is created so that they inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  // The lock comes first: opening the store may migrate or VACUUM the file,
  // which must not happen under another daemon's feet.
  ustir::server::DatabaseLock db_lock;
  std::unique_ptr<ustir::storage::JobStore> store;
  try {
    const auto parent = std::filesystem::path(db_path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent);
    if (std::string error; !db_lock.acquire(db_path, &error)) {
      std::cerr << "ustird: " << error << "\n";
      return 1;
    }
    store = std::make_unique<ustir::storage::JobStore>(db_path);
    // Refuse to start on a database that cannot be written (read-only file
    // or directory, full disk) rather than accept jobs that cannot be kept.
    store->probeWritable(ustir::server::nowMs());
    store->setMaxBytes(max_db_mb * 1'000'000);
  } catch (const std::exception& e) {
    std::cerr << "ustird: cannot use database " << db_path << " (it must be writable): " << e.what()
              << "\n";
    return 1;
  }

  ustir::server::Engine engine = ustir::server::realEngine();

  if (heartbeat_s >= lease_timeout_s) {
    std::cerr << "ustird: --heartbeat-interval " << heartbeat_s
              << " s must be below --lease-timeout " << lease_timeout_s << " s\n";
    return 2;
  }
  options.lease_timeout = std::chrono::milliseconds(static_cast<long>(lease_timeout_s * 1000));
  options.heartbeat_interval = std::chrono::milliseconds(static_cast<long>(heartbeat_s * 1000));
  options.workers = workers;
  options.threads_per_job = threads;
  options.log = logToStderr;
  // Set once the server is built; a storage failure before that (during
  // recovery) is reported by jobs.start() throwing.
  std::atomic<grpc::Server*> serving{nullptr};
  options.on_storage_failure = [&serving](const std::string&) {
    if (grpc::Server* s = serving.load()) s->GetHealthCheckService()->SetServingStatus(false);
  };
  ustir::server::JobManager jobs(*store, std::move(engine), options);
  ustir::server::JobServiceImpl service(jobs, service_options);
  ustir::server::WorkerServiceImpl worker_service(jobs, service_options.token);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!tls_cert.empty()) {
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({readTrimmed(tls_key), readTrimmed(tls_cert)});
    credentials = grpc::SslServerCredentials(ssl);
  }
  builder.AddListeningPort(listen, credentials, &port);
  // gRPC binds with SO_REUSEPORT by default on Linux, so a second daemon on
  // the same port would bind it too and take half the calls; off, the bind
  // fails and the second daemon exits.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.RegisterService(&service);
  builder.RegisterService(&worker_service);
  // A worker's sample carries the run's checkpoint and its lease the bed
  // or checkpoint to start from: a few MB for 5000 grains.
  builder.SetMaxReceiveMessageSize(max_message_mb * 1'000'000);
  builder.SetMaxSendMessageSize(max_message_mb * 1'000'000);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    std::cerr << "ustird: cannot listen on " << listen
              << " (is another process, maybe another ustird, serving on it?)\n";
    return 1;
  }
  serving = server.get();
  try {
    jobs.start();
  } catch (const std::exception& e) {
    std::cerr << "ustird: cannot recover jobs: " << e.what() << "\n";
    server->Shutdown();
    return 1;
  }
  const std::string host = listen.substr(0, listen.rfind(':'));
  logToStderr("ustird: listening on " + host + ":" + std::to_string(port) + ", database " +
              db_path + ", " + std::to_string(workers) + " worker(s) x " + std::to_string(threads) +
              " thread(s)");
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << port << "\n";
    std::filesystem::rename(tmp, port_file);  // readers never see half a file
  }

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  logToStderr(std::string("ustird: ") + (signal_number == SIGINT ? "SIGINT" : "SIGTERM") +
              ", shutting down");

  server->GetHealthCheckService()->SetServingStatus(false);
  // Workers checkpoint and hand their jobs back (remote ones over the
  // still-open server; every open watch stream then ends), then the server
  // stops taking calls.
  jobs.shutdown();
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  server->Wait();
  // Cairo's and fontconfig's process-wide font caches (filled by the first
  // plot), freed so that a leak checker sees a clean exit.
  ustir::plot::releaseProcessCaches();
  logToStderr("ustird: stopped");
  return 0;
}
