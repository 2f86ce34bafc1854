// ustir-client: a thin command line over the ustir.v1 JobService.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cctype>
#include <cstdlib>
#include <deque>
#include <functional>
#include <iostream>
#include <string>

#include "client/client.h"

namespace {

using ustir::client::kUsage;
using ustir::v1::JobSpec;

// A length given on the command line in millimetres; the JobSpec field it
// sets is in metres.
struct MillimetreOption {
  CLI::Option* option = nullptr;
  double mm = 0.0;
  std::function<void(JobSpec&, double)> set_m;
};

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
      "4 (watch/--follow) the job failed or was cancelled."};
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
  double rpm = 0, revs = 0, time_step = 0, rayleigh = 0, interval = 0;
  int particles = 0, samples_per_rev = 0, trajectory_random = 0, blades = 0, grid_nx = 0,
      grid_ny = 0;
  std::uint64_t seed = 0;
  std::string shape, fill;
  bool lid = false, follow = false;
  std::vector<int> snapshot_revs, trajectory_particles;
  std::vector<double> velocity_angles;
  submit->add_option("--rpm", rpm, "shaft speed [rev/min], > 0")->required();
  auto* o_revs = submit->add_option("--revs", revs, "revolutions to stir (default 15)");
  auto* o_particles =
      submit->add_option("--particles", particles, "number of grains (default 5000)");
  auto* o_shape = submit->add_option(
      "--shape", shape, "grain shape: sphere | ellipsoid | multisphere[:N] (default ellipsoid)");
  auto* o_dt = submit->add_option("--time-step", time_step,
                                  "time step [s]; default: a fraction of the Rayleigh time");
  auto* o_rayleigh = submit->add_option("--rayleigh-fraction", rayleigh,
                                        "time step as a fraction of the Rayleigh time (0.2)");
  auto* o_seed = submit->add_option("--seed", seed, "random seed (default 1)");
  auto* o_fill = submit->add_option("--fill", fill, "layered | all-at-once (default layered)");
  auto* o_lid = submit->add_flag("--lid", lid, "close the open top of the tank with a lid");
  auto* o_spr = submit->add_option("--samples-per-rev", samples_per_rev,
                                   "separation-index samples per revolution (default 1)");
  // Tank geometry and the separation-index grid (eqs. 7-9), in mm on the
  // command line; defaults are the reference tank of Liu et al. (2015).
  std::deque<MillimetreOption> lengths;  // a deque keeps each option's address
  auto addMm = [&](const std::string& name, const std::string& help,
                   std::function<void(JobSpec&, double)> set_m) {
    MillimetreOption& o = lengths.emplace_back();
    o.set_m = std::move(set_m);
    o.option = submit->add_option(name, o.mm, help)->group("Tank and grid (lengths in mm)");
  };
  addMm("--tank-length-mm", "tank length B along the axis, z in [0, B] [mm] (default 82)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_length_m(m); });
  addMm("--tank-radius-mm", "radius R of the half-cylinder bottom [mm] (default 33)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_radius_m(m); });
  addMm("--tank-height-mm", "tank height H, bottom to top [mm] (default 115)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_tank_height_m(m); });
  addMm("--shaft-z-min-mm", "start of the shaft along the axis [mm] (default 0.5)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_shaft_z_min_m(m); });
  addMm("--shaft-z-max-mm",
        "end of the shaft along the axis [mm] (default 81.5); must be <= the tank length",
        [](JobSpec& s, double m) { s.mutable_tank()->set_shaft_z_max_m(m); });
  auto* o_blades = submit->add_option("--blades", blades, "number of blades (default 8)")
                       ->group("Tank and grid (lengths in mm)");
  addMm("--blade-first-z-mm", "centre of the first blade along the axis [mm] (default 6)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_first_z_m(m); });
  addMm("--blade-pitch-mm", "blade centre-to-centre spacing along the axis [mm] (default 10)",
        [](JobSpec& s, double m) { s.mutable_tank()->set_blade_pitch_m(m); });
  addMm("--slab-z-mm", "centre of the counting slab along the axis [mm] (default 41)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_slab_center_z_m(m); });
  addMm("--slab-thickness-mm", "thickness of the counting slab along the axis [mm] (default 14)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dz_m(m); });
  auto* o_grid_nx = submit->add_option("--grid-nx", grid_nx, "grid cells across x (default 5)")
                        ->group("Tank and grid (lengths in mm)");
  auto* o_grid_ny = submit->add_option("--grid-ny", grid_ny, "grid cells up y (default 8)")
                        ->group("Tank and grid (lengths in mm)");
  addMm("--cell-dx-mm", "grid cell width along x [mm] (default 14.3)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dx_m(m); });
  addMm("--cell-dy-mm", "grid cell height along y [mm] (default 14.5)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_cell_dy_m(m); });
  addMm("--grid-x-min-mm", "x of the grid's left edge [mm] (default -35.75)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_grid_x_min_m(m); });
  addMm("--grid-y-min-mm", "y of the grid's bottom edge [mm] (default -33)",
        [](JobSpec& s, double m) { s.mutable_analysis()->set_grid_y_min_m(m); });
  submit->footer(
      "Not settable from here (the reference values of Liu et al. 2015, Table 1, apply): grain\n"
      "semi-axes, materials, contact parameters, shaft radius, blade reach, arc radius, width\n"
      "and thickness. Submit a JobSpec through the gRPC API to change them.");
  submit->add_option("--snapshot-revs", snapshot_revs,
                     "keep VTK snapshots at these whole revolutions (0 = settled bed)");
  submit->add_option("--trajectory-particles", trajectory_particles,
                     "record the XY trajectories of these particle ids");
  auto* o_traj_random = submit->add_option("--trajectory-random", trajectory_random,
                                           "also record this many random particles");
  auto* o_interval = submit->add_option("--trajectory-interval", interval,
                                        "trajectory sampling interval [s] (0.01)");
  submit->add_option("--velocity-angles", velocity_angles,
                     "record velocity fields at these shaft angles [deg]");
  submit->add_flag("--follow", follow, "then watch the job until it ends");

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

  auto* cancel = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel->add_option("ID", id, "job id")->required()->check(kJobId);

  std::vector<std::int64_t> ids;
  auto* fit = app.add_subcommand(
      "fit", "fit S = s0 + a exp(-b N) per run (eq. 10) and pool the runs (eq. 11)");
  fit->add_option("ID", ids, "job ids")->required()->check(kJobId);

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

  if (submit->parsed()) {
    ustir::v1::JobSpec spec;
    if (!(rpm > 0)) {
      std::cerr << "ustir-client: --rpm must be > 0, got " << rpm << "\n";
      return kUsage;
    }
    spec.set_rpm(rpm);
    if (o_revs->count()) spec.set_revolutions(revs);
    if (o_particles->count()) spec.set_particle_count(particles);
    if (o_shape->count()) {
      const auto parsed = ustir::client::parseShape(shape);
      if (!parsed) {
        std::cerr << "ustir-client: --shape: expected sphere, ellipsoid or multisphere[:N], got '"
                  << shape << "'\n";
        return kUsage;
      }
      *spec.mutable_shape() = *parsed;
    }
    if (o_dt->count()) spec.set_time_step_s(time_step);
    if (o_rayleigh->count()) spec.set_rayleigh_fraction(rayleigh);
    if (o_seed->count()) spec.set_seed(seed);
    if (o_fill->count()) {
      if (fill == "layered") {
        spec.set_fill(ustir::v1::FILL_MODE_LAYERED);
      } else if (fill == "all-at-once") {
        spec.set_fill(ustir::v1::FILL_MODE_ALL_AT_ONCE);
      } else {
        std::cerr << "ustir-client: --fill: expected layered or all-at-once, got '" << fill
                  << "'\n";
        return kUsage;
      }
    }
    if (o_lid->count()) spec.mutable_tank()->set_lid(lid);
    auto* analysis = spec.mutable_analysis();
    if (o_spr->count()) analysis->set_samples_per_revolution(samples_per_rev);
    if (o_blades->count()) spec.mutable_tank()->set_blade_count(blades);
    if (o_grid_nx->count()) analysis->set_grid_nx(grid_nx);
    if (o_grid_ny->count()) analysis->set_grid_ny(grid_ny);
    for (const MillimetreOption& o : lengths) {
      if (o.option->count()) o.set_m(spec, o.mm * 1e-3);
    }
    for (int r : snapshot_revs) analysis->add_snapshot_revolutions(r);
    for (int p : trajectory_particles) analysis->add_trajectory_particles(p);
    if (o_traj_random->count()) analysis->set_trajectory_random_count(trajectory_random);
    if (o_interval->count()) analysis->set_trajectory_interval_s(interval);
    for (double a : velocity_angles) analysis->add_velocity_field_angles_deg(a);
    return client.submit(spec, follow);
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
