// End to end: ustird with no workers of its own (--workers 0) and three
// ustir-worker processes on loopback. A worker killed mid-job (SIGKILL: no
// word, no hand-back) loses its lease, and the job resumes from its last
// sample's checkpoint on another worker; a worker stopped with SIGTERM
// hands back a checkpoint of where it is. Either way the job's samples are
// bit for bit those of an uninterrupted run in a daemon's own worker.
#include <gtest/gtest.h>

#include <map>

#include "tests/server/e2e_support.h"
#include "ustir/v1/worker.grpc.pb.h"

namespace ustir::e2e {
namespace {

// 80 spheres, 3 revolutions at 120 rpm, 4 samples per revolution: 13 samples
// of a second or so each.
const std::vector<std::string> kJob = {"--json",
                                       "submit",
                                       "--rpm",
                                       "120",
                                       "--revs",
                                       "3",
                                       "--particles",
                                       "80",
                                       "--shape",
                                       "sphere",
                                       "--samples-per-rev",
                                       "4"};

class Workers {
 public:
  Workers(const TempDir& dir, const std::string& server) : dir_(dir), server_(server) {}
  ~Workers() {
    for (auto& [name, pid] : pids_) {
      if (pid > 0) {
        kill(pid, SIGKILL);
        waitpid(pid, nullptr, 0);
      }
    }
  }
  void start(const std::string& name) {
    pids_[name] = spawn(
        {USTIR_WORKER_PATH, "--server", server_, "--name", name, "--threads", "1", "--poll", "0.1"},
        dir_.file(name + ".out"), dir_.file(name + ".log"));
  }
  void kill9(const std::string& name) {
    kill(pids_.at(name), SIGKILL);
    waitpid(pids_.at(name), nullptr, 0);
    pids_[name] = -1;
  }
  int term(const std::string& name) {
    kill(pids_.at(name), SIGTERM);
    const int code = waitExit(pids_.at(name), 60s);
    pids_[name] = -1;
    return code;
  }
  std::string log(const std::string& name) const { return slurp(dir_.file(name + ".log")); }

 private:
  const TempDir& dir_;
  std::string server_;
  std::map<std::string, pid_t> pids_;
};

void expectSameBits(const std::vector<v1::Sample>& got, const std::vector<v1::Sample>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].index(), static_cast<int>(i)) << "every sample once, in order";
    // Exact equality: the same state bits give the same doubles.
    EXPECT_EQ(got[i].revolution(), want[i].revolution()) << i;
    EXPECT_EQ(got[i].sim_time_s(), want[i].sim_time_s()) << i;
    EXPECT_EQ(got[i].separation_index(), want[i].separation_index()) << i;
    EXPECT_EQ(got[i].lacey_index(), want[i].lacey_index()) << i;
    EXPECT_EQ(got[i].particles_in_slab(), want[i].particles_in_slab()) << i;
    EXPECT_EQ(got[i].particles_lost(), want[i].particles_lost()) << i;
    EXPECT_EQ(got[i].max_overlap_fraction(), want[i].max_overlap_fraction()) << i;
  }
}

std::vector<v1::WorkerInfo> listWorkers(const Daemon& d) {
  auto stub = v1::WorkerService::NewStub(
      grpc::CreateChannel(d.address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + 10s);
  v1::ListWorkersResponse response;
  EXPECT_TRUE(stub->ListWorkers(&ctx, v1::ListWorkersRequest{}, &response).ok());
  return {response.workers().begin(), response.workers().end()};
}

TEST(E2eWorkers, AKilledWorkersJobResumesElsewhereAndEndsWithTheBitsOfAnUninterruptedRun) {
  if (unoptimizedEngine()) GTEST_SKIP() << "engine built without optimisation (Debug)";
  // The uninterrupted run, in a daemon's own worker thread.
  TempDir ref_dir;
  Daemon ref(ref_dir, ref_dir.file("ref.db"), 1);
  ref.start();
  const ProcResult submitted = ref.client(kJob);
  ASSERT_EQ(submitted.exit_code, 0) << submitted.err;
  const auto ref_id = parseJson<v1::Job>(submitted.out).id();
  ASSERT_EQ(statesOf(ref.watch(ref_id).events).back(), v1::JOB_STATE_DONE) << ref.log();
  const auto want = ref.samples(ref_id);
  ASSERT_EQ(want.size(), 13u);
  EXPECT_EQ(ref.getJob(ref_id).worker(), "local-0");

  TempDir dir;
  Daemon d(dir, dir.file("jobs.db"), 0);
  d.extra_args = {"--lease-timeout", "2", "--heartbeat-interval", "0.2"};
  d.start();
  Workers workers(dir, d.address());
  for (const char* name : {"w1", "w2", "w3"}) workers.start(name);
  const ProcResult r = d.client(kJob);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto id = parseJson<v1::Job>(r.out).id();

  // SIGKILL the worker running the job, three samples in.
  const v1::Job at_kill = d.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 3; });
  const std::string killed = at_kill.worker();
  ASSERT_FALSE(killed.empty());
  workers.kill9(killed);
  const auto killed_at = std::chrono::steady_clock::now();
  const v1::Job resumed = d.waitJob(id, [&](const v1::Job& j) {
    return j.state() == v1::JOB_STATE_RUNNING && !j.worker().empty() && j.worker() != killed;
  });
  const double resume_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count();
  std::cout << "[ figure ] worker death to resume elsewhere: " << resume_s
            << " s (lease timeout 2 s)\n";
  // The lease timeout, a reaper tick (timeout / 4) and a worker's poll.
  EXPECT_LT(resume_s, 2.0 + 0.5 + 3.0) << d.log();
  EXPECT_NE(d.log().find("expired"), std::string::npos) << d.log();

  // SIGTERM the next one a few samples on: it hands back where it is.
  const std::string second = resumed.worker();
  d.waitJob(id, [&](const v1::Job& j) { return j.samples_done() >= 7; });
  EXPECT_EQ(workers.term(second), 0) << workers.log(second);
  EXPECT_NE(workers.log(second).find("handed back"), std::string::npos) << workers.log(second);

  const v1::Job done = d.waitJob(id, [](const v1::Job& j) {
    return j.state() == v1::JOB_STATE_DONE || j.state() == v1::JOB_STATE_FAILED;
  });
  ASSERT_EQ(done.state(), v1::JOB_STATE_DONE) << done.error() << "\n" << d.log();
  EXPECT_NE(done.worker(), killed);
  EXPECT_NE(done.worker(), second);
  expectSameBits(d.samples(id), want);

  // The daemon lists the workers it heard from: the survivor (and the two
  // that left, until an hour has passed).
  bool survivor_listed = false;
  for (const auto& w : listWorkers(d)) {
    EXPECT_FALSE(w.local());
    if (w.identity().name() == done.worker()) survivor_listed = true;
  }
  EXPECT_TRUE(survivor_listed);
  const ProcResult listed = d.client({"workers"});
  EXPECT_EQ(listed.exit_code, 0) << listed.err;
  EXPECT_NE(listed.out.find(done.worker()), std::string::npos) << listed.out;
}

// A daemon stopped while remote workers run its jobs takes their
// hand-backs before it exits; the next daemon resumes from them.
TEST(E2eWorkers, ADaemonStoppingTakesTheRemoteWorkersHandBacks) {
  if (unoptimizedEngine()) GTEST_SKIP() << "engine built without optimisation (Debug)";
  TempDir dir;
  Daemon d(dir, dir.file("jobs.db"), 0);
  d.extra_args = {"--lease-timeout", "3", "--heartbeat-interval", "0.2"};
  d.start();
  Workers workers(dir, d.address());
  workers.start("w1");
  const ProcResult r = d.client(kJob);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto id = parseJson<v1::Job>(r.out).id();
  d.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 2; });
  ASSERT_EQ(d.stop(), 0) << d.log();
  EXPECT_NE(d.log().find("checkpointed after"), std::string::npos) << d.log();
  EXPECT_NE(workers.log("w1").find("handed back"), std::string::npos) << workers.log("w1");

  // A daemon with its own worker picks the job up from the hand-back.
  Daemon again(dir, dir.file("jobs.db"), 1);
  again.start();
  const v1::Job done = again.waitJob(id, [](const v1::Job& j) {
    return j.state() == v1::JOB_STATE_DONE || j.state() == v1::JOB_STATE_FAILED;
  });
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.error();
  EXPECT_EQ(done.samples_done(), 13);
  EXPECT_NE(again.log().find("resuming from checkpoint"), std::string::npos) << again.log();
}

// A pilot worker: --max-jobs ends it after its jobs, --idle-exit when the
// queue has been empty that long; both exit 0.
TEST(E2eWorkers, MaxJobsAndIdleExitEndAWorkerCleanly) {
  if (unoptimizedEngine()) GTEST_SKIP() << "engine built without optimisation (Debug)";
  TempDir dir;
  Daemon d(dir, dir.file("jobs.db"), 0);
  d.start();
  std::vector<std::string> tiny = {"--json", "submit",      "--rpm", "120",     "--revs",
                                   "0.5",    "--particles", "40",    "--shape", "sphere"};
  const auto a = parseJson<v1::Job>(d.client(tiny).out).id();
  const auto b = parseJson<v1::Job>(d.client(tiny).out).id();
  const pid_t one = spawn({USTIR_WORKER_PATH, "--server", d.address(), "--name", "one", "--threads",
                           "1", "--poll", "0.1", "--max-jobs", "1"},
                          dir.file("one.out"), dir.file("one.log"));
  EXPECT_EQ(waitExit(one, 60s), 0) << slurp(dir.file("one.log"));
  EXPECT_EQ(d.getJob(a).state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(d.getJob(b).state(), v1::JOB_STATE_QUEUED) << "it took one job only";

  const auto started = std::chrono::steady_clock::now();
  const pid_t pilot = spawn({USTIR_WORKER_PATH, "--server", d.address(), "--name", "pilot",
                             "--threads", "1", "--poll", "0.1", "--idle-exit", "1"},
                            dir.file("pilot.out"), dir.file("pilot.log"));
  EXPECT_EQ(waitExit(pilot, 60s), 0) << slurp(dir.file("pilot.log"));
  EXPECT_EQ(d.getJob(b).state(), v1::JOB_STATE_DONE) << "it ran the job that was queued";
  EXPECT_GE(std::chrono::steady_clock::now() - started, 1s) << "then idled a second";
  EXPECT_NE(slurp(dir.file("pilot.log")).find("idle, leaving"), std::string::npos);
}

// A worker ustird refuses for good (no token where one is required) says
// why and exits 1 instead of asking forever.
TEST(E2eWorkers, AWorkerWithoutTheTokenIsRefusedAndExits) {
  if (unoptimizedEngine()) GTEST_SKIP() << "engine built without optimisation (Debug)";
  TempDir dir;
  {
    std::ofstream token(dir.file("token"));
    token << "a-long-enough-secret-for-the-test\n";
  }
  Daemon d(dir, dir.file("jobs.db"), 0);
  d.extra_args = {"--token-file", dir.file("token")};
  d.start();
  const pid_t bare = spawn({USTIR_WORKER_PATH, "--server", d.address(), "--name", "bare"},
                           dir.file("bare.out"), dir.file("bare.log"));
  EXPECT_EQ(waitExit(bare, 30s), 1);
  EXPECT_NE(slurp(dir.file("bare.log")).find("token"), std::string::npos)
      << slurp(dir.file("bare.log"));
  const pid_t good = spawn({USTIR_WORKER_PATH, "--server", d.address(), "--name", "good",
                            "--token-file", dir.file("token"), "--idle-exit", "0.5"},
                           dir.file("good.out"), dir.file("good.log"));
  EXPECT_EQ(waitExit(good, 30s), 0) << slurp(dir.file("good.log"));
}

}  // namespace
}  // namespace ustir::e2e
