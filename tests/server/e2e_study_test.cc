// End to end: studies through the real ustird and ustir-client. The scene
// is the e2e one (80 spheres in the reference tank, a revolution at high
// rpm), so a study of three speeds runs in well under a minute.
#include <gtest/gtest.h>

#include <cstdlib>
#include <set>

#include "tests/server/e2e_support.h"

namespace ustir::e2e {
namespace {

std::vector<std::string> tinyScene(const std::string& revs) {
  return {"--revs", revs, "--particles", "80", "--shape", "sphere", "--samples-per-rev", "4"};
}

class E2eStudy : public ::testing::Test {
 protected:
  void SetUp() override {
    if (unoptimizedEngine()) {
      GTEST_SKIP() << "engine built without optimisation (Debug): run the e2e label from a "
                      "Release build or set USTIR_E2E_FORCE=1";
    }
    daemon_.start();
  }
  TempDir dir_;
  Daemon daemon_{dir_, dir_.file("ustir.db"), 2};
};

TEST_F(E2eStudy, ThreeSpeedsFromOneBedGoOnThroughARestart) {
  std::vector<std::string> args = {"--json",     "study",  "submit",  "--rpms",
                                   "60,120,180", "--name", "protocol"};
  for (const auto& a : tinyScene("1")) args.push_back(a);
  const ProcResult r = daemon_.client(args);
  ASSERT_EQ(r.exit_code, 0) << r.err << "\n" << daemon_.log();
  const auto submitted = parseJson<v1::Study>(r.out);
  ASSERT_EQ(submitted.jobs_size(), 3);
  EXPECT_EQ(submitted.name(), "protocol");
  // Read back after queueing: a worker may have taken the first already.
  EXPECT_EQ(submitted.queued() + submitted.running(), 3);
  const std::int64_t study = submitted.id();
  const std::int64_t first = submitted.jobs(0).job().id();
  EXPECT_EQ(submitted.jobs(0).job().study_id(), study);
  ASSERT_EQ(submitted.jobs(1).settings_size(), 1);
  EXPECT_EQ(submitted.jobs(1).settings(0).name(), "rpm");
  EXPECT_EQ(submitted.jobs(1).settings(0).value(), "120");
  EXPECT_DOUBLE_EQ(submitted.jobs(1).job().rpm(), 120.0);

  // Stop the daemon once the first job has poured the bed and stirred a
  // little; the study goes on after the restart.
  daemon_.waitJob(first, [](const v1::Job& j) { return j.samples_done() >= 2; });
  ASSERT_EQ(daemon_.stop(), 0) << daemon_.log();
  daemon_.start();
  const ProcResult watch = daemon_.client({"study", "watch", std::to_string(study)}, 240s);
  ASSERT_EQ(watch.exit_code, 0) << watch.out << watch.err << "\n" << daemon_.log();
  EXPECT_NE(watch.out.find("3 done, 0 failed"), std::string::npos) << watch.out;

  const ProcResult show = daemon_.client({"--json", "study", "show", std::to_string(study)});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const auto done = parseJson<v1::Study>(show.out);
  ASSERT_EQ(done.jobs_size(), 3);
  EXPECT_EQ(done.done(), 3);
  // The paper's protocol: one pour, the other speeds start from its bed.
  int reused = 0;
  for (const auto& j : done.jobs()) reused += j.bed_reused() ? 1 : 0;
  EXPECT_EQ(reused, 2);
  EXPECT_FALSE(done.jobs(0).bed_reused());
  EXPECT_NEAR(done.held_s0(), 0.0737, 5e-5) << "the paper's pooled s0 by default";
  // Every job starts from the same settled bed, so sample 0 (the bed
  // before the shaft turns) is the same to the bit at every speed.
  std::vector<std::vector<v1::Sample>> samples;
  for (const auto& j : done.jobs()) samples.push_back(daemon_.samples(j.job().id()));
  for (const auto& s : samples) {
    ASSERT_EQ(s.size(), 5u);
    EXPECT_EQ(s[0].separation_index(), samples[0][0].separation_index());
    EXPECT_EQ(s[0].particles_in_slab(), samples[0][0].particles_in_slab());
  }
  EXPECT_EQ(daemon_.getJob(first).resume_count(), 1) << "the first job resumed after the stop";

  // Starting from the stored bed changes nothing: a plain job of the same
  // scene pours the same bed itself and stirs it to the same bits.
  std::vector<std::string> plain = {"--json", "submit", "--rpm", "120", "--follow"};
  for (const auto& a : tinyScene("1")) plain.push_back(a);
  const ProcResult pr = daemon_.client(plain, 240s);
  ASSERT_EQ(pr.exit_code, 0) << pr.err;
  const auto plain_id = parseJson<v1::Job>(lines(pr.out).at(0)).id();
  const auto plain_samples = daemon_.samples(plain_id);
  ASSERT_EQ(plain_samples.size(), samples[1].size());
  for (std::size_t k = 0; k < plain_samples.size(); ++k)
    EXPECT_EQ(plain_samples[k].separation_index(), samples[1][k].separation_index()) << k;

  // Human table, beside Table 2 (60 and 180 rpm have no paper row).
  const ProcResult human = daemon_.client({"study", "show", std::to_string(study)});
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_NE(human.out.find("Table 2"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("s0 held at 0.0737"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("paper Table 2: s0 = 0.0737"), std::string::npos) << human.out;

  const std::string svg = dir_.file("study.svg");
  const ProcResult plot = daemon_.client({"study", "export", std::to_string(study), "--svg", svg});
  ASSERT_EQ(plot.exit_code, 0) << plot.err << daemon_.log();
  EXPECT_NE(slurp(svg).find("</svg>"), std::string::npos);
  EXPECT_NE(plot.out.find("15 points"), std::string::npos) << plot.out;
  const std::string csv = dir_.file("study.csv");
  const ProcResult table = daemon_.client({"study", "export", std::to_string(study), "--csv", csv});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  const auto rows = lines(slurp(csv));
  ASSERT_EQ(rows.size(), 16u);
  EXPECT_EQ(rows[0].rfind("job_id,state,rpm,index,revolution", 0), 0u) << rows[0];

  // The report page: the table, S(N), and each job's bed at the start and
  // the end (stored with its first and last samples).
  const std::string report = dir_.file("report");
  const ProcResult page =
      daemon_.client({"study", "export", std::to_string(study), "--report", report});
  ASSERT_EQ(page.exit_code, 0) << page.err << daemon_.log();
  const std::string index = slurp(report + "/index.html");
  EXPECT_NE(index.find("Table 2"), std::string::npos);
  EXPECT_NE(index.find("separation-s0-held.svg"), std::string::npos);
  for (const auto& j : done.jobs()) {
    const std::string p = report + "/job-" + std::to_string(j.job().id());
    EXPECT_NE(slurp(p + "-bed-start.svg").find("</svg>"), std::string::npos) << p;
    EXPECT_NE(slurp(p + "-bed-end.svg").find("</svg>"), std::string::npos) << p;
    EXPECT_NE(index.find("job-" + std::to_string(j.job().id()) + "-bed-end.svg"),
              std::string::npos);
  }

  const ProcResult list = daemon_.client({"--json", "study", "list"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_EQ(parseJson<v1::Study>(lines(list.out).at(0)).done(), 3);
  EXPECT_NE(daemon_.log().find("bed stored"), std::string::npos) << daemon_.log();
  EXPECT_NE(daemon_.log().find("starts from the stored bed"), std::string::npos);
}

TEST_F(E2eStudy, ASweepIsTheProductOfItsValuesAndTabulatesEachCombination) {
  std::vector<std::string> args = {
      "--json",  "study", "submit", "--rpms", "120", "--vary", "shaft-radius-mm=4,5",
      "--seeds", "1,2"};
  for (const auto& a : tinyScene("0.5")) args.push_back(a);
  const ProcResult r = daemon_.client(args);
  ASSERT_EQ(r.exit_code, 0) << r.err << "\n" << daemon_.log();
  const auto study = parseJson<v1::Study>(r.out);
  ASSERT_EQ(study.jobs_size(), 4);
  std::set<std::string> points;
  for (const auto& j : study.jobs()) {
    std::string p;
    for (const auto& s : j.settings()) p += s.name() + "=" + s.value() + " ";
    points.insert(p);
  }
  EXPECT_EQ(points, (std::set<std::string>{
                        "shaft-radius-mm=4 seed=1 rpm=120 ", "shaft-radius-mm=4 seed=2 rpm=120 ",
                        "shaft-radius-mm=5 seed=1 rpm=120 ", "shaft-radius-mm=5 seed=2 rpm=120 "}));
  // The value reached the spec in metres, as --shaft-radius-mm does.
  EXPECT_DOUBLE_EQ(study.jobs(0).job().spec().tank().shaft_radius_m(), 0.004);
  EXPECT_EQ(study.jobs(1).job().spec().seed(), 2u);

  const ProcResult watch = daemon_.client({"study", "watch", std::to_string(study.id())}, 240s);
  ASSERT_EQ(watch.exit_code, 0) << watch.out << watch.err << "\n" << daemon_.log();
  const ProcResult show = daemon_.client({"study", "show", std::to_string(study.id())});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  // Four beds (two radii x two seeds): nothing to reuse, and two rows per
  // radius collapse into one combination with two seeds.
  EXPECT_NE(show.out.find("Per combination"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("shaft-radius-mm=4 rpm=120"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("shaft-radius-mm=5 rpm=120"), std::string::npos) << show.out;
  const auto shown = parseJson<v1::Study>(
      daemon_.client({"--json", "study", "show", std::to_string(study.id())}).out);
  for (const auto& j : shown.jobs()) EXPECT_FALSE(j.bed_reused());
  ASSERT_EQ(shown.combinations_size(), 2);
  EXPECT_EQ(shown.combinations(0).fitted() + shown.combinations(1).fitted(), shown.done())
      << "each done job's held fit in its combination";

  // The combinations side by side (`study compare`), the first the
  // reference: a row each in the table, the CSV and the picture.
  const std::string sid0 = std::to_string(study.id());
  const std::string compare_csv = dir_.file("compare.csv");
  const ProcResult compare = daemon_.client({"study", "compare", sid0, "--csv", compare_csv});
  ASSERT_EQ(compare.exit_code, 0) << compare.err;
  EXPECT_NE(compare.out.find("shaft-radius-mm=5 rpm=120"), std::string::npos) << compare.out;
  EXPECT_NE(compare.out.find(" ref "), std::string::npos) << compare.out;
  const auto compared = lines(slurp(compare_csv));
  ASSERT_EQ(compared.size(), 3u) << "a header and one row per combination";
  EXPECT_EQ(compared[0].rfind("study_id,study_name,settings,jobs,fitted,seeds,b_by_seed", 0), 0u);
  const std::string compare_svg = dir_.file("compare.svg");
  const ProcResult drawn = daemon_.client({"study", "compare", sid0, "--svg", compare_svg});
  if (shown.combinations(0).fitted() + shown.combinations(1).fitted() > 0) {
    ASSERT_EQ(drawn.exit_code, 0) << drawn.err;
    EXPECT_NE(slurp(compare_svg).find("</svg>"), std::string::npos);
  } else {  // nothing to draw: refused, saying why
    EXPECT_NE(drawn.exit_code, 0);
    EXPECT_NE(drawn.err.find("s0-held fit"), std::string::npos) << drawn.err;
  }
  const ProcResult unknown_study = daemon_.client({"study", "compare", sid0, "999"});
  EXPECT_NE(unknown_study.exit_code, 0);
  EXPECT_NE(unknown_study.err.find("ids[1]"), std::string::npos) << unknown_study.err;
  EXPECT_EQ(daemon_.client({"study", "compare", sid0, "--svg", compare_svg, "--csv", compare_csv})
                .exit_code,
            2)
      << "--csv goes with the table, not the picture";

  // Bad sweeps are refused before anything is sent, naming the option.
  const ProcResult unknown =
      daemon_.client({"study", "submit", "--rpms", "30", "--vary", "blade-colour=red,blue"});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("blade-colour"), std::string::npos) << unknown.err;
  const ProcResult twice = daemon_.client({"study", "submit", "--rpms", "30", "--vary",
                                           "shaft-radius-mm=4,5", "--shaft-radius-mm", "6"});
  EXPECT_EQ(twice.exit_code, 2);
  EXPECT_NE(twice.err.find("also given as --shaft-radius-mm"), std::string::npos) << twice.err;
  const ProcResult bad_value =
      daemon_.client({"study", "submit", "--rpms", "30", "--vary", "particles=80,lots"});
  EXPECT_EQ(bad_value.exit_code, 2);
  EXPECT_NE(bad_value.err.find("particles=lots"), std::string::npos) << bad_value.err;
  const ProcResult bad_rpm = daemon_.client({"study", "submit", "--rpms", "30,-5"});
  EXPECT_EQ(bad_rpm.exit_code, 2);
  EXPECT_NE(bad_rpm.err.find("--rpm"), std::string::npos) << bad_rpm.err;
  const ProcResult list = daemon_.client({"--json", "study", "list"});
  EXPECT_EQ(lines(list.out).size(), 1u) << "no refused study was stored";

  // study cancel stops every job that has not ended, queued or running.
  std::vector<std::string> more = {"--json", "study", "submit", "--rpms", "60,120,180"};
  for (const auto& a : tinyScene("3")) more.push_back(a);
  const ProcResult second = daemon_.client(more);
  ASSERT_EQ(second.exit_code, 0) << second.err;
  const std::string sid = std::to_string(parseJson<v1::Study>(second.out).id());
  const ProcResult cancel = daemon_.client({"study", "cancel", sid});
  ASSERT_EQ(cancel.exit_code, 0) << cancel.err;
  EXPECT_NE(cancel.out.find("cancel requested for 3 of 3"), std::string::npos) << cancel.out;
  const ProcResult ended = daemon_.client({"study", "watch", sid}, 120s);
  EXPECT_EQ(ended.exit_code, 4) << "a cancelled study ends as not done\n" << ended.out;
  EXPECT_NE(ended.out.find("0 done, 0 failed, 3 cancelled"), std::string::npos) << ended.out;
  // The jobs cancelled before their first sample: nothing to fit, said
  // briefly (the speeds behind the first wait for its bed, so they never
  // started).
  const ProcResult unrun = daemon_.client({"study", "show", sid});
  ASSERT_EQ(unrun.exit_code, 0) << unrun.err;
  EXPECT_NE(unrun.out.find("(no samples yet)"), std::string::npos) << unrun.out;
}

}  // namespace
}  // namespace ustir::e2e
