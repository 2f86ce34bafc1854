// End to end: a sample of the admission property test (admission_test.cc,
// 120,000 specs against admitJob) submitted to a live ustird through its
// gRPC stub. Random specs from the same fuzzer, and every numeric JobSpec
// field set alone to a boundary value on an admissible scene. Each answer
// must be what admitJob says for the daemon's limits: the refusal's code
// (INVALID_ARGUMENT or RESOURCE_EXHAUSTED) and its message, naming the
// field; an admitted job is cancelled at once and deleted at the end. The
// daemon must stay up and serving, its resident memory bounded.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/reflection.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

#include "server/admission.h"
#include "server/translate.h"
#include "tests/server/e2e_support.h"
#include "tests/server/spec_fuzzer.h"

namespace ustir::e2e {
namespace {

namespace pb = google::protobuf;

constexpr int kRandomSpecs = 250;

// The unit property test's tight limits: low enough that over-limit
// refusals are frequent and that an admitted job is small (the estimate of
// one job at most 20 MB), as ustird flags.
server::DaemonLimits tightLimits() {
  server::DaemonLimits l;
  l.max_particles = 2000;
  l.max_steps = 2'000'000;
  l.max_grain_steps = 2e9;
  l.max_samples = 200;
  l.max_trajectory_points = 10'000;
  l.max_grid_cells = 400;
  l.max_velocity_cells = 10'000;
  l.max_memory_bytes = 20'000'000;
  return l;
}

std::vector<std::string> limitFlags(const server::DaemonLimits& l) {
  char grain_steps[32];
  std::snprintf(grain_steps, sizeof grain_steps, "%g", l.max_grain_steps);
  return {"--max-particles", std::to_string(l.max_particles), "--max-steps",
          std::to_string(l.max_steps), "--max-grain-steps", grain_steps, "--max-samples",
          std::to_string(l.max_samples), "--max-trajectory-points",
          std::to_string(l.max_trajectory_points), "--max-grid-cells",
          std::to_string(l.max_grid_cells), "--max-velocity-cells",
          std::to_string(l.max_velocity_cells), "--max-job-memory-mb",
          std::to_string(l.max_memory_bytes / 1'000'000),
          // Every admitted job is cancelled at once; the queue bounds are not
          // what this test is about.
          "--max-queued-per-client", "100000", "--max-queued", "100000"};
}

// A scene the tight limits admit (the e2e tests' tiny job), so that a field
// set alone to a boundary is what decides.
v1::JobSpec admissibleScene() {
  v1::JobSpec s;
  s.set_rpm(120);
  s.set_revolutions(1);
  s.set_particle_count(80);
  s.mutable_shape()->set_kind(v1::SHAPE_KIND_SPHERE);
  s.mutable_analysis()->set_samples_per_revolution(4);
  return s;
}

// Sets the numeric field f of m (appends one element to a repeated one).
void setNumber(pb::Message& m, const pb::FieldDescriptor* f, double v) {
  const pb::Reflection* r = m.GetReflection();
  const auto toInt32 = [](double x) {
    if (std::isnan(x)) return 0;
    if (x >= 2147483647.0) return std::numeric_limits<std::int32_t>::max();
    if (x <= -2147483648.0) return std::numeric_limits<std::int32_t>::min();
    return static_cast<std::int32_t>(x);
  };
  const auto toInt64 = [](double x) -> std::int64_t {
    if (std::isnan(x)) return 0;
    if (x >= 9.2e18) return std::numeric_limits<std::int64_t>::max();
    if (x <= -9.2e18) return std::numeric_limits<std::int64_t>::min();
    return static_cast<std::int64_t>(x);
  };
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_DOUBLE:
      rep ? r->AddDouble(&m, f, v) : r->SetDouble(&m, f, v);
      break;
    case pb::FieldDescriptor::CPPTYPE_FLOAT:
      rep ? r->AddFloat(&m, f, static_cast<float>(v)) : r->SetFloat(&m, f, static_cast<float>(v));
      break;
    case pb::FieldDescriptor::CPPTYPE_INT32:
      rep ? r->AddInt32(&m, f, toInt32(v)) : r->SetInt32(&m, f, toInt32(v));
      break;
    case pb::FieldDescriptor::CPPTYPE_INT64:
      rep ? r->AddInt64(&m, f, toInt64(v)) : r->SetInt64(&m, f, toInt64(v));
      break;
    case pb::FieldDescriptor::CPPTYPE_UINT32:
    case pb::FieldDescriptor::CPPTYPE_UINT64:
    case pb::FieldDescriptor::CPPTYPE_BOOL:
    case pb::FieldDescriptor::CPPTYPE_ENUM:
    case pb::FieldDescriptor::CPPTYPE_STRING:
    case pb::FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
}

bool isNumber(const pb::FieldDescriptor* f) {
  const auto t = f->cpp_type();
  return t == pb::FieldDescriptor::CPPTYPE_DOUBLE || t == pb::FieldDescriptor::CPPTYPE_FLOAT ||
         t == pb::FieldDescriptor::CPPTYPE_INT32 || t == pb::FieldDescriptor::CPPTYPE_INT64;
}

// Every signed numeric field of JobSpec and of its sub-messages, set alone
// to each boundary value on the admissible scene.
std::vector<v1::JobSpec> boundarySpecs() {
  static constexpr double kValues[] = {std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::infinity(),
                                       -1.0,
                                       0.0,
                                       1e300,
                                       2147483647.0,
                                       -2147483648.0};
  std::vector<v1::JobSpec> out;
  const pb::Descriptor* d = v1::JobSpec::descriptor();
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    for (const double v : kValues) {
      if (isNumber(f)) {
        v1::JobSpec s = admissibleScene();
        setNumber(s, f, v);
        out.push_back(s);
      } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE && !f->is_repeated()) {
        const pb::Descriptor* sub = f->message_type();
        for (int k = 0; k < sub->field_count(); ++k) {
          if (!isNumber(sub->field(k))) continue;
          v1::JobSpec s = admissibleScene();
          pb::Message* m = s.GetReflection()->MutableMessage(&s, f);
          setNumber(*m, sub->field(k), v);
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

// VmRSS of a process in kB, from /proc/PID/status (-1 if unreadable).
long residentKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

bool terminal(const v1::Job& j) {
  return j.state() == v1::JOB_STATE_DONE || j.state() == v1::JOB_STATE_FAILED ||
         j.state() == v1::JOB_STATE_CANCELLED;
}

TEST(E2eAdmissionProperty, RandomAndBoundarySpecsAreRefusedNamingAFieldOrAdmittedLive) {
#ifdef USTIR_E2E_UNOPTIMIZED_ENGINE
  const char* force = std::getenv("USTIR_E2E_FORCE");
  if (!(force && std::string(force) == "1")) GTEST_SKIP() << "engine built without optimisation";
#endif
  const server::DaemonLimits limits = tightLimits();
  TempDir dir;
  Daemon d(dir, dir.file("ustir.db"), 1);
  d.extra_args = limitFlags(limits);
  // Hostile input: a daemon whose estimate is wrong fails a job with
  // bad_alloc at 4 GB of address space instead of taking the machine.
  if (std::filesystem::exists("/usr/bin/prlimit"))
    d.wrapper = {"/usr/bin/prlimit", "--as=4000000000"};
  d.start();
  const long rss_start_kb = residentKb(d.pid());
  ASSERT_GT(rss_start_kb, 0);

  std::vector<v1::JobSpec> specs = boundarySpecs();
  const std::size_t boundary = specs.size();
  test_support::SpecFuzzer fuzz(20261219);  // the unit test's seed: its first specs
  for (int i = 0; i < kRandomSpecs; ++i) specs.push_back(fuzz.next());

  int admitted = 0, invalid = 0, exhausted = 0;
  long rss_peak_kb = rss_start_kb;
  std::vector<std::int64_t> accepted;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const v1::JobSpec& spec = specs[i];
    // What the unit property holds: admitJob's answer for these limits, or
    // the translation's for a value that is no enum member.
    std::optional<grpc::Status> expected;
    std::string leaf;  // the refused field's last component
    auto mixing = server::toMixingSpec(spec);
    if (!mixing.ok()) {
      expected = server::toGrpcStatus(mixing.error());
    } else if (auto refusal = server::admitJob(*mixing, limits)) {
      expected = grpc::Status(refusal->kind == server::Refusal::Kind::kInvalidArgument
                                  ? grpc::StatusCode::INVALID_ARGUMENT
                                  : grpc::StatusCode::RESOURCE_EXHAUSTED,
                              refusal->message);
      // The message names the field (its last component at least).
      leaf = refusal->field.substr(refusal->field.rfind('.') + 1);
      ASSERT_FALSE(refusal->field.empty()) << refusal->message;
      ASSERT_NE(refusal->message.find(leaf), std::string::npos) << refusal->message;
    }

    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::Job job;
    const grpc::Status s = d.stub().SubmitJob(&ctx, spec, &job);
    // Printed only on a failure (protobuf's printer traps on DBL_MAX).
    const auto what = [&] { return "spec " + std::to_string(i) + ": " + spec.ShortDebugString(); };
    if (s.ok()) {
      ASSERT_FALSE(expected.has_value())
          << what() << "\nadmitted live, but admitJob refuses: " << expected->error_message();
      ++admitted;
      accepted.push_back(job.id());
      grpc::ClientContext cancel_ctx;
      cancel_ctx.set_deadline(std::chrono::system_clock::now() + 10s);
      v1::JobId id;
      id.set_id(job.id());
      v1::Job cancelled;
      ASSERT_TRUE(d.stub().CancelJob(&cancel_ctx, id, &cancelled).ok()) << what();
    } else {
      ASSERT_TRUE(s.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
                  s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED)
          << what() << "\ncode " << s.error_code() << ": " << s.error_message();
      ASSERT_TRUE(expected.has_value())
          << what() << "\nrefused live, but admitJob admits: " << s.error_message();
      EXPECT_EQ(s.error_code(), expected->error_code()) << what() << "\n" << s.error_message();
      EXPECT_EQ(s.error_message(), expected->error_message()) << what();
      EXPECT_NE(s.error_message().find(leaf), std::string::npos) << what();
      (s.error_code() == grpc::StatusCode::INVALID_ARGUMENT ? invalid : exhausted)++;
    }
    if (i % 25 == 0) rss_peak_kb = std::max(rss_peak_kb, residentKb(d.pid()));
  }

  // Still up and serving: alive, and it answers.
  int status = 0;
  ASSERT_EQ(waitpid(d.pid(), &status, WNOHANG), 0) << "ustird exited:\n" << d.log();
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::ListJobsRequest req;
    v1::ListJobsResponse resp;
    ASSERT_TRUE(d.stub().ListJobs(&ctx, req, &resp).ok());
  }

  // Every accepted job ends cancelled (the running one within one sample),
  // then is deleted.
  for (const std::int64_t id : accepted) {
    const v1::Job j = d.waitJob(id, terminal, 30s);
    EXPECT_EQ(j.state(), v1::JOB_STATE_CANCELLED) << j.ShortDebugString();
    rss_peak_kb = std::max(rss_peak_kb, residentKb(d.pid()));
  }
  for (const std::int64_t id : accepted) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::JobId req;
    req.set_id(id);
    v1::DeleteJobResponse resp;
    const grpc::Status s = d.stub().DeleteJob(&ctx, req, &resp);
    EXPECT_TRUE(s.ok()) << "delete " << id << ": " << s.error_message();
  }
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + 10s);
    v1::ListJobsRequest req;
    v1::ListJobsResponse resp;
    ASSERT_TRUE(d.stub().ListJobs(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.jobs_size(), 0);
  }
  const long rss_end_kb = residentKb(d.pid());
  rss_peak_kb = std::max(rss_peak_kb, rss_end_kb);
  // The bound on growth: one worker holds at most one job, whose estimate
  // (engine state, recordings, checkpoint and storage copies) the limits cap
  // at 20 MB; SQLite's page cache (2 MB by default) and gRPC's per-call
  // buffers are small beside it. 64 MB is three times one job's cap; a leak
  // of 100 kB per spec (about 580 specs) or an allocation sized by a field
  // that admission did not bound would go past it. (Measured: about 2 MB
  // above an idle daemon of about 20 MB.)
  constexpr long kGrowthBoundKb = 64'000;
  EXPECT_LT(rss_peak_kb - rss_start_kb, kGrowthBoundKb)
      << "start " << rss_start_kb << " kB, peak " << rss_peak_kb << " kB";

  // The sample says something only if every outcome happened.
  EXPECT_GT(admitted, 0);
  EXPECT_GT(invalid, 0);
  EXPECT_GT(exhausted, 0);
  std::printf(
      "live admission sample: %zu specs (%zu boundary, %d random), %d admitted, %d invalid, %d "
      "over a limit; ustird VmRSS %ld kB at start, %ld kB peak, %ld kB at the end\n",
      specs.size(), boundary, kRandomSpecs, admitted, invalid, exhausted, rss_start_kb, rss_peak_kb,
      rss_end_kb);
  EXPECT_EQ(d.stop(), 0) << d.log();
}

}  // namespace
}  // namespace ustir::e2e
