// ustir-worker: runs ustird's queued jobs on this machine. It leases one job
// at a time over gRPC (ustir.v1.WorkerService), runs it with the DEM core on
// --threads threads, reports every sample with the checkpoint taken right
// after it, and heartbeats; on SIGTERM or SIGINT it hands back a checkpoint
// of where its job is and leaves. A worker that dies without a word loses
// its lease after ustird's --lease-timeout, and the job resumes from its
// last sample on another worker.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <iterator>
#include <mutex>
#include <thread>

#include "core/parallel/executor.h"
#include "server/job_runner.h"
#include "server/remote_channel.h"

namespace {

std::string readTrimmed(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  return text;
}

std::string hostName() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

std::mutex log_mutex;
void logLine(const std::string& line) {
  std::lock_guard lock(log_mutex);
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  std::cerr << stamp << " " << line << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ustir-worker: runs jobs of ustird's queue on this machine, one at a time.\n"
      "Leaves on SIGTERM/SIGINT (handing back a checkpoint of its job), after --max-jobs\n"
      "jobs, or when idle for --idle-exit seconds."};
  std::string server = "127.0.0.1:50051";
  std::string name;
  int threads = 0;
  int max_jobs = 0;
  double idle_exit_s = 0;
  double poll_s = 1;
  int max_message_mb = 256;
  std::string tls_ca, token_file;
  app.add_option("--server", server, "ustird address HOST:PORT")
      ->envname("USTIR_SERVER")
      ->capture_default_str();
  app.add_option("--name", name, "this worker's name, unique among ustird's (default HOST:PID)");
  app.add_option("--threads", threads, "threads per job (default: this machine's cores)")
      ->check(CLI::Range(0, 1024));
  app.add_option("--max-jobs", max_jobs, "leave after this many jobs (0: no limit)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit", idle_exit_s,
                 "leave when no job came for this many seconds (0: never; a pilot job)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--poll", poll_s, "seconds between lease requests while the queue is empty")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 60.0));
  app.add_option("--max-message-mb", max_message_mb, "as ustird's --max-message-mb [MB]")
      ->capture_default_str()
      ->check(CLI::Range(4, 2000));
  app.add_option("--tls-ca", tls_ca, "PEM roots to trust: talk TLS to ustird")
      ->check(CLI::ExistingFile);
  app.add_option("--token-file", token_file,
                 "file holding the bearer token ustird requires (or set USTIR_TOKEN)")
      ->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);

  if (name.empty()) name = hostName() + ":" + std::to_string(getpid());
  if (threads == 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  ustir::server::RemoteOptions remote;
  if (!tls_ca.empty()) remote.tls_ca_pem = readTrimmed(tls_ca);
  if (!token_file.empty()) {
    remote.token = readTrimmed(token_file);
  } else if (const char* token = std::getenv("USTIR_TOKEN"); token && *token) {
    remote.token = token;
  }
  remote.max_message_mb = max_message_mb;
  remote.log = logLine;

  // Signals go to one thread that sigwait()s; blocked before any thread
  // (gRPC's, the executor's) is created so that they inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::atomic<bool> stop{false};
  std::atomic<bool> done{false};
  std::thread waiter([&] {
    int signal_number = 0;
    sigwait(&signals, &signal_number);
    if (done) return;
    logLine(name + ": " + (signal_number == SIGINT ? "SIGINT" : "SIGTERM") +
            ", handing back and leaving");
    stop = true;
  });

  ustir::server::RemoteChannel channel(server, remote);
  std::unique_ptr<ustir::core::Executor> executor;
  if (threads > 1) {
    executor = std::make_unique<ustir::core::ThreadPoolExecutor>(threads);
  } else {
    executor = std::make_unique<ustir::core::SerialExecutor>();
  }
  ustir::server::WorkerLoopOptions options;
  options.info = {name, hostName(), threads, false};
  options.max_jobs = max_jobs;
  options.idle_exit = std::chrono::milliseconds(static_cast<long>(idle_exit_s * 1000));
  options.poll = std::chrono::milliseconds(static_cast<long>(poll_s * 1000));
  options.log = logLine;
  logLine(name + ": serving ustird at " + server + " with " + std::to_string(threads) +
          " thread(s)");
  const ustir::server::Engine engine = ustir::server::realEngine();
  int ran = 0;
  int code = 0;
  try {
    ran = ustir::server::runWorker(channel, engine, *executor, stop, options);
  } catch (const std::exception& e) {
    logLine(name + ": " + e.what());
    code = 1;
  }
  logLine(name + ": leaving after " + std::to_string(ran) + " job(s), " +
          std::to_string(channel.bytesSent()) + " bytes sent");
  done = true;
  if (!stop) pthread_kill(waiter.native_handle(), SIGTERM);
  waiter.join();
  return code;
}
