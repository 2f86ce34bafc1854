// mixing_study: the reference study of Liu et al., Acta Phys. Sin. 64,
// 114501 (2015), section 3.3: the separation index S (eqs. 7-9) per shaft
// revolution at 10, 20 and 30 rpm, all three stirred from one settled bed,
// each fitted with S = s0 + a exp(-b N) (eq. 10) beside the paper's Table 2,
// and pooled as mean +- sd (eq. 11), with the wall time per revolution. Writes DIR/separation.csv
// (every sample), DIR/fits.csv and, when built with ustir::plot, DIR/separation.svg (Fig. 9).
//
// Full size (5000 ellipsoids, 15 revolutions) takes hours; a quick check:
//   mixing_study --particles 500 --revs 2 --shape sphere --rayleigh-fraction 0.3
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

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
  double revs = 15.0;
  std::string shape = "ellipsoid";
  double rayleigh_fraction = 0.2;
  int threads = 2;
  int samples_per_rev = 1;
  std::string fill = "layered";
  std::uint64_t seed = 1;
  std::string out = "mixing_study_out";
};

void usage() {
  std::fprintf(stderr,
               "usage: mixing_study [--particles N] [--revs R] [--shape "
               "sphere|ellipsoid|multisphere:N]\n"
               "  [--rayleigh-fraction F] [--threads T] [--samples-per-rev K] [--fill "
               "layered|all]\n  [--seed S] [--out DIR]\n");
}

bool parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    if (f == "--help" || f == "-h") return false;
    if (i + 1 >= argc) {
      std::fprintf(stderr, "%s needs a value\n", f.c_str());
      return false;
    }
    const std::string v = argv[++i];
    if (f == "--particles")
      o.particles = std::atoi(v.c_str());
    else if (f == "--revs")
      o.revs = std::atof(v.c_str());
    else if (f == "--shape")
      o.shape = v;
    else if (f == "--rayleigh-fraction")
      o.rayleigh_fraction = std::atof(v.c_str());
    else if (f == "--threads")
      o.threads = std::atoi(v.c_str());
    else if (f == "--samples-per-rev")
      o.samples_per_rev = std::atoi(v.c_str());
    else if (f == "--fill")
      o.fill = v;
    else if (f == "--seed")
      o.seed = std::strtoull(v.c_str(), nullptr, 10);
    else if (f == "--out")
      o.out = v;
    else {
      std::fprintf(stderr, "unknown flag %s\n", f.c_str());
      return false;
    }
  }
  return o.threads >= 1 && (o.fill == "layered" || o.fill == "all");
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (!parse(argc, argv, o)) {
    usage();
    return 2;
  }
  Result<ShapeModel> shape = parseShapeModel(o.shape);
  if (!shape.ok()) {
    std::fprintf(stderr, "%s\n", shape.error().message.c_str());
    return 2;
  }
  MixingSpec spec;
  spec.particle_count = o.particles;
  spec.revolutions = o.revs;
  spec.shape = *shape;
  spec.rayleigh_fraction = o.rayleigh_fraction;
  spec.seed = o.seed;
  spec.fill = o.fill == "all" ? FillMode::kAllAtOnce : FillMode::kLayered;
  spec.analysis.samples_per_revolution = o.samples_per_rev;
  if (Status s = validate(spec); !s.ok()) {
    std::fprintf(stderr, "bad spec: %s\n", s.error().message.c_str());
    return 2;
  }
  std::filesystem::create_directories(o.out);
  ThreadPoolExecutor ex(o.threads);

  std::printf("mixing_study: %d %s grains, %.3g revolutions, rayleigh_fraction %.3g, %d threads\n",
              o.particles, toString(*shape).c_str(), o.revs, o.rayleigh_fraction, o.threads);
  const auto t_fill = std::chrono::steady_clock::now();
  double last_print = -1.0;
  Result<std::vector<std::uint8_t>> bed = settleBed(spec, ex, [&](const FillProgress& p) {
    if (p.sim_time_s - last_print >= 0.1) {
      last_print = p.sim_time_s;
      std::printf("  fill: t = %.2f s, %d poured, KE/grain = %.3g J\n", p.sim_time_s,
                  p.particles_poured, p.kinetic_energy_j / p.particles_poured);
      std::fflush(stdout);
    }
  });
  if (!bed.ok()) {
    std::fprintf(stderr, "fill failed: %s\n", bed.error().message.c_str());
    return 1;
  }
  std::printf("bed settled in %.1f s wall (%s)\n", secondsSince(t_fill),
              (o.out + "/bed.bin").c_str());
  std::ofstream(o.out + "/bed.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(bed->data()), static_cast<std::streamsize>(bed->size()));

  std::ofstream csv(o.out + "/separation.csv");
  csv << "rpm,index,revolution,sim_time_s,separation_index,lacey_index,particles_in_slab,"
         "particles_lost,wall_time_s\n";
  std::vector<analysis::ExponentialFit> fits;
  std::vector<double> wall_per_rev;
  struct Series {
    double rpm;
    std::vector<double> n, s;
    std::optional<analysis::ExponentialFit> fit;
  };
  std::vector<Series> all;
  for (const PaperFit& paper : kTable2) {
    MixingSpec run_spec = spec;
    run_spec.rpm = paper.rpm;
    Result<std::unique_ptr<MixingRun>> run = createMixingRunFromBed(run_spec, *bed);
    if (!run.ok()) {
      std::fprintf(stderr, "run: %s\n", run.error().message.c_str());
      return 1;
    }
    Series series{paper.rpm, {}, {}, std::nullopt};
    std::printf("\n%g rpm:\n     N        S   Lacey  N_slab  lost  wall[s]\n", paper.rpm);
    double wall = 0.0;
    while ((*run)->phase() != RunPhase::kFinished) {
      Result<Sample> s = (*run)->advance(ex, nullptr);
      if (!s.ok()) {
        std::fprintf(stderr, "%g rpm failed: %s\n", paper.rpm, s.error().message.c_str());
        return 1;
      }
      std::printf("  %5.2f  %.4f  %.4f  %6d  %4d  %7.1f\n", s->revolution, s->separation_index,
                  s->lacey_index, s->particles_in_slab, s->particles_lost, s->wall_time_s);
      std::fflush(stdout);
      csv << paper.rpm << ',' << s->index << ',' << s->revolution << ',' << s->sim_time_s << ','
          << s->separation_index << ',' << s->lacey_index << ',' << s->particles_in_slab << ','
          << s->particles_lost << ',' << s->wall_time_s << '\n';
      series.n.push_back(s->revolution);
      series.s.push_back(s->separation_index);
      wall = s->wall_time_s;
    }
    wall_per_rev.push_back(wall / o.revs);
    Result<analysis::ExponentialFit> fit = analysis::fitExponentialDecay(series.n, series.s);
    if (fit.ok()) {
      series.fit = *fit;
      fits.push_back(*fit);
    } else {
      std::printf("  fit of eq. (10) not possible: %s\n", fit.error().message.c_str());
    }
    all.push_back(std::move(series));
  }

  std::printf("\nEq. (10) S = s0 + a exp(-b N), ours vs the paper's Table 2\n");
  std::printf(
      "  rpm |     s0      a      b     R^2 | paper s0      a      b     R^2 | wall/rev [s]\n");
  std::ofstream fcsv(o.out + "/fits.csv");
  fcsv << "rpm,s0,a,b,r_squared,paper_s0,paper_a,paper_b,paper_r_squared,wall_s_per_rev\n";
  for (std::size_t k = 0; k < all.size(); ++k) {
    const PaperFit& p = kTable2[k];
    if (all[k].fit) {
      const auto& f = *all[k].fit;
      std::printf("  %3g | %.4f %.4f %.4f %.4f |   %.4f %.4f %.4f %.4f | %.1f\n", p.rpm, f.s0, f.a,
                  f.b, f.r_squared, p.s0, p.a, p.b, p.r2, wall_per_rev[k]);
      fcsv << p.rpm << ',' << f.s0 << ',' << f.a << ',' << f.b << ',' << f.r_squared;
    } else {
      std::printf("  %3g |     (no fit)                  |   %.4f %.4f %.4f %.4f | %.1f\n", p.rpm,
                  p.s0, p.a, p.b, p.r2, wall_per_rev[k]);
      fcsv << p.rpm << ",,,,";
    }
    fcsv << ',' << p.s0 << ',' << p.a << ',' << p.b << ',' << p.r2 << ',' << wall_per_rev[k]
         << '\n';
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
  // The paper prints eq. (11) as ranges; the mean +- sd of its Table 2 is
  // s0 = 0.0737 +- 0.0021, a = 0.3907 +- 0.0058, b = 0.2335 +- 0.0029.
  std::printf(
      "Paper eq. (11): S = (0.0715 - 0.0758) + (0.3849 - 0.3965) exp(-(0.2306 - 0.2365) N)\n"
      "  (mean +- sd of its Table 2: s0 = 0.0737 +- 0.0021, a = 0.3907 +- 0.0058, "
      "b = 0.2335 +- 0.0029)\n");

#ifdef USTIR_HAVE_PLOT
  std::vector<ustir::plot::SeparationSeries> plot_series;
  for (const Series& s : all)
    plot_series.push_back({std::to_string(static_cast<int>(s.rpm)) + " rpm", s.n, s.s, s.fit});
  ustir::plot::FigureOptions fig;
  fig.title = "Separation index S(N), eq. (10)";
  Result<ustir::plot::PlotInfo> plotted =
      ustir::plot::plotSeparationCurve(o.out + "/separation.svg", plot_series, fig);
  if (!plotted.ok())
    std::fprintf(stderr, "plot: %s\n", plotted.error().message.c_str());
  else
    std::printf("wrote %s/separation.svg\n", o.out.c_str());
#endif
  std::printf("wrote %s/separation.csv, %s/fits.csv\n", o.out.c_str(), o.out.c_str());
  return 0;
}
