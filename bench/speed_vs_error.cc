// speed_vs_error: what each shortcut costs in accuracy (docs/speed-vs-error.md). Every
// fidelity setting -- shape model x time step (a fraction of the Rayleigh
// time) -- runs the same pipeline on the short reference tank
// (useShortTank: the paper's cross-section, 22 mm long, 2 blades, ~800
// grains for the paper's ~50 mm deep bed):
//   1. pour and settle a layered bed at that setting (cached in --bed-dir);
//   2. measure the settled bed: surface height above the trough bottom and
//      surface angle (core/analysis/bed_surface.h);
//   3. stir it at --rpm for --revs revolutions, sampling S (eqs. 7-9) and
//      the mean coordination number (2 x particle contacts / grains)
//      --samples-per-rev times a revolution, timing the wall clock;
//   4. a binary impact of two grains side by side at 1 m/s, restitution
//      measured against the set e = 0.6 (Table 1).
// It then prints, per setting, wall seconds per revolution and
// particle-steps/s beside its error against the reference setting
// (--reference, default ellipsoid@0.1): RMS of S(N) - S_ref(N) over the
// samples, |bed height - ref|, |surface angle - ref|, coordination number
// relative error, and |e / 0.6 - 1|; marks the settings on the Pareto front
// of (wall s/rev, S RMS error); writes DIR/speed_vs_error.csv and, with
// ustir::plot, DIR/speed_vs_error.svg and .png (error against cost).
//
// A setting that the health checks stop (blow-up, overlap beyond the limit)
// is reported as failed with the message: that is a result, not a crash.
// Each setting's measurements are cached in DIR/runs/, so a rerun only runs
// what is missing (delete DIR/runs to measure again).
//
//   speed_vs_error [--particles 800] [--rpm 30] [--revs 1] [--samples-per-rev 8]
//                  [--models sphere,multisphere:3,multisphere:5,multisphere:9,ellipsoid]
//                  [--fractions 0.1,0.2,0.3,0.4] [--reference ellipsoid@0.1]
//                  [--threads 1] [--bed-dir bench-beds] [--out speed_vs_error_out]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "bench/cli.h"
#include "core/analysis/bed_surface.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"
#include "core/study/fill.h"
#include "core/study/mixing_run.h"
#include "core/study/mixing_spec.h"
#include "core/study/run_state.h"
#include "core/study/tank.h"
#ifdef USTIR_HAVE_PLOT
#include "plot/plot.h"
#endif

namespace {

using namespace ustir::core;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Options {
  int particles = 800;
  double rpm = 30;
  double revs = 1;
  int samples_per_rev = 8;
  std::vector<std::string> models{"sphere", "multisphere:3", "multisphere:5", "multisphere:9",
                                  "ellipsoid"};
  std::vector<double> fractions{0.1, 0.2, 0.3, 0.4};
  std::string reference = "ellipsoid@0.1";
  std::uint64_t noise_seed = 2;  // 0 = no noise-floor run
  int threads = 1;
  long retime_steps = 0;  // > 0: re-time every setting on its bed, median of 3 x this many steps
  std::string bed_dir = "bench-beds";
  std::string out = "speed_vs_error_out";
};

// "ellipsoid@0.1" -> the model's name and the fraction, or nullopt.
std::optional<std::pair<std::string, double>> splitSetting(const std::string& text) {
  const auto at = text.find('@');
  if (at == std::string::npos) return std::nullopt;
  const std::optional<double> fraction = ustir::bench::parseNumber(text.substr(at + 1));
  if (!fraction) return std::nullopt;
  return std::pair{text.substr(0, at), *fraction};
}

std::string shapeError(const std::string& model) {
  const auto shape = parseShapeModel(model);
  return shape.ok() ? "" : shape.error().message;
}

bool isFraction(double f) {
  return f > 0 && f <= 1;
}

// Empty items ("a,,b", a trailing comma) are skipped.
std::vector<std::string> splitList(const std::string& v) {
  std::vector<std::string> out;
  for (std::string& item : ustir::bench::splitList(v))
    if (!item.empty()) out.push_back(std::move(item));
  return out;
}

Options parse(int argc, char** argv) {
  namespace bench = ustir::bench;
  Options o;
  CLI::App app{
      "speed_vs_error: runs the short reference tank at each shape model x time step (fraction\n"
      "of the Rayleigh time), and prints cost (wall s per revolution, particle-steps/s) beside\n"
      "the error against the reference setting; writes CSV and an SVG/PNG picture to --out.\n"
      "The reference setting is run again from a bed poured with --noise-seed: its difference\n"
      "is the noise floor (chaos and packing), below which errors mean little. Each setting's\n"
      "measurements are cached in --out/runs/ (delete it to measure again).",
      "speed_vs_error"};
  bench::configure(app);
  app.add_option("--particles", o.particles, "grains [count], >= 2")
      ->capture_default_str()
      ->check(bench::atLeast(2));
  app.add_option("--rpm", o.rpm, "shaft speed [rev/min], > 0")
      ->capture_default_str()
      ->check(bench::numberCheck([](double x) { return x > 0; }, "> 0"));
  app.add_option("--revs", o.revs, "revolutions to stir each setting [rev], > 0")
      ->capture_default_str()
      ->check(bench::numberCheck([](double x) { return x > 0; }, "> 0"));
  app.add_option("--samples-per-rev", o.samples_per_rev,
                 "separation-index and coordination samples per revolution [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  std::string models = bench::joinList(o.models);
  app.add_option("--models", models,
                 "shape models, comma-separated: sphere, ellipsoid, multisphere:N (N = 2..32)")
      ->capture_default_str()
      ->check(bench::listCheck(
          [](const std::string& m) { return m.empty() ? std::string() : shapeError(m); }));
  std::string fractions = bench::joinNumbers(o.fractions);
  app.add_option("--fractions", fractions,
                 "time steps, comma-separated, as fractions of the Rayleigh time, each in (0, 1]")
      ->capture_default_str()
      ->check(bench::listCheck([](const std::string& f) -> std::string {
        if (f.empty()) return "";
        const std::optional<double> x = bench::parseNumber(f);
        if (!x) return "not a number: '" + f + "'";
        return isFraction(*x) ? "" : f + " is not in (0, 1]";
      }));
  app.add_option("--reference", o.reference,
                 "the setting the errors are measured against, MODEL@FRACTION")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const auto setting = splitSetting(text);
            if (!setting) return "expected MODEL@FRACTION, got '" + text + "'";
            if (std::string why = shapeError(setting->first); !why.empty()) return why;
            return isFraction(setting->second) ? "" : "the fraction must be in (0, 1]";
          },
          ""));
  app.add_option("--noise-seed", o.noise_seed,
                 "pour seed of the reference's second bed, the noise floor (0 or 1: no such run)")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "worker threads [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--retime", o.retime_steps,
                 "> 0: time every setting again on its cached bed, the median of 3 runs of this "
                 "many steps [count], instead of the stirring run's wall clock; 0: do not")
      ->capture_default_str()
      ->check(bench::atLeast(0));
  app.add_option("--bed-dir", o.bed_dir, "directory caching the settled beds")
      ->capture_default_str();
  app.add_option("--out", o.out, "directory for the CSV, the picture and the run cache")
      ->capture_default_str();
  bench::parseOrExit(app, argc, argv);
  o.models = splitList(models);
  o.fractions.clear();
  for (const std::string& f : splitList(fractions))
    o.fractions.push_back(bench::parseNumber(f).value_or(0.0));
  if (o.models.empty()) bench::failFlag(app, "--models", "name at least one model");
  if (o.fractions.empty()) bench::failFlag(app, "--fractions", "give at least one fraction");
  return o;
}

// What one setting measured.
struct Measured {
  std::string model;
  double fraction = 0;
  std::uint64_t seed = 1;
  bool ok = false;
  std::string failure;  // why it stopped, when !ok
  double dt_s = 0;
  double settle_wall_s = 0;      // pour + settle (0 when the bed came from the cache)
  double height_mm = kNaN;       // settled bed surface above the trough bottom
  double angle_deg = kNaN;       // settled bed surface angle
  double wall_s_per_rev = kNaN;  // stirring
  double particle_steps_per_s = kNaN;
  double coordination = kNaN;  // mean over the stirring samples
  double restitution = kNaN;   // measured in the binary impact (set: 0.6)
  int lost = 0;
  std::vector<double> s;  // S at each sample
};

std::string key(const std::string& model, double fraction) {
  std::ostringstream os;
  os << model << '@' << fraction;
  return os.str();
}

std::string cacheName(const std::string& model, double fraction, std::uint64_t seed) {
  return key(model, fraction) + (seed == 1 ? "" : "_seed" + std::to_string(seed));
}

std::string fileSafe(std::string s) {
  std::replace(s.begin(), s.end(), ':', '-');
  std::replace(s.begin(), s.end(), '@', '_');
  return s;
}

// Cache: one "name value" per line; S as "s v0 v1 ...".
void save(const Measured& m, const std::string& path) {
  std::ofstream out(path);
  out.precision(17);
  out << "model " << m.model << "\nfraction " << m.fraction << "\nseed " << m.seed << "\nok "
      << m.ok << "\ndt_s " << m.dt_s << "\nsettle_wall_s " << m.settle_wall_s << "\nheight_mm "
      << m.height_mm << "\nangle_deg " << m.angle_deg << "\nwall_s_per_rev " << m.wall_s_per_rev
      << "\nparticle_steps_per_s " << m.particle_steps_per_s << "\ncoordination " << m.coordination
      << "\nrestitution " << m.restitution << "\nlost " << m.lost << "\ns";
  for (double v : m.s) out << ' ' << v;
  out << "\nfailure " << m.failure << '\n';
}

bool load(const std::string& path, Measured& m) {
  std::ifstream in(path);
  if (!in) return false;
  std::map<std::string, std::string> kv;
  for (std::string line; std::getline(in, line);) {
    const auto sp = line.find(' ');
    kv[line.substr(0, sp)] = sp == std::string::npos ? "" : line.substr(sp + 1);
  }
  auto num = [&](const char* k) {
    return kv.count(k) ? std::strtod(kv[k].c_str(), nullptr) : kNaN;
  };
  m.model = kv["model"];
  m.fraction = num("fraction");
  m.seed = static_cast<std::uint64_t>(num("seed"));
  m.ok = kv["ok"] == "1";
  m.dt_s = num("dt_s");
  m.settle_wall_s = num("settle_wall_s");
  m.height_mm = num("height_mm");
  m.angle_deg = num("angle_deg");
  m.wall_s_per_rev = num("wall_s_per_rev");
  m.particle_steps_per_s = num("particle_steps_per_s");
  m.coordination = num("coordination");
  m.restitution = num("restitution");
  m.lost = static_cast<int>(num("lost"));
  std::stringstream ss(kv["s"]);
  for (double v; ss >> v;) m.s.push_back(v);
  m.failure = kv["failure"];
  return !m.model.empty();
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<std::uint8_t> readBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Two grains side by side (long axes along x), approaching along y at
// 0.5 m/s each, no gravity, no walls: the measured normal restitution.
Result<double> binaryImpact(const MixingSpec& spec, Executor& ex) {
  SceneDef s;
  s.semi_axes = Vec3(spec.semi_axis_long_m, spec.semi_axis_short_m, spec.semi_axis_short_m);
  s.shape = spec.shape;
  s.particle_material = spec.particle_material;
  s.particle_particle = spec.particle_particle;
  s.gravity.setZero();
  s.rayleigh_fraction = spec.rayleigh_fraction;
  s.domain_min = Vec3::Constant(-0.5);
  s.domain_max = Vec3::Constant(0.5);
  const double half =
      spec.shape.kind == ShapeKind::kSphere ? grainBoundRadius(spec) : spec.semi_axis_short_m;
  const double v0 = 0.5;  // m/s each
  ParticleState a, b;
  a.position = Vec3(0, -(half + 0.05e-3), 0);
  b.position = Vec3(0, half + 0.05e-3, 0);
  a.velocity = Vec3(0, v0, 0);
  b.velocity = Vec3(0, -v0, 0);
  s.particles = {a, b};
  Result<World> w = World::create(s);
  if (!w.ok()) return w.error();
  bool touched = false;
  for (int n = 0; n < 200000; ++n) {
    if (Status st = w->step(ex, 1); !st.ok()) return st.error();
    const bool touching = w->stats().contacts > 0;
    if (touching) touched = true;
    if (touched && !touching) break;
  }
  if (!touched) return physicsError("binary impact: the grains never touched");
  return (w->velocity(1).y() - w->velocity(0).y()) / (2.0 * v0);
}

// The spec of one setting on the short reference tank.
MixingSpec settingSpec(const Options& o, const ShapeModel& shape, double fraction,
                       std::uint64_t seed) {
  MixingSpec spec;
  useShortTank(spec);
  spec.particle_count = o.particles;
  spec.shape = shape;
  spec.rayleigh_fraction = fraction;
  spec.rpm = o.rpm;
  spec.revolutions = o.revs;
  spec.analysis.samples_per_revolution = o.samples_per_rev;
  spec.seed = seed;
  return spec;
}

// Where the settled bed of a setting is cached.
std::filesystem::path bedPath(const Options& o, const std::string& model, double fraction,
                              std::uint64_t seed) {
  return std::filesystem::path(o.bed_dir) /
         ("short-" + fileSafe(key(model, fraction)) + "-" + std::to_string(o.particles) + "-" +
          std::to_string(seed) + ".bin");
}

Measured runSetting(const Options& o, const std::string& model, double fraction, std::uint64_t seed,
                    Executor& ex) {
  Measured m;
  m.model = model;
  m.fraction = fraction;
  m.seed = seed;
  auto fail = [&](const std::string& why) {
    m.ok = false;
    m.failure = why;
    std::replace(m.failure.begin(), m.failure.end(), '\n', ' ');
    return m;
  };
  Result<ShapeModel> shape = parseShapeModel(model);
  if (!shape.ok()) return fail(shape.error().message);
  const MixingSpec spec = settingSpec(o, *shape, fraction, seed);
  if (Status s = validate(spec); !s.ok()) return fail(s.error().message);

  // 1. The bed, settled at this setting.
  const std::filesystem::path bed_path = bedPath(o, model, fraction, seed);
  std::vector<std::uint8_t> bed;
  if (std::filesystem::exists(bed_path)) {
    bed = readBytes(bed_path);
  } else {
    const auto t0 = std::chrono::steady_clock::now();
    Result<std::vector<std::uint8_t>> settled = settleBed(spec, ex);
    if (!settled.ok()) return fail("fill: " + settled.error().message);
    m.settle_wall_s = secondsSince(t0);
    bed = std::move(settled).value();
    std::ofstream(bed_path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bed.data()), static_cast<std::streamsize>(bed.size()));
  }
  // 2. Its surface: column tops are grain centres plus the minor semi-axis
  // (the same offset for every model, so it cancels in the differences).
  {
    Result<World> w = worldFromBed(spec, bed);
    if (!w.ok()) return fail("bed: " + w.error().message);
    m.dt_s = w->timeStep();
    std::vector<Eigen::Vector3d> x;
    for (int i = 0; i < w->size(); ++i)
      if (!w->lost(i)) x.push_back(w->position(i));
    const double R = spec.tank.tank_radius_m;
    Result<analysis::BedSurface> surf =
        analysis::bedSurface(x, spec.semi_axis_short_m, -0.8 * R, 0.8 * R, 12, -R);
    if (!surf.ok()) return fail("surface: " + surf.error().message);
    m.height_mm = surf->height_m * 1e3;
    m.angle_deg = surf->angle_deg;
  }
  // 3. Stirring.
  Result<std::unique_ptr<MixingRun>> run = createMixingRunFromBed(spec, bed);
  if (!run.ok()) return fail("run: " + run.error().message);
  double z_sum = 0;
  int z_n = 0;
  double wall = 0;
  while ((*run)->phase() != RunPhase::kFinished) {
    Result<Sample> s = (*run)->advance(ex, nullptr);
    if (!s.ok())
      return fail("stirring at N = " + std::to_string(m.s.size()) +
                  " samples: " + s.error().message);
    m.s.push_back(s->separation_index);
    m.lost = s->particles_lost;
    wall = s->wall_time_s;
    const World* w = runWorld(**run);
    const int live = o.particles - s->particles_lost;
    if (w && live > 0 && s->index > 0) {
      z_sum += 2.0 * static_cast<double>(w->stats().contacts) / live;
      ++z_n;
    }
  }
  m.wall_s_per_rev = wall / o.revs;
  const double steps = o.revs * 60.0 / o.rpm / m.dt_s;
  m.particle_steps_per_s = steps * o.particles / wall;
  m.coordination = z_n > 0 ? z_sum / z_n : kNaN;
  // 4. Binary impact.
  Result<double> e = binaryImpact(spec, ex);
  if (!e.ok()) return fail("binary impact: " + e.error().message);
  m.restitution = *e;
  m.ok = true;
  return m;
}

// Steps per second stirring the cached bed of a setting: 200 steps of
// warm-up, then the median of 3 x steps.
Result<double> retime(const Options& o, const Measured& m, long steps, Executor& ex) {
  Result<ShapeModel> shape = parseShapeModel(m.model);
  if (!shape.ok()) return shape.error();
  const MixingSpec spec = settingSpec(o, *shape, m.fraction, m.seed);
  const std::filesystem::path bed_path = bedPath(o, m.model, m.fraction, m.seed);
  if (!std::filesystem::exists(bed_path))
    return invalidArgument("retime: no cached bed " + bed_path.string());
  Result<World> w = worldFromBed(spec, readBytes(bed_path));
  if (!w.ok()) return w.error();
  const TankWallIndex idx = tankWallIndex(spec.tank);
  for (int wall : idx.turning()) w->setWallOmega(wall, shaftOmegaRadS(spec.rpm));
  if (Status st = w->step(ex, 200); !st.ok()) return st.error();
  std::vector<double> rates;
  for (int r = 0; r < 3; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    if (Status st = w->step(ex, steps); !st.ok()) return st.error();
    rates.push_back(static_cast<double>(steps) / secondsSince(t0));
  }
  std::sort(rates.begin(), rates.end());
  return rates[1];
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::filesystem::create_directories(o.bed_dir);
  std::filesystem::create_directories(std::filesystem::path(o.out) / "runs");
  ThreadPoolExecutor ex(o.threads);

  // The reference first (the errors need it), then the rest in order, then
  // the reference from another bed (the noise floor).
  struct Setting {
    std::string model;
    double fraction;
    std::uint64_t seed;
  };
  std::vector<Setting> settings;
  for (const std::string& m : o.models)
    for (double f : o.fractions) settings.push_back({m, f, 1});
  std::stable_partition(settings.begin(), settings.end(),
                        [&](const Setting& s) { return key(s.model, s.fraction) == o.reference; });
  if (o.noise_seed > 1) {
    const auto reference = splitSetting(o.reference);  // checked while parsing
    settings.push_back({reference->first, reference->second, o.noise_seed});
  }
  std::printf(
      "# speed_vs_error: short reference tank, %d grains, %g rpm, %g revolution(s), %d "
      "samples/rev, %d thread(s)%s\n",
      o.particles, o.rpm, o.revs, o.samples_per_rev, o.threads,
      o.retime_steps > 0 ? ", cost re-timed on the settled beds" : "");
  std::vector<Measured> all;
  for (const Setting& st : settings) {
    const std::string name = cacheName(st.model, st.fraction, st.seed);
    const std::string cache =
        (std::filesystem::path(o.out) / "runs" / (fileSafe(name) + ".txt")).string();
    Measured m;
    if (!load(cache, m)) {
      std::fprintf(stderr, "running %s ...\n", name.c_str());
      const auto t0 = std::chrono::steady_clock::now();
      m = runSetting(o, st.model, st.fraction, st.seed, ex);
      save(m, cache);
      std::fprintf(stderr, "  %s in %.0f s%s%s\n", m.ok ? "done" : "FAILED", secondsSince(t0),
                   m.ok ? "" : ": ", m.failure.c_str());
    }
    all.push_back(m);
  }

  if (o.retime_steps > 0) {
    std::fprintf(stderr, "re-timing %zu settings, 3 x %ld steps each ...\n", all.size(),
                 o.retime_steps);
    for (Measured& m : all) {
      if (!m.ok) continue;
      Result<double> rate = retime(o, m, o.retime_steps, ex);
      if (!rate.ok()) {
        std::fprintf(stderr, "  %s: %s\n", key(m.model, m.fraction).c_str(),
                     rate.error().message.c_str());
        continue;
      }
      const double steps_per_rev = 60.0 / o.rpm / m.dt_s;
      m.wall_s_per_rev = steps_per_rev / *rate;
      m.particle_steps_per_s = *rate * o.particles;
    }
  }

  const Measured* ref = nullptr;
  for (const Measured& m : all)
    if (key(m.model, m.fraction) == o.reference && m.seed == 1 && m.ok) ref = &m;
  if (!ref) std::fprintf(stderr, "the reference %s did not run: no errors\n", o.reference.c_str());
  const double e_set = MixingSpec{}.particle_particle.restitution;

  struct Row {
    const Measured* m;
    double s_rms, dh, dangle, dz, de;
    bool front = false;
  };
  std::vector<Row> rows;
  for (const Measured& m : all) {
    Row r{&m, kNaN, kNaN, kNaN, kNaN, kNaN};
    if (m.ok) r.de = std::abs(m.restitution / e_set - 1.0);
    if (m.ok && ref) {
      const std::size_t n = std::min(m.s.size(), ref->s.size());
      double sum = 0;
      for (std::size_t k = 0; k < n; ++k) sum += (m.s[k] - ref->s[k]) * (m.s[k] - ref->s[k]);
      r.s_rms = n > 0 ? std::sqrt(sum / static_cast<double>(n)) : kNaN;
      r.dh = std::abs(m.height_mm - ref->height_mm);
      r.dangle = std::abs(m.angle_deg - ref->angle_deg);
      r.dz = std::abs(m.coordination / ref->coordination - 1.0);
    }
    rows.push_back(r);
  }
  // Pareto front of (wall s/rev, S RMS error): no other setting is at most
  // as costly and at most as wrong, and strictly better in one.
  for (Row& r : rows) {
    if (!r.m->ok || !std::isfinite(r.s_rms) || r.m->seed != 1) continue;
    r.front = true;
    for (const Row& q : rows) {
      if (&q == &r || !q.m->ok || !std::isfinite(q.s_rms) || q.m->seed != 1) continue;
      const bool no_worse = q.m->wall_s_per_rev <= r.m->wall_s_per_rev && q.s_rms <= r.s_rms;
      const bool better = q.m->wall_s_per_rev < r.m->wall_s_per_rev || q.s_rms < r.s_rms;
      if (no_worse && better) r.front = false;
    }
  }

  std::printf("\n%-15s %5s %9s %9s %12s | %8s %8s %8s %8s %8s | %s\n", "model", "dt/TR", "dt_s",
              "wall_s/rev", "part-steps/s", "S_rms", "dh_mm", "dang_deg", "dZ_rel", "de_rel",
              "front");
  std::ofstream csv(std::filesystem::path(o.out) / "speed_vs_error.csv");
  csv << "model,rayleigh_fraction,seed,dt_s,ok,wall_s_per_rev,particle_steps_per_s,settle_wall_s,"
         "bed_height_mm,surface_angle_deg,coordination,restitution,lost,s_rms_error,"
         "bed_height_error_mm,surface_angle_error_deg,coordination_rel_error,"
         "restitution_rel_error,pareto,failure\n";
  for (const Row& r : rows) {
    const Measured& m = *r.m;
    const std::string name = m.seed == 1 ? m.model : m.model + " s" + std::to_string(m.seed);
    if (m.ok) {
      std::printf(
          "%-15s %5.2f %9.3g %9.1f %12.3g | %8.4f %8.2f %8.2f %8.3f %8.3f | %s\n", name.c_str(),
          m.fraction, m.dt_s, m.wall_s_per_rev, m.particle_steps_per_s, r.s_rms, r.dh, r.dangle,
          r.dz, r.de,
          r.front ? "*" : (m.seed != 1 ? "(noise floor: the reference from another bed)" : ""));
    } else {
      std::printf("%-15s %5.2f   FAILED: %s\n", name.c_str(), m.fraction, m.failure.c_str());
    }
    std::string why = m.failure;
    std::replace(why.begin(), why.end(), ',', ';');
    csv << m.model << ',' << m.fraction << ',' << m.seed << ',' << m.dt_s << ',' << m.ok << ','
        << m.wall_s_per_rev << ',' << m.particle_steps_per_s << ',' << m.settle_wall_s << ','
        << m.height_mm << ',' << m.angle_deg << ',' << m.coordination << ',' << m.restitution << ','
        << m.lost << ',' << r.s_rms << ',' << r.dh << ',' << r.dangle << ',' << r.dz << ',' << r.de
        << ',' << r.front << ',' << why << '\n';
  }
  if (ref)
    std::printf(
        "\nreference %s: S(0) = %.4f, S(end) = %.4f, bed height %.2f mm, surface angle %.2f deg, "
        "coordination %.3f, restitution %.4f (set %.2f)\n",
        o.reference.c_str(), ref->s.front(), ref->s.back(), ref->height_mm, ref->angle_deg,
        ref->coordination, ref->restitution, e_set);
  std::printf("wrote %s/speed_vs_error.csv\n", o.out.c_str());

#ifdef USTIR_HAVE_PLOT
  std::vector<ustir::plot::CostErrorPoint> points;
  for (const Row& r : rows) {
    if (!r.m->ok || !std::isfinite(r.s_rms) || r.m->seed != 1) continue;
    const auto group = std::find(o.models.begin(), o.models.end(), r.m->model) - o.models.begin();
    std::ostringstream label;
    label << r.m->model << " " << r.m->fraction;
    points.push_back({label.str(), r.m->wall_s_per_rev, r.s_rms, r.front, static_cast<int>(group)});
  }
  ustir::plot::FigureOptions fig;
  fig.title = "Error of S(N) against cost, " + std::to_string(o.particles) + " grains, " +
              std::to_string(static_cast<int>(o.rpm)) + " rpm (reference " + o.reference + ")";
  fig.width_px = 900;
  fig.height_px = 600;
  for (const char* ext : {".svg", ".png"}) {
    const std::string path = o.out + "/speed_vs_error" + ext;
    auto plotted = ustir::plot::plotCostError(path, points, "wall seconds per revolution",
                                              "RMS error of S(N) against the reference", fig);
    if (!plotted.ok())
      std::fprintf(stderr, "plot: %s\n", plotted.error().message.c_str());
    else
      std::printf("wrote %s\n", path.c_str());
  }
#endif
  return 0;
}
