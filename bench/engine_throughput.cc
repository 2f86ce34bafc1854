// engine_throughput: steps/s and particle-steps/s of the DEM core on the
// reference U-tank (docs/design.md, Reference scene), per shape model, on a
// settled bed with the shaft turning. Not a test: a benchmark; how to run
// it and the current figures are in docs/performance.md.
//
//   engine_throughput [--particles 5000] [--steps 1000] [--repeats 3]
//                     [--threads 1] [--rpm 30] [--rayleigh-fraction 0.2]
//                     [--models sphere,multisphere:3,multisphere:5,ellipsoid]
//                     [--bed-dir DIR] [--tile K] [--kernels scalar,avx2]
//
// --tile K lays K copies of the settled bed end to end in a tank K times as
// long (8 blades per copy, each copy's blades where they were), for the
// scaling figure (docs/design.md, Tolerances): K = 10 is the 50,000-grain scene. Memory:
// B/grain is the state's per-body and per-sphere arrays per grain, B/pair
// the neighbour pairs, incidence and wall candidates (with their history)
// per pair (World::memory, vector capacities).
//
// --kernels runs each model once per contact kernel named (ContactKernel,
// world.h; default: the fastest this processor runs), each from the same
// bed, so that two kernels are compared in one run: they must end in the
// same state hash.
//
// Each model needs its own settled bed (an equal-volume sphere does not fit
// where a spheroid settled): it is poured and settled once and cached in
// --bed-dir (default ./bench-beds) as bed-<model>-<particles>-<seed>.bin.
// After 200 warm-up steps of stirring it times --repeats runs of --steps
// steps and prints the median (and the spread) of each.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "bench/cli.h"
#include "core/dem/world.h"
#include "core/parallel/executor.h"
#include "core/study/fill.h"
#include "core/study/mixing_spec.h"
#include "core/study/tank.h"

namespace {

using namespace ustir::core;

struct Options {
  int particles = 5000;
  long steps = 1000;
  int repeats = 3;
  int threads = 1;
  double rpm = 30;
  double rayleigh_fraction = 0.2;
  std::vector<std::string> models{"sphere", "multisphere:3", "multisphere:5", "ellipsoid"};
  std::string bed_dir = "bench-beds";
  int tile = 1;
  std::vector<ContactKernel> kernels{bestContactKernel()};
};

// Only the model loop below reports this way (a bad spec); every flag is
// checked while parsing.
[[noreturn]] void usage(const std::string& why) {
  std::cerr << "engine_throughput: " << why << "\n";
  std::exit(ustir::bench::kUsageExit);
}

std::string kernelList(const std::vector<ContactKernel>& kernels) {
  std::vector<std::string> names;
  for (const ContactKernel k : kernels) names.push_back(contactKernelName(k));
  return ustir::bench::joinList(names);
}

// The kernel named text, when this processor runs it.
std::optional<ContactKernel> kernelNamed(const std::string& text, std::string* why) {
  for (const ContactKernel c : {ContactKernel::kScalar, ContactKernel::kAvx2}) {
    if (text != contactKernelName(c)) continue;
    if (contactKernelSupported(c)) return c;
    *why = text + " is not supported here";
    return std::nullopt;
  }
  *why = "unknown kernel '" + text + "' (scalar, avx2)";
  return std::nullopt;
}

Options parse(int argc, char** argv) {
  namespace bench = ustir::bench;
  Options o;
  CLI::App app{
      "engine_throughput: steps/s and particle-steps/s of the DEM core on the reference U-tank,\n"
      "per shape model and contact kernel, on a settled bed with the shaft turning. A table on\n"
      "stdout; each run's state hash (to compare builds or kernels bit for bit) on stderr.",
      "engine_throughput"};
  bench::configure(app);
  app.add_option("--particles", o.particles, "grains in the settled bed [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--steps", o.steps, "time steps per timed run [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--repeats", o.repeats,
                 "timed runs per model, after 200 warm-up steps; the median is printed [count]")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--threads", o.threads, "worker threads [count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  app.add_option("--rpm", o.rpm, "shaft speed [rev/min], > 0")
      ->capture_default_str()
      ->check(bench::numberCheck([](double x) { return x > 0; }, "> 0"));
  app.add_option("--rayleigh-fraction", o.rayleigh_fraction,
                 "time step as a fraction of the Rayleigh time, in (0, 1]")
      ->capture_default_str()
      ->check(bench::numberCheck([](double f) { return f > 0 && f <= 1; }, "in (0, 1]"));
  std::string models = bench::joinList(o.models);
  app.add_option("--models", models,
                 "shape models, comma-separated: sphere, ellipsoid, multisphere:N (N = 2..32)")
      ->capture_default_str()
      ->check(bench::listCheck([](const std::string& m) -> std::string {
        const auto shape = parseShapeModel(m);
        return shape.ok() ? "" : shape.error().message;
      }));
  app.add_option("--bed-dir", o.bed_dir,
                 "directory caching each model's settled bed as bed-<model>-<particles>-<seed>.bin")
      ->capture_default_str();
  app.add_option("--tile", o.tile,
                 "copies of the settled bed laid end to end in a tank this many times as long "
                 "[count], >= 1")
      ->capture_default_str()
      ->check(bench::atLeast(1));
  std::string kernels = kernelList(o.kernels);
  app.add_option("--kernels", kernels,
                 "contact kernels, comma-separated: scalar, avx2; each model runs once per kernel "
                 "from the same bed (default: the fastest this processor runs)")
      ->capture_default_str()
      ->check(bench::listCheck([](const std::string& k) -> std::string {
        std::string why;
        return kernelNamed(k, &why) ? "" : why;
      }));
  bench::parseOrExit(app, argc, argv);
  o.models = bench::splitList(models);
  o.kernels.clear();
  std::string unused;
  for (const std::string& k : bench::splitList(kernels))
    o.kernels.push_back(*kernelNamed(k, &unused));
  return o;
}

std::vector<std::uint8_t> readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// K copies of the settled bed `one` (made from `spec`) end to end along z in
// a tank K times as long, each copy with its own 8 blades where they were,
// shaft and blades turning at spec.rpm.
Result<World> tiledWorld(const MixingSpec& spec, const World& one, int K) {
  const double B = spec.tank.tank_length_m;
  MixingSpec big = spec;
  big.particle_count = spec.particle_count * K;
  big.tank.tank_length_m = K * B;
  big.tank.shaft_z_max_m = K * B - spec.tank.shaft_z_min_m;
  big.tank.blade_count = 0;
  SceneDef scene = stirScene(big);
  const std::vector<WallDef> walls = buildTankWalls(
      spec.tank, shaftOmegaRadS(spec.rpm), spec.tank.tank_height_m - spec.tank.tank_radius_m);
  const TankWallIndex idx = tankWallIndex(spec.tank);
  for (int k = 0; k < K; ++k)
    for (int b = 0; b < idx.blade_count; ++b) {
      WallDef w = walls[static_cast<std::size_t>(idx.first_blade + b)];
      std::get<BladeWall>(w.shape).z_center += k * B;
      w.name += "_copy" + std::to_string(k);
      scene.walls.push_back(w);
    }
  for (int k = 0; k < K; ++k)
    for (int i = 0; i < one.size(); ++i) {
      ParticleState p;
      p.position = one.position(i) + Vec3(0, 0, k * B);
      p.orientation = one.orientation(i);
      p.velocity = one.velocity(i);
      p.angular_velocity = one.angularVelocity(i);
      p.tag = one.tag(i);
      scene.particles.push_back(p);
    }
  return World::create(scene);
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::filesystem::create_directories(o.bed_dir);
  ThreadPoolExecutor ex(o.threads);
  std::printf(
      "# reference U-tank, %d particles, %d thread(s), %g rpm, dt = %g T_R, median of %d x %ld "
      "steps\n",
      o.particles, o.threads, o.rpm, o.rayleigh_fraction, o.repeats, o.steps);
  std::printf("%-15s %8s %10s %12s %14s %10s %8s %8s %8s %8s %8s %8s %8s %8s %7s\n", "model",
              "grains", "dt_s", "steps/s", "particle-steps/s", "spread", "contacts", "wallc",
              "pairs", "wcands", "steps/rb", "lost", "B/grain", "B/pair", "kernel");
  for (const std::string& model : o.models) {
    auto shape = parseShapeModel(model);
    if (!shape.ok()) usage(shape.error().message);
    MixingSpec spec;
    spec.particle_count = o.particles;
    spec.shape = *shape;
    spec.rpm = o.rpm;
    spec.rayleigh_fraction = o.rayleigh_fraction;
    if (Status s = validate(spec); !s.ok()) usage(s.error().message);
    const std::string tag = model;
    std::string safe = tag;
    std::replace(safe.begin(), safe.end(), ':', '-');
    const auto path =
        std::filesystem::path(o.bed_dir) / ("bed-" + safe + "-" + std::to_string(o.particles) +
                                            "-" + std::to_string(spec.seed) + ".bin");
    std::vector<std::uint8_t> bed;
    if (std::filesystem::exists(path)) {
      bed = readFile(path);
    } else {
      std::fprintf(stderr, "settling a %s bed of %d grains (cached in %s)...\n", model.c_str(),
                   o.particles, path.c_str());
      const auto t0 = std::chrono::steady_clock::now();
      auto settled = settleBed(spec, ex, [](const FillProgress& p) {
        std::fprintf(stderr, "\r  %d poured, t = %.3f s, KE = %.3g J   ", p.particles_poured,
                     p.sim_time_s, p.kinetic_energy_j);
      });
      std::fprintf(stderr, "\n");
      if (!settled.ok()) {
        std::fprintf(stderr, "fill failed: %s\n", settled.error().message.c_str());
        return 1;
      }
      bed = std::move(*settled);
      std::ofstream(path, std::ios::binary)
          .write(reinterpret_cast<const char*>(bed.data()),
                 static_cast<std::streamsize>(bed.size()));
      std::fprintf(stderr, "  settled in %.0f s wall\n",
                   seconds(t0, std::chrono::steady_clock::now()));
    }
    for (const ContactKernel kernel : o.kernels) {
      setContactKernel(kernel);
      auto world = worldFromBed(spec, bed);
      if (!world.ok()) {
        std::fprintf(stderr, "%s: %s\n", model.c_str(), world.error().message.c_str());
        return 1;
      }
      const TankWallIndex idx = tankWallIndex(spec.tank);
      const double omega = shaftOmegaRadS(spec.rpm);
      world->setWallOmega(idx.shaft, omega);
      for (int b = 0; b < idx.blade_count; ++b) world->setWallOmega(idx.first_blade + b, omega);
      if (o.tile > 1) {
        auto tiled = tiledWorld(spec, *world, o.tile);
        if (!tiled.ok()) {
          std::fprintf(stderr, "%s: tiling: %s\n", model.c_str(), tiled.error().message.c_str());
          return 1;
        }
        world = std::move(tiled);
      }
      const int n = world->size();
      if (Status s = world->step(ex, 200); !s.ok()) {
        std::fprintf(stderr, "%s: %s\n", model.c_str(), s.error().message.c_str());
        return 1;
      }
      std::vector<double> rates;
      const std::uint64_t rebuilds0 = world->stats().rebuilds;
      for (int r = 0; r < o.repeats; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        if (Status s = world->step(ex, o.steps); !s.ok()) {
          std::fprintf(stderr, "%s: %s\n", model.c_str(), s.error().message.c_str());
          return 1;
        }
        rates.push_back(static_cast<double>(o.steps) /
                        seconds(t0, std::chrono::steady_clock::now()));
      }
      std::sort(rates.begin(), rates.end());
      const double median = rates[rates.size() / 2];
      const WorldStats st = world->stats();
      const double steps_per_rebuild =
          static_cast<double>(o.steps * o.repeats) /
          static_cast<double>(std::max<std::uint64_t>(1, st.rebuilds - rebuilds0));
      const World::Memory mem = world->memory();
      const double bytes_per_particle = static_cast<double>(mem.bodies_bytes) / n;
      const double bytes_per_pair = static_cast<double>(mem.pairs_bytes) /
                                    static_cast<double>(std::max<std::size_t>(1, st.pairs));
      std::printf(
          "%-15s %8d %10.3g %12.1f %14.3g %9.1f%% %8zu %8zu %8zu %8zu %8.0f %8d %8.0f %8.0f %7s\n",
          model.c_str(), n, world->timeStep(), median, median * n,
          100.0 * (rates.back() - rates.front()) / median, st.contacts, st.wall_contacts, st.pairs,
          st.wall_candidates, steps_per_rebuild, world->lostCount(), bytes_per_particle,
          bytes_per_pair, contactKernelName(kernel));
      // The state at the end, so two builds (or kernels) can be compared bit
      // for bit.
      std::fprintf(stderr, "%s (%s): state hash %016llx after %lld steps\n", model.c_str(),
                   contactKernelName(kernel), static_cast<unsigned long long>(world->stateHash()),
                   static_cast<long long>(world->stepCount()));
      if (o.threads > 1) {  // the thread pool's measure of its threads' speeds
        std::fprintf(stderr, "%s: work shares", model.c_str());
        for (const double share : ex.workShares()) std::fprintf(stderr, " %.3f", share);
        std::fprintf(stderr, "\n");
      }
      std::fflush(stdout);
    }
  }
  return 0;
}
