// mixing_study: the reference study of Liu et al., Acta Phys. Sin. 64,
// 114501 (2015), section 3.3: the separation index S (eqs. 7-9) per shaft
// revolution at 10, 20 and 30 rpm, all stirred from one settled bed, each
// fitted with S = s0 + a exp(-b N) (eq. 10) beside the paper's Table 2 and
// pooled as mean +- sd (eq. 11), with the wall time per revolution.
//
// Writes to --out DIR: separation.csv (every sample), fits.csv, bed.bin
// (the settled bed, reusable with --bed), and per rpm R
//   snapshot-R-rpm-start.vtk, snapshot-R-rpm-end.vtk  (ParaView)
// and, when built with ustir::plot, separation.svg (Fig. 9) and per rpm
//   cross-section-R-rpm-start.svg/.png, cross-section-R-rpm-end.svg/.png (Fig. 3)
//   trajectories-R-rpm.svg/.png                (Fig. 4: XY paths of 3 grains)
//   velocity-R-rpm-A-deg.svg/.png               (Figs. 5-7: mean XY velocity,
//                                                 last revolution, shaft angle A)
// Frames and units: the tank axis is z, y up, x across; plots in mm and mm/s.
//
// Full size (5000 ellipsoids, 15 revolutions) takes days on 2 cores; a quick check:
//   mixing_study --particles 500 --revs 2 --shape sphere --rayleigh-fraction 0.3
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "bench/cli.h"
#include "core/analysis/exponential_fit.h"
#include "core/parallel/executor.h"
#include "core/study/fill.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#ifdef USTIR_HAVE_PLOT
#include "plot/plot.h"
#endif

using namespace ustir::core;

namespace {

// Table 2 of the paper: s0, a, b [1/rev], R^2 per rpm.
struct PaperFit {
  double rpm, s0, a, b, r2;
};
constexpr PaperFit kTable2[] = {{10, 0.0756, 0.3857, 0.2311, 0.9956},
                                {20, 0.0714, 0.3970, 0.2327, 0.9935},
                                {30, 0.0740, 0.3894, 0.2368, 0.9912}};

struct Options {
  int particles = 5000;
  std::vector<double> rpms{10, 20, 30};
  std::vector<double> revs{15.0};  // one value, or one per rpm
  std::string shape = "ellipsoid";
  double rayleigh_fraction = 0.2;
  int threads = 2;
  int samples_per_rev = 1;
  std::string fill = "layered";
  std::uint64_t seed = 1;
  std::string bed;    // a settled bed to start from (bed.bin of an earlier run)
  std::string refit;  // an earlier run's separation.csv: fit and draw it, run nothing
  std::string out = "mixing_study_out";
};

void parse(int argc, char** argv, Options& o) {
  namespace bench = ustir::bench;
  CLI::App app{
      "mixing_study: stirs one settled bed (poured and settled here, or read from --bed) at\n"
      "each rpm for its number of revolutions; prints S per sample and the fits of eq. (10)\n"
      "beside the paper's Table 2; writes CSV, VTK and pictures to --out.\n"
      "--refit fits and draws an earlier run's samples again, running nothing.",
      "mixing_study"};
  bench::configure(app);
  app.add_option("--particles", o.particles, "grains [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  std::string rpms = bench::joinNumbers(o.rpms), revs = bench::joinNumbers(o.revs);
  app.add_option("--rpms", rpms, "shaft speeds, comma-separated [rev/min], each > 0")
      ->capture_default_str()
      ->check(bench::numberListCheck([](double x) { return x > 0; }, "> 0"));
  app.add_option("--revs", revs,
                 "revolutions to stir: one value for every rpm, or one per rpm, "
                 "comma-separated [rev], each > 0")
      ->capture_default_str()
      ->check(bench::numberListCheck([](double x) { return x > 0; }, "> 0"));
  app.add_option("--shape", o.shape, "grain shape: sphere, ellipsoid or multisphere:N (N = 2..32)")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const auto shape = parseShapeModel(text);
            return shape.ok() ? "" : shape.error().message;
          },
          ""));
  app.add_option("--rayleigh-fraction", o.rayleigh_fraction,
                 "time step as a fraction of the Rayleigh time, in (0, 1]")
      ->capture_default_str()
      ->check(bench::numberCheck([](double f) { return f > 0 && f <= 1; }, "in (0, 1]"));
  app.add_option("--threads", o.threads, "worker threads [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--samples-per-rev", o.samples_per_rev,
                 "separation-index samples per revolution [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--fill", o.fill,
                 "layered: pour and settle one layer, then the other on top; all: pour all, "
                 "settle, label the lower half")
      ->capture_default_str()
      ->check(CLI::IsMember({"layered", "all"}));
  app.add_option("--seed", o.seed, "random seed of the pour")->capture_default_str();
  app.add_option("--bed", o.bed,
                 "start from this settled bed (bed.bin of an earlier run) instead of pouring one");
  app.add_option("--refit", o.refit,
                 "an earlier run's separation.csv: fit and draw it into --out, run nothing");
  app.add_option("--out", o.out, "directory for the CSV, VTK and pictures")->capture_default_str();
  bench::parseOrExit(app, argc, argv);
  o.rpms = bench::numberList(rpms);
  o.revs = bench::numberList(revs);
  if (o.revs.size() != 1 && o.revs.size() != o.rpms.size())
    bench::failFlag(app, "--revs",
                    "give one value or one per rpm (" + std::to_string(o.rpms.size()) + ")");
}

const PaperFit* paperFit(double rpm) {
  for (const PaperFit& p : kTable2)
    if (p.rpm == rpm) return &p;
  return nullptr;
}

#ifdef USTIR_HAVE_PLOT
// Writes stem.svg and stem.png with the same drawing.
template <typename Draw>
void bothFormats(const std::string& stem, Draw&& draw) {
  for (const char* ext : {".svg", ".png"}) {
    Result<ustir::plot::PlotInfo> r = draw(stem + ext);
    if (!r.ok())
      std::fprintf(stderr, "plot %s%s: %s\n", stem.c_str(), ext, r.error().message.c_str());
  }
}

ustir::plot::TankOutline outlineOf(const MixingSpec& spec) {
  ustir::plot::TankOutline t;
  t.radius_m = spec.tank.tank_radius_m;
  t.wall_top_y_m = spec.tank.tank_height_m - spec.tank.tank_radius_m;
  return t;
}

void drawCrossSection(const MixingRun& run, const MixingSpec& spec, const std::string& stem,
                      const std::string& title) {
  Result<std::vector<analysis::ProjectedEllipse>> cs = run.crossSection();
  if (!cs.ok()) {
    std::fprintf(stderr, "cross-section: %s\n", cs.error().message.c_str());
    return;
  }
  ustir::plot::FigureOptions fig;
  fig.title = title;
  fig.width_px = 640;
  fig.height_px = 760;
  bothFormats(stem, [&](const std::string& path) {
    return ustir::plot::plotCrossSection(path, *cs, outlineOf(spec),
                                         ustir::plot::ParticleGlyph::kEllipse, fig);
  });
}

void drawRecordings(const MixingRun& run, const MixingSpec& spec, const std::string& dir, int rpm) {
  const std::string tag = std::to_string(rpm) + "-rpm";
  std::vector<ustir::plot::TrajectoryPath> paths;
  for (const Trajectory& t : run.trajectories()) {
    ustir::plot::TrajectoryPath p;
    p.label = "grain " + std::to_string(t.particle);
    for (const TrajectoryPoint& pt : t.points) {
      p.x_m.push_back(pt.x_m);
      p.y_m.push_back(pt.y_m);
    }
    paths.push_back(std::move(p));
  }
  ustir::plot::FigureOptions fig;
  fig.width_px = 640;
  fig.height_px = 760;
  fig.title = "Trajectories in XY, " + std::to_string(rpm) + " rpm (Fig. 4)";
  bothFormats(dir + "/trajectories-" + tag, [&](const std::string& path) {
    return ustir::plot::plotTrajectories(path, paths, outlineOf(spec), fig);
  });
  const std::vector<VelocityField> fields = run.velocityFields();
  if (fields.empty()) return;
  // The last revolution with a field at every angle (a run that ends on a
  // whole revolution records the first angle of the next one too).
  std::map<int, int> per_rev;
  int most = 0;
  for (const VelocityField& f : fields) most = std::max(most, ++per_rev[f.revolution]);
  int last_rev = 0;
  for (const auto& [rev, n] : per_rev)
    if (n == most) last_rev = rev;
  for (const VelocityField& f : fields) {
    if (f.revolution != last_rev) continue;
    analysis::VelocityField a;
    a.nx = f.nx;
    a.ny = f.ny;
    a.x_min_m = f.x_min_m;
    a.y_min_m = f.y_min_m;
    a.dx_m = f.dx_m;
    a.dy_m = f.dy_m;
    a.vx_m_s = f.vx_m_s;
    a.vy_m_s = f.vy_m_s;
    a.count = f.count;
    const int deg = static_cast<int>(std::lround(f.shaft_angle_deg));
    fig.title = "Mean XY velocity, " + std::to_string(rpm) + " rpm, revolution " +
                std::to_string(f.revolution) + ", shaft at " + std::to_string(deg) + " deg";
    bothFormats(dir + "/velocity-" + tag + "-" + std::to_string(deg) + "-deg",
                [&](const std::string& path) {
                  return ustir::plot::plotVelocityField(path, a, outlineOf(spec), fig);
                });
  }
}
#endif

// The S(N) of one rpm.
struct Series {
  double rpm, revs, wall_per_rev;
  std::vector<double> n, s;
};

// The paper's pooled s0 (mean of Table 2): the asymptote held fixed for runs
// too short to show S levelling off.
constexpr double kPaperS0 = 0.0737;

// Fits eq. (10) to each series, freely and with s0 held at kPaperS0, prints
// them beside Table 2, pools them (eq. 11), writes DIR/fits.csv and the
// S(N) picture.
void report(const std::vector<Series>& all, const std::string& out) {
  std::vector<std::optional<analysis::ExponentialFit>> free_fits, fixed_fits;
  std::vector<analysis::ExponentialFit> fits;
  for (const Series& se : all) {
    Result<analysis::ExponentialFit> f = analysis::fitExponentialDecay(se.n, se.s);
    if (f.ok()) {
      free_fits.emplace_back(*f);
      fits.push_back(*f);
    } else {
      free_fits.emplace_back(std::nullopt);
      std::printf("%g rpm: fit of eq. (10) not possible: %s\n", se.rpm, f.error().message.c_str());
    }
    Result<analysis::ExponentialFit> g =
        analysis::fitExponentialDecayFixedAsymptote(se.n, se.s, kPaperS0);
    fixed_fits.push_back(g.ok() ? std::optional(*g) : std::nullopt);
  }
  std::printf("\nEq. (10) S = s0 + a exp(-b N), ours vs the paper's Table 2\n");
  std::printf(
      "  rpm |     s0      a      b     R^2 | paper s0      a      b     R^2 | wall/rev [s]\n");
  std::ofstream fcsv(out + "/fits.csv");
  fcsv << "rpm,s0,a,b,r_squared,paper_s0,paper_a,paper_b,paper_r_squared,wall_s_per_rev,"
          "fixed_s0_a,fixed_s0_a_se,fixed_s0_b,fixed_s0_b_se,fixed_s0_r_squared\n";
  for (std::size_t k = 0; k < all.size(); ++k) {
    const Series& se = all[k];
    const PaperFit* p = paperFit(se.rpm);
    if (free_fits[k]) {
      const auto& f = *free_fits[k];
      std::printf("  %3g | %.4f %.4f %.4f %.4f |", se.rpm, f.s0, f.a, f.b, f.r_squared);
      fcsv << se.rpm << ',' << f.s0 << ',' << f.a << ',' << f.b << ',' << f.r_squared;
    } else {
      std::printf("  %3g |     (no fit)                  |", se.rpm);
      fcsv << se.rpm << ",,,,";
    }
    if (p) {
      std::printf("   %.4f %.4f %.4f %.4f | %.1f\n", p->s0, p->a, p->b, p->r2, se.wall_per_rev);
      fcsv << ',' << p->s0 << ',' << p->a << ',' << p->b << ',' << p->r2;
    } else {
      std::printf("   (not in the paper)            | %.1f\n", se.wall_per_rev);
      fcsv << ",,,,";
    }
    fcsv << ',' << se.wall_per_rev;
    if (fixed_fits[k]) {
      const auto& g = *fixed_fits[k];
      fcsv << ',' << g.a << ',' << g.a_se << ',' << g.b << ',' << g.b_se << ',' << g.r_squared;
    } else {
      fcsv << ",,,,,";
    }
    fcsv << '\n';
  }
  std::printf(
      "\nEq. (10) with s0 held at %.4f (the paper's pooled s0: a run of a few revolutions does\n"
      "not see S level off, and the free fit trades s0 against a)\n"
      "  rpm |      a +- se       b +- se      R^2 | paper a      b\n",
      kPaperS0);
  for (std::size_t k = 0; k < all.size(); ++k) {
    const PaperFit* p = paperFit(all[k].rpm);
    if (!fixed_fits[k]) {
      std::printf("  %3g |     (no fit)\n", all[k].rpm);
      continue;
    }
    const auto& g = *fixed_fits[k];
    std::printf("  %3g | %.4f +- %.4f  %.4f +- %.4f  %.4f |", all[k].rpm, g.a, g.a_se, g.b, g.b_se,
                g.r_squared);
    if (p)
      std::printf(" %.4f %.4f\n", p->a, p->b);
    else
      std::printf(" -\n");
  }
  Result<analysis::PooledFit> pooled = analysis::poolFits(fits);
  if (pooled.ok()) {
    std::printf(
        "\nEq. (11), pooled over %d runs: s0 = %.4f +- %.4f, a = %.4f +- %.4f, b = %.4f +- "
        "%.4f\n",
        pooled->runs, pooled->s0.mean, pooled->s0.sd, pooled->a.mean, pooled->a.sd, pooled->b.mean,
        pooled->b.sd);
  } else {
    std::printf("\nEq. (11): %s\n", pooled.error().message.c_str());
  }
  std::vector<analysis::ExponentialFit> fixed;
  for (const auto& g : fixed_fits)
    if (g) fixed.push_back(*g);
  if (Result<analysis::PooledFit> pf = analysis::poolFits(fixed); pf.ok())
    std::printf("Eq. (11) over the s0-held fits (%d runs): a = %.4f +- %.4f, b = %.4f +- %.4f\n",
                pf->runs, pf->a.mean, pf->a.sd, pf->b.mean, pf->b.sd);
  // The paper prints eq. (11) as ranges; the mean +- sd of its Table 2 is
  // s0 = 0.0737 +- 0.0021, a = 0.3907 +- 0.0058, b = 0.2335 +- 0.0029.
  std::printf(
      "Paper eq. (11): S = (0.0715 - 0.0758) + (0.3849 - 0.3965) exp(-(0.2306 - 0.2365) N)\n"
      "  (mean +- sd of its Table 2: s0 = 0.0737 +- 0.0021, a = 0.3907 +- 0.0058, "
      "b = 0.2335 +- 0.0029)\n");

#ifdef USTIR_HAVE_PLOT
  std::vector<ustir::plot::SeparationSeries> plot_series;
  // One kind of fit for every curve: the free fits where all converged,
  // else the s0-held ones.
  const bool all_free =
      std::all_of(free_fits.begin(), free_fits.end(), [](const auto& f) { return f.has_value(); });
  for (std::size_t k = 0; k < all.size(); ++k)
    plot_series.push_back({std::to_string(static_cast<int>(all[k].rpm)) + " rpm", all[k].n,
                           all[k].s, all_free ? free_fits[k] : fixed_fits[k], std::nullopt, ""});
  ustir::plot::FigureOptions fig;
  fig.title = "Separation index S(N), eq. (10)";
  bothFormats(out + "/separation", [&](const std::string& path) {
    return ustir::plot::plotSeparationCurve(path, plot_series, fig);
  });
  std::printf("wrote %s/separation.svg, .png\n", out.c_str());
#endif
  std::printf("wrote %s/fits.csv\n", out.c_str());
}

// Series from an earlier run's separation.csv (columns as written below).
Result<std::vector<Series>> readSeparationCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return invalidArgument("--refit: cannot read " + path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<Series> all;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<double> v;
    for (std::string cell; std::getline(ss, cell, ',');)
      v.push_back(std::strtod(cell.c_str(), nullptr));
    if (v.size() < 9) return invalidArgument("--refit: short line in " + path + ": " + line);
    if (all.empty() || all.back().rpm != v[0]) all.push_back({v[0], 0.0, 0.0, {}, {}});
    Series& se = all.back();
    se.n.push_back(v[2]);
    se.s.push_back(v[4]);
    se.revs = std::max(se.revs, v[2]);
    se.wall_per_rev = se.revs > 0 ? v[8] / se.revs : 0.0;
  }
  if (all.empty()) return invalidArgument("--refit: no samples in " + path);
  return all;
}

void writeText(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  parse(argc, argv, o);
  if (!o.refit.empty()) {
    Result<std::vector<Series>> series = readSeparationCsv(o.refit);
    if (!series.ok()) {
      std::fprintf(stderr, "%s\n", series.error().message.c_str());
      return 2;
    }
    std::filesystem::create_directories(o.out);
    report(*series, o.out);
    return 0;
  }
  Result<ShapeModel> shape = parseShapeModel(o.shape);
  if (!shape.ok()) {
    std::fprintf(stderr, "%s\n", shape.error().message.c_str());
    return 2;
  }
  MixingSpec spec;
  spec.particle_count = o.particles;
  spec.revolutions = o.revs.front();
  spec.shape = *shape;
  spec.rayleigh_fraction = o.rayleigh_fraction;
  spec.seed = o.seed;
  spec.fill = o.fill == "all" ? FillMode::kAllAtOnce : FillMode::kLayered;
  spec.analysis.samples_per_revolution = o.samples_per_rev;
  spec.analysis.trajectory_random_count = 3;          // Fig. 4
  spec.analysis.trajectory_interval_s = 0.01;         // s
  spec.analysis.velocity_field_angles_deg = {0, 90};  // Figs. 5-7
  if (Status s = validate(spec); !s.ok()) {
    std::fprintf(stderr, "bad spec: %s\n", s.error().message.c_str());
    return 2;
  }
  std::filesystem::create_directories(o.out);
  ThreadPoolExecutor ex(o.threads);

  std::printf("mixing_study: %d %s grains, rayleigh_fraction %.3g, %d thread(s)\n", o.particles,
              toString(*shape).c_str(), o.rayleigh_fraction, o.threads);
  std::vector<std::uint8_t> bed;
  if (!o.bed.empty()) {
    std::ifstream in(o.bed, std::ios::binary);
    if (!in) {
      std::fprintf(stderr, "--bed: cannot read %s\n", o.bed.c_str());
      return 2;
    }
    bed.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    std::printf("bed read from %s\n", o.bed.c_str());
  } else {
    const auto t_fill = std::chrono::steady_clock::now();
    double last_print = -1.0;
    Result<std::vector<std::uint8_t>> settled = settleBed(spec, ex, [&](const FillProgress& p) {
      if (p.sim_time_s - last_print >= 0.1) {
        last_print = p.sim_time_s;
        std::printf("  fill: t = %.2f s, %d poured, KE/grain = %.3g J\n", p.sim_time_s,
                    p.particles_poured, p.kinetic_energy_j / p.particles_poured);
        std::fflush(stdout);
      }
    });
    if (!settled.ok()) {
      std::fprintf(stderr, "fill failed: %s\n", settled.error().message.c_str());
      return 1;
    }
    bed = std::move(settled).value();
    std::printf("bed settled in %.1f s wall\n", secondsSince(t_fill));
  }
  std::ofstream(o.out + "/bed.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(bed.data()), static_cast<std::streamsize>(bed.size()));

  std::ofstream csv(o.out + "/separation.csv");
  csv << "rpm,index,revolution,sim_time_s,separation_index,lacey_index,particles_in_slab,"
         "particles_lost,wall_time_s,recoveries,max_overlap_fraction,pinches\n";
  std::vector<Series> all;
  for (std::size_t k = 0; k < o.rpms.size(); ++k) {
    MixingSpec run_spec = spec;
    run_spec.rpm = o.rpms[k];
    run_spec.revolutions = o.revs.size() == 1 ? o.revs[0] : o.revs[k];
    if (Status s = validate(run_spec); !s.ok()) {
      std::fprintf(stderr, "bad spec: %s\n", s.error().message.c_str());
      return 2;
    }
    Result<std::unique_ptr<MixingRun>> run = createMixingRunFromBed(run_spec, bed);
    if (!run.ok()) {
      std::fprintf(stderr, "run: %s\n", run.error().message.c_str());
      return 1;
    }
    const int rpm = static_cast<int>(std::lround(run_spec.rpm));
    const std::string tag = o.out + "/snapshot-" + std::to_string(rpm) + "-rpm";
    writeText(tag + "-start.vtk", (*run)->vtkSnapshot());
#ifdef USTIR_HAVE_PLOT
    drawCrossSection(**run, run_spec,
                     o.out + "/cross-section-" + std::to_string(rpm) + "-rpm-start",
                     "Settled bed, slab z = 41 +- 7 mm (Fig. 3a)");
#endif
    Series series{run_spec.rpm, run_spec.revolutions, 0.0, {}, {}};
    std::printf(
        "\n%g rpm, %g revolutions:\n     N        S   Lacey  N_slab  lost  wall[s]  recovered\n",
        run_spec.rpm, run_spec.revolutions);
    double wall = 0.0;
    while ((*run)->phase() != RunPhase::kFinished) {
      Result<Sample> s = (*run)->advance(ex, nullptr);
      if (!s.ok()) {
        std::fprintf(stderr, "%g rpm failed: %s\n", run_spec.rpm, s.error().message.c_str());
        return 1;
      }
      std::printf("  %5.2f  %.4f  %.4f  %6d  %4d  %7.1f  %9d\n", s->revolution, s->separation_index,
                  s->lacey_index, s->particles_in_slab, s->particles_lost, s->wall_time_s,
                  s->recoveries);
      std::fflush(stdout);
      csv << run_spec.rpm << ',' << s->index << ',' << s->revolution << ',' << s->sim_time_s << ','
          << s->separation_index << ',' << s->lacey_index << ',' << s->particles_in_slab << ','
          << s->particles_lost << ',' << s->wall_time_s << ',' << s->recoveries << ','
          << s->max_overlap_fraction << ',' << s->pinches << '\n';
      csv.flush();
      series.n.push_back(s->revolution);
      series.s.push_back(s->separation_index);
      wall = s->wall_time_s;
    }
    series.wall_per_rev = wall / run_spec.revolutions;
    for (const FineStretch& f : (*run)->fineStretches())
      std::printf(
          "  stepped at %.3g s (own %.3g s) from t = %.4f to %.4f s after a fault at "
          "t = %.4f s: %s\n",
          f.time_step_s, f.own_step_s, f.start_s, f.end_s, f.fault_time_s, f.reason.c_str());
    writeText(tag + "-end.vtk", (*run)->vtkSnapshot());
#ifdef USTIR_HAVE_PLOT
    drawCrossSection(**run, run_spec, o.out + "/cross-section-" + std::to_string(rpm) + "-rpm-end",
                     "After " + std::to_string(static_cast<int>(run_spec.revolutions)) +
                         " revolutions at " + std::to_string(rpm) + " rpm (Fig. 3b)");
    drawRecordings(**run, run_spec, o.out, rpm);
#endif
    all.push_back(std::move(series));
  }

  report(all, o.out);
  std::printf("wrote %s/separation.csv\n", o.out.c_str());
  return 0;
}
