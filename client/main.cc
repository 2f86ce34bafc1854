// ustir-client: a thin command line over the ustir.v1 JobService.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <iostream>
#include <string>

#include "client/client.h"
#include "client/submit_options.h"

using ustir::client::kUsage;

int main(int argc, char** argv) {
  CLI::App app{
      "ustir-client: submit DEM rice-mixing jobs to ustird and query them.\n"
      "Exit status: 0 ok, 1 the server refused, 2 bad argument, 3 ustird unreachable,\n"
      "4 (watch/--follow) the job failed or was cancelled."};
  app.require_subcommand(1);
  app.fallthrough();  // global options may follow the subcommand
  std::string server = "127.0.0.1:50051";
  bool json = false;
  app.add_option("--server", server, "ustird address HOST:PORT")
      ->envname("USTIR_SERVER")
      ->capture_default_str();
  app.add_flag("--json", json, "print protobuf JSON (one object per line) instead of tables");

  // submit ---------------------------------------------------------------------
  auto* submit = app.add_subcommand(
      "submit", "queue a mixing job; unset options take the reference scene's defaults");
  const ustir::client::SubmitOptions submit_options(*submit);

  // watch / list / show / cancel / fit / export ------------------------------
  std::int64_t id = 0;
  auto* watch = app.add_subcommand("watch", "stream a job's progress until it ends");
  watch->add_option("ID", id, "job id")->required()->check(CLI::PositiveNumber);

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
  show->add_option("ID", id, "job id")->required()->check(CLI::PositiveNumber);

  auto* cancel = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel->add_option("ID", id, "job id")->required()->check(CLI::PositiveNumber);

  std::vector<std::int64_t> ids;
  auto* fit = app.add_subcommand(
      "fit", "fit S = s0 + a exp(-b N) per run (eq. 10) and pool the runs (eq. 11)");
  fit->add_option("ID", ids, "job ids")->required()->check(CLI::PositiveNumber);

  auto* exp = app.add_subcommand("export", "write a job's results to files");
  exp->add_option("ID", id, "job id")->required()->check(CLI::PositiveNumber);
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

  CLI11_PARSE(app, argc, argv);

  ustir::client::Output output{std::cout, std::cerr, json, !json && isatty(STDOUT_FILENO) == 1};
  ustir::client::Client client(server, output);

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
  if (fit->parsed()) return client.fit(ids);
  if (exp->parsed()) {
    if (o_csv->count()) return client.exportCsv(id, csv);
    if (o_vtk->count()) return client.exportVtk(id, vtk);
    if (o_svg->count()) return client.exportPlot(id, svg, ustir::v1::IMAGE_FORMAT_SVG);
    return client.exportPlot(id, png, ustir::v1::IMAGE_FORMAT_PNG);
  }
  return kUsage;
}
