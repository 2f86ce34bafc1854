// End to end, as an attacker and a careless user would try it: specs that
// cost too much, a job that keeps killing the daemon, a second daemon on the
// same port or database, bad command lines, and housekeeping.
#include <gtest/gtest.h>

#include <cstdlib>

#include "tests/server/e2e_support.h"

namespace ustir::e2e {
namespace {

std::vector<std::string> tiny(const std::string& revs) {
  return {"--json",
          "submit",
          "--rpm",
          "120",
          "--revs",
          revs,
          "--particles",
          "80",
          "--shape",
          "sphere",
          "--samples-per-rev",
          "4"};
}

bool terminal(const v1::Job& j) {
  return j.state() == v1::JOB_STATE_DONE || j.state() == v1::JOB_STATE_FAILED ||
         j.state() == v1::JOB_STATE_CANCELLED;
}

// Runs ustird with these flags until it exits (or 20 s).
ProcResult runUstird(const TempDir& dir, const std::vector<std::string>& args) {
  std::vector<std::string> argv = {USTIRD_PATH};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string out = dir.file("second.out"), err = dir.file("second.err");
  std::filesystem::remove(err);
  const pid_t pid = spawn(argv, out, err);
  ProcResult r;
  r.exit_code = waitExit(pid, std::chrono::seconds(20));
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

class E2eHardening : public ::testing::Test {
 protected:
  void SetUp() override {
    if (unoptimizedEngine()) GTEST_SKIP() << "engine built without optimisation; see e2e_test.cc";
  }
  TempDir dir_;
};

TEST_F(E2eHardening, CostlySpecsAreRefusedNamingTheFieldAndTheLimit) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.start();
  struct Probe {
    std::vector<std::string> args;
    std::string field;
  };
  const std::vector<Probe> probes = {
      {{"--grid-nx", "65536", "--grid-ny", "65536"}, "grid_nx"},
      {{"--grid-nx", "2147483647", "--grid-ny", "1"}, "grid_nx"},
      {{"--particles", "1000000000"}, "particle_count"},
      {{"--trajectory-random", "300", "--trajectory-interval", "1e-12"}, "trajectory_interval_s"},
      {{"--revs", "1e9"}, "revolutions"},
      {{"--time-step", "1e-300"}, "time_step_s"},
      {{"--rayleigh-fraction", "1e-300"}, "rayleigh_fraction"},
      {{"--revs", "1e300"}, "revolutions"},
      {{"--samples-per-rev", "2147483647"}, "samples_per_revolution"},
      {{"--revs", "1e9", "--samples-per-rev", "1000000000"}, "revolutions"},
  };
  for (const Probe& p : probes) {
    std::vector<std::string> args = {"submit", "--rpm", "30"};
    args.insert(args.end(), p.args.begin(), p.args.end());
    const ProcResult r = d.client(args);
    EXPECT_NE(r.exit_code, 0) << p.field << ": " << r.out;
    EXPECT_NE(r.err.find(p.field), std::string::npos) << r.err;
  }
  for (const char* rpm : {"1e300", "1e-300"}) {
    const ProcResult r = d.client({"submit", "--rpm", rpm});
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.err.find("rpm"), std::string::npos) << r.err;
  }
  // A limit gives RESOURCE_EXHAUSTED with the estimate and the flag.
  grpc::ClientContext ctx;
  v1::JobSpec spec;
  spec.set_rpm(30);
  spec.set_revolutions(50000);
  v1::Job job;
  const grpc::Status s = d.stub().SubmitJob(&ctx, spec, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("--max-steps"), std::string::npos) << s.error_message();
  grpc::ClientContext ctx2;
  spec.set_revolutions(15);
  spec.mutable_particle_material()->set_shear_modulus_pa(1e300);
  EXPECT_EQ(d.stub().SubmitJob(&ctx2, spec, &job).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  const ProcResult list = d.client({"--json", "list"});
  EXPECT_EQ(parseJson<v1::ListJobsResponse>(list.out).jobs_size(), 0) << "nothing was queued";
}

TEST_F(E2eHardening, AJobTheDaemonDiesRunningIsFailedAfterMaxResumesAndTheDaemonServes) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.extra_args = {"--max-resumes", "1"};
  d.start();
  const ProcResult r = d.client(tiny("50"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto id = parseJson<v1::Job>(r.out).id();
  d.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 1; });
  d.kill9();
  d.start();  // the first unclean stop: resumed
  d.waitJob(id, [](const v1::Job& j) {
    return j.state() == v1::JOB_STATE_RUNNING && j.resume_count() >= 1;
  });
  EXPECT_NE(d.log().find("the daemon stopped while running it (1 of at most 1"), std::string::npos)
      << d.log();
  d.kill9();
  d.start();  // the second: failed, not resumed
  const auto job = d.waitJob(id, terminal, 30s);
  EXPECT_EQ(job.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(job.error().find("the daemon stopped 2 times while running this job"),
            std::string::npos)
      << job.error();
  // ...and the daemon serves: a new job runs to the end.
  const ProcResult next = d.client(tiny("0.5"));
  ASSERT_EQ(next.exit_code, 0) << next.err;
  const auto done = d.waitJob(parseJson<v1::Job>(next.out).id(), terminal);
  EXPECT_EQ(done.state(), v1::JOB_STATE_DONE) << done.error();
}

TEST_F(E2eHardening, AFailedJobResumesFromItsLastSampleWithAFinerStepAndCompletes) {
  // --max-resumes 0: the first time the daemon dies under the job, the
  // job fails, keeping the checkpoint of its last sample.
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.extra_args = {"--max-resumes", "0"};
  d.start();
  const ProcResult r = d.client(tiny("3"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto id = parseJson<v1::Job>(r.out).id();
  const std::string ids = std::to_string(id);
  d.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 2; });
  d.kill9();
  d.start();
  const v1::Job failed = d.waitJob(id, terminal, 30s);
  ASSERT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  const int kept = failed.samples_done();
  ASSERT_LT(kept, failed.total_samples()) << "the job must fail before its end for this test";

  // Refused without a step, or with two.
  EXPECT_EQ(d.client({"resume", ids}).exit_code, 2);
  EXPECT_EQ(
      d.client({"resume", ids, "--rayleigh-fraction", "0.1", "--time-step", "1e-6"}).exit_code, 2);
  const ProcResult resumed = d.client({"resume", ids, "--rayleigh-fraction", "0.1"});
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.out.find("resumes from sample " + std::to_string(kept)), std::string::npos)
      << resumed.out;
  const v1::Job done = d.waitJob(id, terminal);
  ASSERT_EQ(done.state(), v1::JOB_STATE_DONE) << done.error();
  EXPECT_EQ(done.samples_done(), done.total_samples());
  EXPECT_DOUBLE_EQ(done.spec().rayleigh_fraction(), 0.1);
  ASSERT_EQ(done.step_history_size(), 1);
  const v1::StepStretch& change = done.step_history(0);
  EXPECT_EQ(change.kind(), v1::StepStretch::RESUMED);
  // The default step is 0.2 T_R: halved.
  EXPECT_NEAR(change.time_step_s() / change.previous_step_s(), 0.5, 1e-9);
  // Every sample at its time: sample k at k / (4 per rev) / (2 rev/s),
  // within half a step.
  grpc::ClientContext ctx;
  v1::JobId req;
  req.set_id(id);
  v1::SamplesResponse samples;
  ASSERT_TRUE(d.stub().GetSamples(&ctx, req, &samples).ok());
  ASSERT_EQ(samples.samples_size(), done.total_samples());
  for (const v1::Sample& s : samples.samples())
    EXPECT_NEAR(s.sim_time_s(), s.index() * 0.125, 0.5 * change.previous_step_s())
        << "sample " << s.index();
  const ProcResult show = d.client({"show", ids});
  EXPECT_NE(show.out.find("resumed at"), std::string::npos) << show.out;

  // Only a failed job resumes.
  const ProcResult again = d.client({"resume", ids, "--rayleigh-fraction", "0.1"});
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("has not failed"), std::string::npos) << again.err;
}

TEST_F(E2eHardening, ASecondDaemonOnTheSamePortOrDatabaseRefusesToStart) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.start();
  const ProcResult same_port =
      runUstird(dir_, {"--listen", d.address(), "--db", dir_.file("other.db"), "--threads", "1"});
  EXPECT_EQ(same_port.exit_code, 1) << same_port.err;
  EXPECT_NE(same_port.err.find("cannot listen on " + d.address()), std::string::npos)
      << same_port.err;
  const ProcResult same_db =
      runUstird(dir_, {"--listen", "127.0.0.1:0", "--db", dir_.file("ustir.db"), "--threads", "1"});
  EXPECT_EQ(same_db.exit_code, 1) << same_db.err;
  EXPECT_NE(same_db.err.find("pid " + std::to_string(d.pid())), std::string::npos) << same_db.err;
  // The first daemon still answers.
  EXPECT_EQ(d.client({"list"}).exit_code, 0);
  // Once it is gone the database is free again (the kernel drops the lock).
  d.kill9();
  d.start();
  EXPECT_EQ(d.client({"list"}).exit_code, 0);
}

TEST_F(E2eHardening, BadCommandLinesExitTwoWithShortMessages) {
  Daemon d(dir_, dir_.file("unused.db"), 1);  // not started: parsing comes first
  const std::vector<std::vector<std::string>> bad = {
      {"cancel", "-1"},
      {"cancel", "abc"},
      {"show", "0"},
      {"submit", "--rpm", "fast"},
      {"list", "--limit", "0"},
      {"frobnicate"},
      {"submit"},
      {"export", "1", "--csv", "a", "--svg", "b"},
      {"prune", "--older-than", "soon"},
      {"prune"},
      {"delete"},
  };
  for (const auto& args : bad) {
    const ProcResult r = d.runClient("127.0.0.1:1", args, 10s);
    EXPECT_EQ(r.exit_code, 2) << args[0] << " " << (args.size() > 1 ? args[1] : "") << ": "
                              << r.err;
  }
  const ProcResult neg = d.runClient("127.0.0.1:1", {"cancel", "-1"}, 10s);
  EXPECT_NE(neg.err.find("job id"), std::string::npos) << neg.err;
  EXPECT_LT(neg.err.size(), 400u) << "no 300-digit range: " << neg.err;
  EXPECT_EQ(d.runClient("127.0.0.1:1", {"--help"}, 10s).exit_code, 0);
  EXPECT_EQ(d.runClient("127.0.0.1:1", {"prune", "--help"}, 10s).exit_code, 0);
}

TEST_F(E2eHardening, ListJobsRefusesAnUnknownState) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.start();
  grpc::ClientContext ctx;
  v1::ListJobsRequest request;
  request.set_state(static_cast<v1::JobState>(42));
  v1::ListJobsResponse response;
  const grpc::Status s = d.stub().ListJobs(&ctx, request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("state"), std::string::npos) << s.error_message();
}

TEST_F(E2eHardening, DeleteAndPruneFinishedJobsOnly) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.start();
  const auto running = parseJson<v1::Job>(d.client(tiny("50")).out).id();
  d.waitJob(running, [](const v1::Job& j) { return j.state() == v1::JOB_STATE_RUNNING; });
  const ProcResult refused = d.client({"delete", std::to_string(running)});
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("cancel it first"), std::string::npos) << refused.err;
  ASSERT_EQ(d.client({"cancel", std::to_string(running)}).exit_code, 0);
  d.waitJob(running, terminal, 30s);
  const ProcResult deleted = d.client({"delete", std::to_string(running)});
  EXPECT_EQ(deleted.exit_code, 0) << deleted.err;
  EXPECT_NE(deleted.out.find("deleted"), std::string::npos) << deleted.out;
  const ProcResult gone = d.client({"show", std::to_string(running)});
  EXPECT_EQ(gone.exit_code, 1);
  EXPECT_NE(gone.err.find("no job"), std::string::npos) << gone.err;
  EXPECT_EQ(d.client({"delete", "999"}).exit_code, 1);

  const auto old = parseJson<v1::Job>(d.client(tiny("0.25")).out).id();
  d.waitJob(old, terminal);
  std::this_thread::sleep_for(1500ms);
  const auto fresh = parseJson<v1::Job>(d.client(tiny("0.25")).out).id();
  d.waitJob(fresh, terminal);
  const ProcResult pruned = d.client({"--json", "prune", "--older-than", "1s"});
  ASSERT_EQ(pruned.exit_code, 0) << pruned.err;
  const auto response = parseJson<v1::PruneJobsResponse>(pruned.out);
  ASSERT_EQ(response.ids_size(), 1) << pruned.out;
  EXPECT_EQ(response.ids(0), old);
  EXPECT_EQ(d.client({"show", std::to_string(fresh)}).exit_code, 0);
  EXPECT_EQ(std::filesystem::file_size(dir_.file("ustir.db-wal")), 0u) << "WAL truncated";
}

TEST_F(E2eHardening, PerClientLimitsOnQueuedJobsWatchStreamsAndSpecSize) {
  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.extra_args = {"--max-queued-per-client", "2",  "--max-watches-per-client", "1",
                  "--max-spec-bytes",        "256"};
  d.start();
  const auto first = parseJson<v1::Job>(d.client(tiny("50")).out).id();
  d.waitJob(first, [](const v1::Job& j) { return j.state() == v1::JOB_STATE_RUNNING; });
  EXPECT_EQ(d.client(tiny("50")).exit_code, 0);
  EXPECT_EQ(d.client(tiny("50")).exit_code, 0);
  const ProcResult third = d.client(tiny("50"));
  EXPECT_EQ(third.exit_code, 1);
  EXPECT_NE(third.err.find("--max-queued-per-client"), std::string::npos) << third.err;

  // One watch stream open; a second from the same client is refused until
  // the first closes.
  grpc::ClientContext open_ctx;
  v1::JobId req;
  req.set_id(first);
  auto reader = d.stub().WatchJob(&open_ctx, req);
  v1::JobEvent e;
  ASSERT_TRUE(reader->Read(&e));
  const ProcResult second = d.client({"watch", std::to_string(first)}, 30s);
  EXPECT_NE(second.exit_code, 0);
  EXPECT_NE(second.err.find("--max-watches-per-client"), std::string::npos) << second.err;
  open_ctx.TryCancel();
  while (reader->Read(&e)) {
  }
  (void)reader->Finish();
  bool reopened = false;
  for (int i = 0; i < 100 && !reopened; ++i) {  // the slot is freed when the stream is done
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 2s);
    auto again = d.stub().WatchJob(&ctx, req);
    reopened = again->Read(&e);
    ctx.TryCancel();
    while (again->Read(&e)) {
    }
    (void)again->Finish();
    if (!reopened) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(reopened);

  grpc::ClientContext ctx;
  v1::JobSpec big;
  big.set_rpm(30);
  for (int i = 0; i < 200; ++i) big.mutable_analysis()->add_trajectory_particles(i);
  v1::Job job;
  const grpc::Status s = d.stub().SubmitJob(&ctx, big, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("--max-spec-bytes"), std::string::npos) << s.error_message();
  const auto listed = parseJson<v1::ListJobsResponse>(d.client({"--json", "list"}).out);
  for (const auto& j : listed.jobs()) {
    (void)d.client({"cancel", std::to_string(j.id())});
  }
}

TEST_F(E2eHardening, ATokenIsRequiredWhenGivenAndTlsCarriesIt) {
  if (!std::filesystem::exists("/usr/bin/openssl")) GTEST_SKIP() << "no openssl to make a cert";
  const std::string cert = dir_.file("cert.pem"), key = dir_.file("key.pem");
  const pid_t gen = spawn({"/usr/bin/openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes",
                           "-keyout", key, "-out", cert, "-days", "1", "-subj", "/CN=localhost",
                           "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"},
                          dir_.file("openssl.out"), dir_.file("openssl.err"));
  ASSERT_EQ(waitExit(gen, 60s), 0) << slurp(dir_.file("openssl.err"));
  const std::string token = dir_.file("token");
  std::ofstream(token) << "s3cret-token\n";
  const std::string wrong = dir_.file("wrong");
  std::ofstream(wrong) << "not-it\n";

  Daemon d(dir_, dir_.file("ustir.db"), 1);
  d.extra_args = {"--tls-cert", cert, "--tls-key", key, "--token-file", token};
  d.start();
  const ProcResult ok = d.client({"--tls-ca", cert, "--token-file", token, "list"});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  const ProcResult no_token = d.client({"--tls-ca", cert, "list"});
  EXPECT_EQ(no_token.exit_code, 1);
  EXPECT_NE(no_token.err.find("bearer token"), std::string::npos) << no_token.err;
  const ProcResult bad_token = d.client({"--tls-ca", cert, "--token-file", wrong, "list"});
  EXPECT_EQ(bad_token.exit_code, 1);
  EXPECT_NE(bad_token.err.find("not the one"), std::string::npos) << bad_token.err;
  const ProcResult watch = d.client({"--tls-ca", cert, "watch", "1"});
  EXPECT_NE(watch.exit_code, 0) << "streams check the token too";
  const ProcResult plain = d.client({"--token-file", token, "list"}, 30s);
  EXPECT_EQ(plain.exit_code, 3) << "no TLS, no talk: " << plain.err;
}

TEST(E2eHardeningDaemon, AListenBeyondLoopbackNeedsTlsAndATokenOrInsecure) {
  TempDir dir;
  const ProcResult r =
      runUstird(dir, {"--listen", "0.0.0.0:0", "--db", dir.file("u.db"), "--threads", "1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--tls-cert"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--insecure"), std::string::npos) << r.err;
}

TEST(E2eHardeningDaemon, HelpShowsTheLimitsWithTheirDefaults) {
  TempDir dir;
  const ProcResult r = runUstird(dir, {"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* flag : {"--max-particles", "--max-steps", "--max-grain-steps", "--max-samples",
                           "--max-trajectory-points", "--max-grid-cells", "--max-queued",
                           "--max-resumes", "--max-job-memory-mb", "--max-db-mb"}) {
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag << "\n" << r.out;
  }
  EXPECT_NE(r.out.find("200000"), std::string::npos) << "--max-particles default\n" << r.out;
  EXPECT_NE(r.out.find("500000000"), std::string::npos) << "--max-steps default\n" << r.out;
}

}  // namespace
}  // namespace ustir::e2e
