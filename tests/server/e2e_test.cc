// End to end: a real ustird on a free loopback port with a temporary
// database and the real engine, driven by the real ustir-client binary and a
// gRPC stub. Jobs are tiny (tens of spheres, about a revolution at high rpm)
// so the suite stays well under the 3-minute budget on 2 cores.
#include <gtest/gtest.h>

#include <cstdlib>

#include "tests/server/e2e_support.h"

namespace ustir::e2e {
namespace {

// A scene small enough to fill and stir in seconds.
std::vector<std::string> tinyJob(const std::string& revs, const std::string& rpm = "120",
                                 const std::string& per_rev = "4") {
  return {"--json",
          "submit",
          "--rpm",
          rpm,
          "--revs",
          revs,
          "--particles",
          "80",
          "--shape",
          "sphere",
          "--samples-per-rev",
          per_rev};
}

std::int64_t submitTiny(Daemon& d, const std::string& revs, const std::string& rpm = "120",
                        const std::string& per_rev = "4") {
  const ProcResult r = d.client(tinyJob(revs, rpm, per_rev));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return parseJson<v1::Job>(r.out).id();
}

bool terminal(const v1::Job& j) {
  return j.state() == v1::JOB_STATE_DONE || j.state() == v1::JOB_STATE_FAILED ||
         j.state() == v1::JOB_STATE_CANCELLED;
}

class E2e : public ::testing::Test {
 protected:
  void SetUp() override {
    if (unoptimizedEngine()) {
      GTEST_SKIP() << "engine built without optimisation (Debug): each tiny job takes minutes; "
                      "run the e2e label from a Release build or set USTIR_E2E_FORCE=1";
    }
    daemon_.start();
  }
  TempDir dir_;
  Daemon daemon_{dir_, dir_.file("ustir.db"), 2};
};

TEST_F(E2e, SubmitFollowToCompletionThenQuery) {
  auto args = tinyJob("1");
  args.push_back("--follow");
  const ProcResult r = daemon_.client(args);
  ASSERT_EQ(r.exit_code, 0) << r.err << "\n" << daemon_.log();
  const auto out = lines(r.out);
  ASSERT_GE(out.size(), 2u);
  const auto job = parseJson<v1::Job>(out[0]);
  std::vector<v1::JobEvent> events;
  for (std::size_t i = 1; i < out.size(); ++i) events.push_back(parseJson<v1::JobEvent>(out[i]));
  const auto states = statesOf(events);
  ASSERT_FALSE(states.empty());
  EXPECT_EQ(states.front(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(states.back(), v1::JOB_STATE_DONE);
  const auto samples = samplesOf(events);
  ASSERT_FALSE(samples.empty());
  for (std::size_t i = 0; i < samples.size(); ++i) EXPECT_EQ(samples[i].index(), int(i));
  EXPECT_DOUBLE_EQ(samples.front().revolution(), 0.0) << "sample 0 is the settled bed";
  EXPECT_NEAR(samples.back().revolution(), 1.0, 1e-9);
  for (const auto& s : samples) {
    EXPECT_GE(s.separation_index(), 0.0);
    EXPECT_LE(s.separation_index(), 1.0);
    EXPECT_GE(s.particles_lost(), 0);
  }

  // show / list agree with what was streamed.
  const ProcResult show = daemon_.client({"--json", "show", std::to_string(job.id())});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const auto shown = parseJson<v1::Job>(show.out);
  EXPECT_EQ(shown.state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(shown.samples_done(), static_cast<int>(samples.size()));
  EXPECT_EQ(shown.total_samples(), static_cast<int>(samples.size()));
  EXPECT_DOUBLE_EQ(shown.last_sample().separation_index(), samples.back().separation_index());
  EXPECT_EQ(shown.spec().particle_count(), 80);
  EXPECT_EQ(shown.spec().shape().kind(), v1::SHAPE_KIND_SPHERE);

  const ProcResult human = daemon_.client({"show", std::to_string(job.id())});
  EXPECT_EQ(human.exit_code, 0);
  EXPECT_NE(human.out.find("done"), std::string::npos) << human.out;

  const ProcResult list = daemon_.client({"--json", "list", "--state", "done"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  const auto listed = parseJson<v1::ListJobsResponse>(list.out);
  ASSERT_EQ(listed.jobs_size(), 1);
  EXPECT_EQ(listed.jobs(0).id(), job.id());
  const ProcResult none = daemon_.client({"--json", "list", "--rpm", "10"});
  EXPECT_EQ(parseJson<v1::ListJobsResponse>(none.out).jobs_size(), 0);

  // CSV export carries the same samples.
  const std::string csv = dir_.file("s.csv");
  const ProcResult exp = daemon_.client({"export", std::to_string(job.id()), "--csv", csv});
  ASSERT_EQ(exp.exit_code, 0) << exp.err;
  EXPECT_EQ(lines(slurp(csv)).size(), samples.size() + 1);

  // The S(N) plot is drawn by ustird and written by the client as it comes.
  const std::string svg = dir_.file("s.svg");
  const ProcResult plot = daemon_.client({"export", std::to_string(job.id()), "--svg", svg});
  ASSERT_EQ(plot.exit_code, 0) << plot.err << "\n" << daemon_.log();
  const std::string svg_text = slurp(svg);
  EXPECT_TRUE(svg_text.rfind("<?xml", 0) == 0 || svg_text.rfind("<svg", 0) == 0)
      << svg_text.substr(0, 80);
  EXPECT_NE(svg_text.find("</svg>"), std::string::npos);
  EXPECT_NE(plot.out.find(std::to_string(samples.size()) + " points"), std::string::npos)
      << plot.out;
  const std::string png = dir_.file("s.png");
  const ProcResult png_plot = daemon_.client({"export", std::to_string(job.id()), "--png", png});
  ASSERT_EQ(png_plot.exit_code, 0) << png_plot.err;
  EXPECT_EQ(slurp(png).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  const ProcResult no_job = daemon_.client({"export", "999", "--svg", dir_.file("x.svg")});
  EXPECT_EQ(no_job.exit_code, 1);
  EXPECT_NE(no_job.err.find("no job 999"), std::string::npos) << no_job.err;

  EXPECT_NE(daemon_.log().find("job " + std::to_string(job.id()) + ": done"), std::string::npos)
      << "one log line per job event";
}

TEST_F(E2e, FitTwoRunsPerRunAndPooled) {
  const auto a = submitTiny(daemon_, "1.5", "120", "4");
  const auto b = submitTiny(daemon_, "1.5", "90", "4");
  daemon_.waitJob(a, terminal);
  daemon_.waitJob(b, terminal);
  // 80 grains give a noisy S(N) that may not follow eq. (10) at all; then the
  // engine's fit refuses it and the refusal must reach the user naming the
  // job. (service_impl_test.cc checks the recovered coefficients and eq. (11)
  // on curves that do follow eq. (10).)
  const ProcResult r = daemon_.client({"--json", "fit", std::to_string(a), std::to_string(b)});
  if (r.exit_code == 0) {
    const auto fit = parseJson<v1::FitJobsResponse>(r.out);
    ASSERT_EQ(fit.runs_size(), 2);
    for (const auto& run : fit.runs()) {
      EXPECT_EQ(run.sample_count(), 7);
      EXPECT_LE(run.fit().r_squared(), 1.0);
    }
    EXPECT_DOUBLE_EQ(fit.runs(0).rpm(), 120);
    EXPECT_DOUBLE_EQ(fit.runs(1).rpm(), 90);
    EXPECT_NEAR(fit.s0().mean(), (fit.runs(0).fit().s0() + fit.runs(1).fit().s0()) / 2, 1e-9);
    EXPECT_NEAR(fit.b().mean(), (fit.runs(0).fit().b() + fit.runs(1).fit().b()) / 2, 1e-9);
    const ProcResult table = daemon_.client({"fit", std::to_string(a), std::to_string(b)});
    EXPECT_EQ(table.exit_code, 0);
    EXPECT_NE(table.out.find("pooled over 2 runs"), std::string::npos) << table.out;
  } else {
    EXPECT_TRUE(r.err.find("job " + std::to_string(a) + ":") != std::string::npos ||
                r.err.find("job " + std::to_string(b) + ":") != std::string::npos)
        << r.err;
    EXPECT_TRUE(r.out.empty()) << "no partial JSON on failure";
  }
  // Each run alone goes through the same path.
  const ProcResult single = daemon_.client({"--json", "fit", std::to_string(a)});
  if (single.exit_code == 0) {
    const auto fit = parseJson<v1::FitJobsResponse>(single.out);
    EXPECT_EQ(fit.runs_size(), 1);
    EXPECT_FALSE(fit.has_s0()) << "eq. (11) needs two runs";
  }

  // With s0 held (--held-s0) each run gets its a, b fit even where the free
  // fit refuses it: the call goes on and says why the free fit is missing.
  const ProcResult held = daemon_.client(
      {"--json", "fit", "--held-s0", "0.0737", std::to_string(a), std::to_string(b)});
  ASSERT_EQ(held.exit_code, 0) << held.err;
  const auto held_fit = parseJson<v1::FitJobsResponse>(held.out);
  ASSERT_EQ(held_fit.runs_size(), 2);
  for (const auto& run : held_fit.runs()) {
    EXPECT_DOUBLE_EQ(run.held_fit().s0(), 0.0737);
    EXPECT_TRUE(run.has_fit() || !run.note().empty()) << "a free fit, or why not";
  }
  EXPECT_NEAR(held_fit.held_b().mean(),
              (held_fit.runs(0).held_fit().b() + held_fit.runs(1).held_fit().b()) / 2, 1e-9);
  const ProcResult held_table =
      daemon_.client({"fit", "--held-s0", "0.0737", std::to_string(a), std::to_string(b)});
  EXPECT_EQ(held_table.exit_code, 0);
  EXPECT_NE(held_table.out.find("with s0 held at 0.0737"), std::string::npos) << held_table.out;
  const ProcResult bad_held = daemon_.client({"fit", "--held-s0", "1.5", std::to_string(a)});
  EXPECT_EQ(bad_held.exit_code, 2);
  EXPECT_NE(bad_held.err.find("--held-s0"), std::string::npos) << bad_held.err;

  const ProcResult missing = daemon_.client({"fit", "999"});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find("no job 999"), std::string::npos) << missing.err;
}

TEST_F(E2e, GeometryFlagsInMillimetresReachTheSpecInMetres) {
  const ProcResult r = daemon_.client({"--json",
                                       "submit",
                                       "--rpm",
                                       "30",
                                       "--revs",
                                       "0.25",
                                       "--particles",
                                       "40",
                                       "--shape",
                                       "sphere",
                                       "--tank-length-mm",
                                       "22",
                                       "--shaft-z-max-mm",
                                       "21.5",
                                       "--blades",
                                       "2",
                                       "--blade-first-z-mm",
                                       "6",
                                       "--blade-pitch-mm",
                                       "10",
                                       "--slab-z-mm",
                                       "11",
                                       "--slab-thickness-mm",
                                       "14",
                                       "--grid-nx",
                                       "10",
                                       "--grid-ny",
                                       "16",
                                       "--cell-dx-mm",
                                       "7.15",
                                       "--cell-dy-mm",
                                       "7.25"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto job = parseJson<v1::Job>(r.out);
  const auto& tank = job.spec().tank();
  EXPECT_DOUBLE_EQ(tank.tank_length_m(), 0.022);
  EXPECT_DOUBLE_EQ(tank.shaft_z_max_m(), 0.0215);
  EXPECT_EQ(tank.blade_count(), 2);
  EXPECT_DOUBLE_EQ(tank.blade_first_z_m(), 0.006);
  EXPECT_DOUBLE_EQ(tank.blade_pitch_m(), 0.010);
  EXPECT_FALSE(tank.has_tank_radius_m()) << "unset flags leave the default";
  const auto& grid = job.spec().analysis();
  EXPECT_DOUBLE_EQ(grid.slab_center_z_m(), 0.011);
  EXPECT_DOUBLE_EQ(grid.cell_dz_m(), 0.014);
  EXPECT_EQ(grid.grid_nx(), 10);
  EXPECT_EQ(grid.grid_ny(), 16);
  EXPECT_DOUBLE_EQ(grid.cell_dx_m(), 0.00715);
  EXPECT_DOUBLE_EQ(grid.cell_dy_m(), 0.00725);
  (void)daemon_.client({"cancel", std::to_string(job.id())});

  // The core's validation still speaks in the spec's fields and metres.
  const ProcResult bad =
      daemon_.client({"submit", "--rpm", "30", "--shape", "sphere", "--tank-length-mm", "22"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("shaft_z_max_m"), std::string::npos) << bad.err;
}

TEST_F(E2e, CancelARunningJob) {
  const auto id = submitTiny(daemon_, "50");
  daemon_.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 1; });
  const ProcResult r = daemon_.client({"cancel", std::to_string(id)});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto job = daemon_.waitJob(id, terminal, 30s);
  EXPECT_EQ(job.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_LT(job.samples_done(), job.total_samples());
  const ProcResult watch = daemon_.client({"watch", std::to_string(id)});
  EXPECT_EQ(watch.exit_code, 4) << "watching a cancelled job reports it";
  EXPECT_NE(watch.out.find("cancelled"), std::string::npos);
}

TEST_F(E2e, TwoJobsRunConcurrently) {
  const auto a = submitTiny(daemon_, "1");
  const auto b = submitTiny(daemon_, "1");
  const auto ja = daemon_.waitJob(a, terminal);
  const auto jb = daemon_.waitJob(b, terminal);
  EXPECT_EQ(ja.state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(jb.state(), v1::JOB_STATE_DONE);
  // With --workers 2 both started before either finished.
  EXPECT_LT(jb.started().seconds() * 1000 + jb.started().nanos() / 1000000,
            ja.finished().seconds() * 1000 + ja.finished().nanos() / 1000000);
}

TEST_F(E2e, LateWatcherGetsStoredThenLiveEventsAndManyWatchersAtOnce) {
  const auto id = submitTiny(daemon_, "2");
  daemon_.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 2; });
  Daemon::Watch w1, w2;
  std::thread t1([&] { w1 = daemon_.watch(id); });
  std::thread t2([&] { w2 = daemon_.watch(id); });
  t1.join();
  t2.join();
  for (const auto* w : {&w1, &w2}) {
    ASSERT_TRUE(w->status.ok()) << w->status.error_message();
    const auto samples = samplesOf(w->events);
    ASSERT_EQ(samples.size(), 9u);
    for (std::size_t i = 0; i < samples.size(); ++i) EXPECT_EQ(samples[i].index(), int(i));
    EXPECT_EQ(statesOf(w->events).back(), v1::JOB_STATE_DONE);
  }
  // After the end, a watcher gets the stored history.
  const auto after = daemon_.watch(id);
  EXPECT_EQ(samplesOf(after.events).size(), 9u);
  EXPECT_EQ(statesOf(after.events).back(), v1::JOB_STATE_DONE);
}

TEST_F(E2e, InvalidSpecIsRejectedNamingTheField) {
  const ProcResult r =
      daemon_.client({"submit", "--rpm", "30", "--particles", "-5", "--shape", "sphere"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("particle_count"), std::string::npos) << r.err;

  grpc::ClientContext ctx;
  v1::JobSpec spec;
  spec.set_rpm(30);
  spec.mutable_particle_particle()->set_restitution(1.3);
  v1::Job job;
  const grpc::Status s = daemon_.stub().SubmitJob(&ctx, spec, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("restitution"), std::string::npos) << s.error_message();

  const ProcResult bad_shape = daemon_.client({"submit", "--rpm", "30", "--shape", "cube"});
  EXPECT_EQ(bad_shape.exit_code, 2);
  EXPECT_NE(bad_shape.err.find("--shape"), std::string::npos);
  const ProcResult list = daemon_.client({"--json", "list"});
  EXPECT_EQ(parseJson<v1::ListJobsResponse>(list.out).jobs_size(), 0);
}

TEST_F(E2e, RestartMidJobResumesFromTheCheckpoint) {
  const auto id = submitTiny(daemon_, "2.5");
  daemon_.waitJob(id, [](const v1::Job& j) { return j.samples_done() >= 3; });
  const auto before = daemon_.samples(id);
  ASSERT_EQ(daemon_.stop(), 0) << "ustird exits cleanly on SIGTERM\n" << daemon_.log();
  EXPECT_NE(daemon_.log().find("checkpointed"), std::string::npos) << daemon_.log();

  daemon_.start();
  const auto w = daemon_.watch(id);
  ASSERT_TRUE(w.status.ok()) << w.status.error_message();
  EXPECT_EQ(statesOf(w.events).back(), v1::JOB_STATE_DONE) << daemon_.log();
  const auto job = daemon_.getJob(id);
  EXPECT_EQ(job.resume_count(), 1);
  const auto after = daemon_.samples(id);
  ASSERT_EQ(after.size(), 11u);
  EXPECT_EQ(job.samples_done(), 11);
  for (std::size_t i = 0; i < after.size(); ++i) EXPECT_EQ(after[i].index(), int(i));
  // The samples taken before the stop are the ones kept, not re-run.
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].separation_index(), before[i].separation_index()) << i;
    EXPECT_EQ(after[i].wall_time_s(), before[i].wall_time_s()) << i;
  }
  EXPECT_NE(daemon_.log().find("resuming from checkpoint"), std::string::npos);
}

TEST_F(E2e, ClientAgainstAStoppedDaemonFailsClearly) {
  const std::string address = daemon_.address();
  ASSERT_EQ(daemon_.stop(), 0);
  const ProcResult r = daemon_.runClient(address, {"list"}, 30s);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("cannot reach ustird"), std::string::npos) << r.err;
  const ProcResult s = daemon_.runClient(address, {"submit", "--rpm", "30"}, 30s);
  EXPECT_EQ(s.exit_code, 3);
}

TEST(E2eCli, BadArgumentsExitNonZeroWithHelpThatNamesThem) {
  TempDir dir;
  Daemon d(dir, dir.file("unused.db"), 1);  // not started: argument errors come first
  const ProcResult no_rpm = d.runClient("127.0.0.1:1", {"submit"}, 10s);
  EXPECT_NE(no_rpm.exit_code, 0);
  EXPECT_NE(no_rpm.err.find("--rpm"), std::string::npos) << no_rpm.err;
  const ProcResult help = d.runClient("127.0.0.1:1", {"export", "--help"}, 10s);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("--csv"), std::string::npos);
  EXPECT_NE(help.out.find("--vtk"), std::string::npos);
  EXPECT_NE(help.out.find("--svg"), std::string::npos);
  EXPECT_NE(help.out.find("--png"), std::string::npos);
  const ProcResult two =
      d.runClient("127.0.0.1:1", {"export", "1", "--csv", "a", "--svg", "b"}, 10s);
  EXPECT_NE(two.exit_code, 0) << "one output per export";
  const ProcResult submit_help = d.runClient("127.0.0.1:1", {"submit", "--help"}, 10s);
  EXPECT_EQ(submit_help.exit_code, 0);
  for (const char* flag : {"--tank-length-mm", "--blades", "--slab-z-mm", "--grid-nx"}) {
    EXPECT_NE(submit_help.out.find(flag), std::string::npos) << flag;
  }
  const ProcResult bad_id = d.runClient("127.0.0.1:1", {"show", "abc"}, 10s);
  EXPECT_NE(bad_id.exit_code, 0);
}

}  // namespace
}  // namespace ustir::e2e
