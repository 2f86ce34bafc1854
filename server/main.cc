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
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "plot/plot.h"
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
  app.add_option("--workers", workers, "jobs run at once")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  app.add_option("--threads", threads, "threads per job (default: hardware cores / workers)")
      ->check(CLI::Range(0, 1024));
  app.add_option("--port-file", port_file,
                 "write the port actually bound to this file once serving (for --listen :0)");
  CLI11_PARSE(app, argc, argv);

  if (threads == 0) {
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    threads = std::max(1, cores / workers);
  }

  // Signals go to one thread that sigwait()s; block them before any thread
  // (gRPC's, the workers') is created so that they inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::unique_ptr<ustir::storage::JobStore> store;
  try {
    const auto parent = std::filesystem::path(db_path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent);
    store = std::make_unique<ustir::storage::JobStore>(db_path);
  } catch (const std::exception& e) {
    std::cerr << "ustird: cannot open database " << db_path << ": " << e.what() << "\n";
    return 1;
  }

  ustir::server::Engine engine;
  engine.create = [](const ustir::core::MixingSpec& spec) {
    return ustir::core::MixingRun::create(spec);
  };
  engine.restore = [](const ustir::core::MixingSpec& spec, const std::vector<std::uint8_t>& ck) {
    return ustir::core::MixingRun::restore(spec, ck);
  };
  engine.validate = [](const ustir::core::MixingSpec& spec) { return ustir::core::validate(spec); };
  engine.decode_spec = ustir::server::decodeSpec;

  ustir::server::JobManagerOptions options;
  options.workers = workers;
  options.threads_per_job = threads;
  options.log = logToStderr;
  ustir::server::JobManager jobs(*store, std::move(engine), options);
  ustir::server::JobServiceImpl service(jobs);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(listen, grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    std::cerr << "ustird: cannot listen on " << listen << "\n";
    return 1;
  }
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
  // Workers checkpoint and stop (and every open watch stream ends with
  // UNAVAILABLE) while the server stops taking new calls.
  std::thread stop_jobs([&] { jobs.shutdown(); });
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  stop_jobs.join();
  server->Wait();
  // Cairo's and fontconfig's process-wide font caches (filled by the first
  // plot), freed so that a leak checker sees a clean exit.
  ustir::plot::releaseProcessCaches();
  logToStderr("ustird: stopped");
  return 0;
}
