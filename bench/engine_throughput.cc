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
#include <sstream>
#include <string>
#include <vector>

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

[[noreturn]] void usage(const std::string& why) {
  std::cerr << "engine_throughput: " << why << "\n"
            << "usage: engine_throughput [--particles N] [--steps N] [--repeats N] [--threads N]\n"
               "                         [--rpm X] [--rayleigh-fraction X] [--models a,b,...]\n"
               "                         [--bed-dir DIR] [--tile K] [--kernels a,b,...]\n"
               "kernels: scalar, avx2 (default: the fastest this processor runs)\n";
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") usage("DEM core throughput on the reference tank");
    if (i + 1 >= argc) usage("missing value for " + a);
    const std::string v = argv[++i];
    if (a == "--particles")
      o.particles = std::stoi(v);
    else if (a == "--steps")
      o.steps = std::stol(v);
    else if (a == "--repeats")
      o.repeats = std::stoi(v);
    else if (a == "--threads")
      o.threads = std::stoi(v);
    else if (a == "--rpm")
      o.rpm = std::stod(v);
    else if (a == "--rayleigh-fraction")
      o.rayleigh_fraction = std::stod(v);
    else if (a == "--bed-dir")
      o.bed_dir = v;
    else if (a == "--tile")
      o.tile = std::stoi(v);
    else if (a == "--models") {
      o.models.clear();
      std::stringstream ss(v);
      for (std::string m; std::getline(ss, m, ',');) o.models.push_back(m);
    } else if (a == "--kernels") {
      o.kernels.clear();
      std::stringstream ss(v);
      for (std::string k; std::getline(ss, k, ',');) {
        bool found = false;
        for (ContactKernel c : {ContactKernel::kScalar, ContactKernel::kAvx2})
          if (k == contactKernelName(c)) {
            if (!contactKernelSupported(c)) usage("--kernels: " + k + " is not supported here");
            o.kernels.push_back(c);
            found = true;
          }
        if (!found) usage("--kernels: unknown kernel " + k);
      }
      if (o.kernels.empty()) usage("--kernels: none named");
    } else
      usage("unknown flag " + a);
  }
  if (o.particles < 1 || o.steps < 1 || o.repeats < 1 || o.threads < 1 || o.tile < 1)
    usage("counts must be >= 1");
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
