// ustir-client: a thin command line over the ustir.v1 JobService.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cctype>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>

#include "client/client.h"
#include "client/study_options.h"
#include "client/submit_options.h"

using ustir::client::kUsage;

namespace {

// Job ids are positive int64s; CLI::PositiveNumber would print its range
// as two 300-digit doubles.
const CLI::Validator kJobId(
    [](std::string& text) -> std::string {
      std::size_t used = 0;
      long long value = 0;
      try {
        value = std::stoll(text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == text.size() && value >= 1) return {};
      return "a job id is a whole number >= 1, got '" + text + "'";
    },
    "ID>=1", "job id");

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ustir-client: submit DEM rice-mixing jobs to ustird and query them.\n"
      "Exit status: 0 ok, 1 the server refused, 2 bad argument, 3 ustird unreachable,\n"
      "4 (watch, --follow, study watch) a job failed or was cancelled."};
  app.require_subcommand(1);
  app.fallthrough();  // global options may follow the subcommand
  std::string server = "127.0.0.1:50051";
  bool json = false;
  app.add_option("--server", server, "ustird address HOST:PORT")
      ->envname("USTIR_SERVER")
      ->capture_default_str();
  app.add_flag("--json", json, "print protobuf JSON (one object per line) instead of tables");
  std::string tls_ca, token_file;
  app.add_option("--tls-ca", tls_ca, "PEM roots to trust: talk TLS to ustird")
      ->envname("USTIR_TLS_CA")
      ->check(CLI::ExistingFile);
  app.add_option("--token-file", token_file,
                 "file holding the bearer token ustird requires (or set USTIR_TOKEN)")
      ->check(CLI::ExistingFile);

  // submit ---------------------------------------------------------------------
  auto* submit = app.add_subcommand(
      "submit", "queue a mixing job; unset options take the reference scene's defaults");
  const ustir::client::SubmitOptions submit_options(*submit);

  // watch / list / show / cancel / fit / export ------------------------------
  std::int64_t id = 0;
  auto* watch = app.add_subcommand("watch", "stream a job's progress until it ends");
  watch->add_option("ID", id, "job id")->required()->check(kJobId);

  auto* list = app.add_subcommand("list", "list jobs, oldest first");
  std::string state;
  double list_rpm = 0;
  int page_size = 0;
  std::string page_token;
  bool all_pages = false;
  list->add_option("--state", state,
                   "only jobs in this state: queued|running|done|failed|cancelled");
  auto* o_list_rpm = list->add_option("--rpm", list_rpm, "only jobs at this shaft speed");
  list->add_option("--limit", page_size, "jobs per page (default 50, at most 1000)")
      ->check(CLI::Range(1, 1000));
  list->add_option("--page-token", page_token, "continue after a previous page");
  list->add_flag("--all", all_pages, "fetch every page");

  auto* show = app.add_subcommand("show", "show one job and its samples");
  show->add_option("ID", id, "job id")->required()->check(kJobId);

  auto* workers = app.add_subcommand(
      "workers",
      "list ustird's workers (its own and ustir-worker processes): host, threads, "
      "current job, last heartbeat");
  auto* cancel = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel->add_option("ID", id, "job id")->required()->check(kJobId);

  auto* resume = app.add_subcommand(
      "resume", "carry a failed job on from its last checkpoint with another time step");
  resume->add_option("ID", id, "job id (a failed job)")->required()->check(kJobId);
  double resume_fraction = 0, resume_step = 0;
  auto* o_resume_fraction =
      resume
          ->add_option("--rayleigh-fraction", resume_fraction,
                       "the step as a fraction of the Rayleigh time, e.g. 0.1")
          ->check(CLI::PositiveNumber);
  auto* o_resume_step =
      resume->add_option("--time-step", resume_step, "the step in s")->check(CLI::PositiveNumber);
  o_resume_fraction->excludes(o_resume_step);
  resume->callback([&] {
    if (o_resume_fraction->count() + o_resume_step->count() != 1)
      throw CLI::ValidationError("resume needs one of --rayleigh-fraction F or --time-step S");
  });

  std::vector<std::int64_t> ids;
  auto* fit = app.add_subcommand(
      "fit", "fit S = s0 + a exp(-b N) per run (eq. 10) and pool the runs (eq. 11)");
  fit->add_option("ID", ids, "job ids")->required()->check(kJobId);
  double fit_held_s0 = 0;
  auto* o_fit_held =
      fit->add_option("--held-s0", fit_held_s0,
                      "also fit with s0 held at this value (a and b only; the paper's pooled s0 "
                      "is 0.0737): for runs too short to see S level off")
          ->check(CLI::Range(0.0, 0.999));

  auto* exp = app.add_subcommand("export", "write a job's results to files");
  exp->add_option("ID", id, "job id")->required()->check(kJobId);
  std::string csv, vtk, svg, png;
  auto* o_csv = exp->add_option("--csv", csv, "separation-index samples as CSV");
  auto* o_vtk = exp->add_option("--vtk", vtk, "directory for the VTK snapshots");
  auto* o_svg =
      exp->add_option("--svg", svg, "S(N) plot with the eq. 10 fit (drawn by ustird) as SVG");
  auto* o_png = exp->add_option("--png", png, "the same plot as PNG (800 x 600 pixels)");
  exp->callback([&] {
    if (o_csv->count() + o_vtk->count() + o_svg->count() + o_png->count() != 1) {
      throw CLI::ValidationError(
          "export needs exactly one of --csv FILE, --vtk DIR, "
          "--svg FILE, --png FILE");
    }
  });

  auto* del = app.add_subcommand("delete", "delete a finished job and everything stored for it");
  del->add_option("ID", id, "job id (a queued or running job: cancel it first)")
      ->required()
      ->check(kJobId);
  auto* prune = app.add_subcommand("prune", "delete finished jobs older than a duration");
  std::string older_than;
  prune
      ->add_option("--older-than", older_than,
                   "finished longer ago than this: 90s, 15m, 12h, 30d, 2w (a bare number is s)")
      ->required();

  // study submit / watch / list / show / compare / export -----------------------------------
  auto* study = app.add_subcommand(
      "study", "the paper's protocol: jobs at several speeds (and sweeps) from one bed per scene");
  study->require_subcommand(1);
  auto* study_submit = study->add_subcommand(
      "submit",
      "queue a study: one job per point of --rpms x --seeds x every --vary; the scene options "
      "are those of `submit`");
  const ustir::client::StudyOptions study_options(*study_submit);
  std::int64_t study_id = 0;
  auto* study_watch = study->add_subcommand("watch", "follow a study's jobs until all have ended");
  study_watch->add_option("ID", study_id, "study id")->required()->check(kJobId);
  auto* study_list = study->add_subcommand("list", "list studies, oldest first");
  auto* study_cancel =
      study->add_subcommand("cancel", "cancel every job of a study that has not ended");
  study_cancel->add_option("ID", study_id, "study id")->required()->check(kJobId);
  auto* study_show = study->add_subcommand(
      "show", "per job the fit of eq. 10 (free and s0 held) beside Table 2; eq. 11; sweeps");
  study_show->add_option("ID", study_id, "study id")->required()->check(kJobId);
  double held_s0 = 0;
  bool held_s0_own = false;
  auto addHeld = [&](CLI::App* cmd) {
    auto* value = cmd->add_option("--held-s0", held_s0,
                                  "the s0 of the held fits (default: the paper's pooled 0.0737)")
                      ->check(CLI::Range(0.0, 0.999));
    auto* own = cmd->add_flag("--held-s0-own", held_s0_own,
                              "hold s0 at the mean of this study's free-fit s0 instead");
    value->excludes(own);
    return value;
  };
  auto* o_show_held = addHeld(study_show);
  auto* study_compare = study->add_subcommand(
      "compare",
      "studies side by side, e.g. a sensitivity study one quantity at a time: b (s0 held) of "
      "every combination with its seeds' spread, against the first study's");
  std::vector<std::int64_t> compare_ids;
  study_compare->add_option("IDS", compare_ids, "study ids; the first is the reference")
      ->required()
      ->check(kJobId);
  double compare_held_s0 = 0;
  auto* o_compare_held =
      study_compare
          ->add_option("--held-s0", compare_held_s0,
                       "the s0 of the held fits (default: the paper's pooled 0.0737)")
          ->check(CLI::Range(0.0, 0.999));
  std::string compare_csv, compare_svg, compare_png;
  auto* o_compare_csv =
      study_compare->add_option("--csv", compare_csv, "also write the rows to this CSV file");
  auto* o_compare_svg = study_compare->add_option(
      "--svg", compare_svg,
      "instead draw them (SVG): a row per combination, a dot per seed's b, the reference's band "
      "and the paper's b dashed");
  auto* o_compare_png = study_compare->add_option("--png", compare_png, "the same drawing as PNG");
  o_compare_svg->excludes(o_compare_png);
  o_compare_csv->excludes(o_compare_svg)->excludes(o_compare_png);
  auto* study_export =
      study->add_subcommand("export", "write a study's results: a plot, a CSV or a report page");
  study_export->add_option("ID", study_id, "study id")->required()->check(kJobId);
  std::string study_svg, study_png, study_csv;
  auto* o_study_svg = study_export->add_option(
      "--svg", study_svg, "Fig. 9: every job's S(N) and fit, the paper's curve dashed (SVG)");
  auto* o_study_png = study_export->add_option("--png", study_png, "the same plot as PNG");
  auto* o_study_csv = study_export->add_option(
      "--csv", study_csv, "every sample of every job, with the job's settings as columns");
  std::string study_report;
  auto* o_study_report = study_export->add_option(
      "--report", study_report,
      "a directory for the study's page (index.html): its table beside Table 2, S(N), and per "
      "job the bed at the start and the end, trajectories and velocity fields where recorded");
  auto* o_export_held = addHeld(study_export);
  study_export->callback([&] {
    if (o_study_svg->count() + o_study_png->count() + o_study_csv->count() +
            o_study_report->count() !=
        1)
      throw CLI::ValidationError(
          "study export needs exactly one of --svg FILE, --png FILE, --csv FILE or --report DIR");
  });

  // Every bad argument exits kUsage (2), as --help says; CLI11's own codes
  // (104-114 by error class) would not match the documented ones.
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help: print it, exit 0
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    (void)app.exit(e);  // prints the message and the usage hint
    return kUsage;
  }

  ustir::client::Output output{std::cout, std::cerr, json, !json && isatty(STDOUT_FILENO) == 1};
  ustir::client::Security security;
  if (!tls_ca.empty()) security.tls_ca_pem = ustir::client::readFile(tls_ca);
  if (!token_file.empty()) {
    security.token = ustir::client::readFile(token_file);
  } else if (const char* token = std::getenv("USTIR_TOKEN"); token && *token) {
    security.token = token;
  }
  while (!security.token.empty() && std::isspace(static_cast<unsigned char>(security.token.back())))
    security.token.pop_back();
  ustir::client::Client client(server, output, security);

  if (workers->parsed()) return client.workers();
  if (study_submit->parsed()) {
    const auto request = study_options.request(std::cerr);
    if (!request) return kUsage;
    return client.studySubmit(*request, study_options.follow());
  }
  if (study_watch->parsed()) return client.studyWatch(study_id);
  if (study_list->parsed()) return client.studyList();
  if (study_cancel->parsed()) return client.studyCancel(study_id);
  if (study_show->parsed()) {
    ustir::v1::GetStudyRequest request;
    request.set_id(study_id);
    if (o_show_held->count()) request.set_held_s0(held_s0);
    request.set_held_s0_own(held_s0_own);
    return client.studyShow(request);
  }
  if (study_compare->parsed()) {
    if (o_compare_svg->count() || o_compare_png->count()) {
      ustir::v1::RenderComparisonPlotRequest request;
      for (const std::int64_t cid : compare_ids) request.add_ids(cid);
      request.set_format(o_compare_svg->count() ? ustir::v1::IMAGE_FORMAT_SVG
                                                : ustir::v1::IMAGE_FORMAT_PNG);
      if (o_compare_held->count()) request.set_held_s0(compare_held_s0);
      return client.studyComparePlot(request, o_compare_svg->count() ? compare_svg : compare_png);
    }
    ustir::v1::CompareStudiesRequest request;
    for (const std::int64_t cid : compare_ids) request.add_ids(cid);
    if (o_compare_held->count()) request.set_held_s0(compare_held_s0);
    return client.studyCompare(request, compare_csv);
  }
  if (study_export->parsed()) {
    if (o_study_csv->count()) return client.studyExportCsv(study_id, study_csv);
    if (o_study_report->count()) {
      ustir::v1::RenderStudyReportRequest request;
      request.set_id(study_id);
      if (o_export_held->count()) request.set_held_s0(held_s0);
      request.set_held_s0_own(held_s0_own);
      return client.studyExportReport(request, study_report);
    }
    ustir::v1::RenderStudyPlotRequest request;
    request.set_id(study_id);
    request.set_format(o_study_svg->count() ? ustir::v1::IMAGE_FORMAT_SVG
                                            : ustir::v1::IMAGE_FORMAT_PNG);
    if (o_export_held->count()) request.set_held_s0(held_s0);
    request.set_held_s0_own(held_s0_own);
    return client.studyExportPlot(request, o_study_svg->count() ? study_svg : study_png);
  }
  if (submit->parsed()) {
    const auto spec = submit_options.jobSpec(std::cerr);
    if (!spec) return kUsage;
    return client.submit(*spec, submit_options.follow());
  }
  if (watch->parsed()) return client.watch(id);
  if (list->parsed()) {
    ustir::v1::ListJobsRequest request;
    if (!state.empty()) {
      const auto parsed = ustir::client::parseState(state);
      if (!parsed) {
        std::cerr << "ustir-client: --state: expected queued, running, done, failed or "
                     "cancelled, got '"
                  << state << "'\n";
        return kUsage;
      }
      request.set_state(*parsed);
    }
    if (o_list_rpm->count()) request.set_rpm(list_rpm);
    request.set_page_size(page_size);
    request.set_page_token(page_token);
    return client.list(request, all_pages);
  }
  if (show->parsed()) return client.show(id);
  if (cancel->parsed()) return client.cancel(id);
  if (resume->parsed())
    return client.resume(
        id, o_resume_fraction->count() ? std::optional<double>(resume_fraction) : std::nullopt,
        o_resume_step->count() ? std::optional<double>(resume_step) : std::nullopt);
  if (fit->parsed())
    return client.fit(ids, o_fit_held->count() ? std::optional<double>(fit_held_s0) : std::nullopt);
  if (del->parsed()) return client.deleteJob(id);
  if (prune->parsed()) {
    const auto seconds = ustir::client::parseDuration(older_than);
    if (!seconds) {
      std::cerr << "ustir-client: --older-than: expected a duration > 0 such as 90s, 15m, 12h, "
                   "30d or 2w, got '"
                << older_than << "'\n";
      return kUsage;
    }
    return client.prune(*seconds);
  }
  if (exp->parsed()) {
    if (o_csv->count()) return client.exportCsv(id, csv);
    if (o_vtk->count()) return client.exportVtk(id, vtk);
    if (o_svg->count()) return client.exportPlot(id, svg, ustir::v1::IMAGE_FORMAT_SVG);
    return client.exportPlot(id, png, ustir::v1::IMAGE_FORMAT_PNG);
  }
  return kUsage;
}
