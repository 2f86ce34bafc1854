// End-to-end support: run the real ustird and ustir-client binaries
// (paths from CMake) in a temporary directory, and talk to the daemon with
// a real gRPC stub.
#pragma once

#include <fcntl.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/temp_dir.h"
#include "ustir/v1/jobs.grpc.pb.h"

namespace ustir::e2e {

using namespace std::chrono_literals;

// True when the engine was built without optimisation (Debug) and
// USTIR_E2E_FORCE=1 is not set: each tiny job then takes minutes.
inline bool unoptimizedEngine() {
#ifdef USTIR_E2E_UNOPTIMIZED_ENGINE
  const char* force = std::getenv("USTIR_E2E_FORCE");
  return !(force && std::string(force) == "1");
#else
  return false;
#endif
}

// A temporary directory named ustir-e2e-XXXXXX.
class TempDir : public test_support::TempDir {
 public:
  TempDir() : test_support::TempDir("ustir-e2e") {}
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) out.push_back(line);
  }
  return out;
}

// fork + execv with stdout/stderr to files; never goes through a shell.
inline pid_t spawn(const std::vector<std::string>& argv, const std::string& out_path,
                   const std::string& err_path) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    execv(args[0], args.data());
    _exit(127);
  }
  return pid;
}

// Waits up to timeout; kills the process if it is still running. Returns the
// exit status, or -signal.
inline int waitExit(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  for (;;) {
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      ADD_FAILURE() << "process " << pid << " did not exit in time; killing it";
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(10ms);
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

struct ProcResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class Daemon {
 public:
  Daemon(const TempDir& dir, std::string db, int workers)
      : dir_(dir), db_(std::move(db)), workers_(workers) {}
  ~Daemon() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  void start() {
    const std::string port_file = dir_.file("port");
    std::filesystem::remove(port_file);
    std::vector<std::string> argv = wrapper;
    argv.insert(argv.end(), {USTIRD_PATH, "--listen", "127.0.0.1:0", "--port-file", port_file,
                             "--db", db_, "--workers", std::to_string(workers_), "--threads", "1"});
    argv.insert(argv.end(), extra_args.begin(), extra_args.end());
    pid_ = spawn(argv, dir_.file("ustird.out"), dir_.file("ustird.log"));
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (!std::filesystem::exists(port_file)) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "ustird did not start:\n" << log();
      int status = 0;
      ASSERT_EQ(waitpid(pid_, &status, WNOHANG), 0) << "ustird exited:\n" << log();
      std::this_thread::sleep_for(20ms);
    }
    port_ = std::stoi(slurp(port_file));
    channel_ = grpc::CreateChannel(address(), grpc::InsecureChannelCredentials());
    stub_ = v1::JobService::NewStub(channel_);
  }

  // SIGTERM and wait: ustird checkpoints and exits 0.
  int stop(std::chrono::milliseconds timeout = 30s) {
    kill(pid_, SIGTERM);
    const int code = waitExit(pid_, timeout);
    pid_ = -1;
    return code;
  }

  // SIGKILL and reap: the daemon dies mid-whatever, as in a crash.
  void kill9() {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

  // More ustird flags for the next start().
  std::vector<std::string> extra_args;
  // A command that execs ustird with its arguments (an absolute path first),
  // e.g. {"/usr/bin/prlimit", "--as=4000000000"}; pid() is then ustird's.
  std::vector<std::string> wrapper;

  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  std::string log() const { return slurp(dir_.file("ustird.log")); }
  v1::JobService::Stub& stub() { return *stub_; }

  ProcResult client(std::vector<std::string> args, std::chrono::milliseconds timeout = 120s) {
    return runClient(address(), std::move(args), timeout);
  }

  ProcResult runClient(const std::string& server, std::vector<std::string> args,
                       std::chrono::milliseconds timeout = 120s) {
    std::vector<std::string> argv = {USTIR_CLIENT_PATH, "--server", server};
    argv.insert(argv.end(), args.begin(), args.end());
    const std::string out = dir_.file("client.out"), err = dir_.file("client.err");
    std::filesystem::remove(err);
    const pid_t pid = spawn(argv, out, err);
    ProcResult r;
    r.exit_code = waitExit(pid, timeout);
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }

  v1::Job getJob(std::int64_t id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::JobId req;
    req.set_id(id);
    v1::Job job;
    const grpc::Status s = stub_->GetJob(&ctx, req, &job);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return job;
  }

  // Polls GetJob until pred holds.
  v1::Job waitJob(std::int64_t id, const std::function<bool(const v1::Job&)>& pred,
                  std::chrono::milliseconds timeout = 90s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      v1::Job job = getJob(id);
      if (pred(job)) return job;
      if (std::chrono::steady_clock::now() > deadline) {
        ADD_FAILURE() << "job " << id << " never reached the awaited state; last "
                      << job.ShortDebugString() << "\nustird log:\n"
                      << log();
        return job;
      }
      std::this_thread::sleep_for(50ms);
    }
  }

  struct Watch {
    std::vector<v1::JobEvent> events;
    grpc::Status status;
  };
  Watch watch(std::int64_t id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 120s);
    v1::JobId req;
    req.set_id(id);
    auto reader = stub_->WatchJob(&ctx, req);
    Watch w;
    v1::JobEvent e;
    while (reader->Read(&e)) w.events.push_back(e);
    w.status = reader->Finish();
    return w;
  }

  std::vector<v1::Sample> samples(std::int64_t id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::JobId req;
    req.set_id(id);
    v1::SamplesResponse resp;
    EXPECT_TRUE(stub_->GetSamples(&ctx, req, &resp).ok());
    return {resp.samples().begin(), resp.samples().end()};
  }

 private:
  const TempDir& dir_;
  std::string db_;
  int workers_;
  pid_t pid_ = -1;
  int port_ = 0;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::JobService::Stub> stub_;
};

template <typename M>
M parseJson(const std::string& json) {
  M m;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &m);
  EXPECT_TRUE(status.ok()) << status.ToString() << " in: " << json;
  return m;
}

inline std::vector<v1::JobState> statesOf(const std::vector<v1::JobEvent>& events) {
  std::vector<v1::JobState> out;
  for (const auto& e : events) {
    if (e.has_state()) out.push_back(e.state().state());
  }
  return out;
}

inline std::vector<v1::Sample> samplesOf(const std::vector<v1::JobEvent>& events) {
  std::vector<v1::Sample> out;
  for (const auto& e : events) {
    if (e.has_sample()) out.push_back(e.sample().sample());
  }
  return out;
}

}  // namespace ustir::e2e
