#include "core/study/fill.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <sstream>

#include "core/common/byte_io.h"
#include "core/study/tank.h"

namespace ustir::core {

namespace {

constexpr double kG = 9.81;  // m/s^2, |gravity| of the scene
constexpr char kBedMagic[9] = "USTIRBD1";
constexpr char kFillMagic[9] = "USTIRFL1";
constexpr std::uint32_t kBedVersion = 1;
constexpr std::uint32_t kFillVersion = 1;

// Lattice of the pour (see fill.h): spacing s = factor x 2 b, jitter +-j.
struct Lattice {
  double b = 0, s = 0, j = 0;
  int nx = 1, nz = 1;
  double x0 = 0, z0 = 0;
  int perRow() const { return nx * nz; }
};

Lattice lattice(const MixingSpec& spec) {
  Lattice L;
  L.b = grainBoundRadius(spec);
  L.s = kLatticeSpacingFactor * 2.0 * L.b;
  L.j = 0.45 * (L.s - 2.0 * L.b);  // neighbours stay > 2 b + 0.1 (s - 2 b) apart
  const double R = spec.tank.tank_radius_m, B = spec.tank.tank_length_m;
  const double margin = L.b + L.j + kPourClearanceM;
  L.nx = std::max(1, static_cast<int>(std::floor((2.0 * R - 2.0 * margin) / L.s)) + 1);
  L.nz = std::max(1, static_cast<int>(std::floor((B - 2.0 * margin) / L.s)) + 1);
  L.x0 = -0.5 * (L.nx - 1) * L.s;
  L.z0 = 0.5 * B - 0.5 * (L.nz - 1) * L.s;
  return L;
}

int rowsFor(const Lattice& L, int count) {
  return (count + L.perRow() - 1) / L.perRow();
}

// Lowest y (m) of the pour column: above the parked blade tips and the shaft.
double firstColumnBase(const MixingSpec& spec) {
  const TankGeometry& t = spec.tank;
  double top = t.shaft_radius_m;
  if (t.blade_count > 0) top = std::max(top, t.blade_reach_m + 0.5 * t.blade_thickness_m);
  return top + kPourClearanceM;
}

// Top (m) of the raised flat walls while pouring: room for the whole bed
// poured at once above the blades, or above the highest bed that fits.
double fillWallTop(const MixingSpec& spec) {
  const double flat_top = spec.tank.tank_height_m - spec.tank.tank_radius_m;
  return std::max(firstColumnBase(spec), flat_top) + kPourClearanceM +
         columnHeight(spec, spec.particle_count) + 0.02;
}

std::mt19937_64 layerRng(std::uint64_t seed, int layer) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(layer), 0x66696c6cu /* "fill" */};
  return std::mt19937_64(seq);
}

double highestCentre(const World& w, int tag) {
  double y = -kInf;
  for (int i = 0; i < w.size(); ++i)
    if (!w.lost(i) && w.tag(i) == tag) y = std::max(y, w.position(i).y());
  return y;
}

// Free-fall time (s) from the top of a column to the tank bottom, plus a
// little for the first impacts: no settle is declared before it.
double fallTime(const MixingSpec& spec, double column_top_y_m) {
  const double h = column_top_y_m + spec.tank.tank_radius_m;
  return std::sqrt(2.0 * std::max(h, 0.0) / kG) + 0.05;
}

}  // namespace

SceneDef fillScene(const MixingSpec& spec) {
  SceneDef s = baseScene(spec);
  const double top = fillWallTop(spec);
  s.walls = buildTankWalls(spec.tank, 0.0, top);
  s.domain_max.y() = top + 0.05;
  return s;
}

double columnHeight(const MixingSpec& spec, int count) {
  const Lattice L = lattice(spec);
  return rowsFor(L, count) * L.s + 2.0 * L.j;
}

std::vector<ParticleState> pourColumn(const MixingSpec& spec, int count, int tag, double y_base_m,
                                      std::mt19937_64& rng) {
  const Lattice L = lattice(spec);
  const int per_row = L.perRow();
  const int rows = rowsFor(L, count);
  std::uniform_real_distribution<double> jitter(-L.j, L.j), unit(0.0, 1.0);
  std::vector<ParticleState> out;
  out.reserve(static_cast<std::size_t>(count));
  for (int row = 0; row < rows; ++row) {
    std::vector<int> sites(static_cast<std::size_t>(per_row));
    std::iota(sites.begin(), sites.end(), 0);
    const int take = std::min(per_row, count - row * per_row);
    if (take < per_row) {  // the top row at random sites, not packed to one side
      for (int k = 0; k < take; ++k) {
        std::uniform_int_distribution<int> pick(k, per_row - 1);
        std::swap(sites[static_cast<std::size_t>(k)], sites[static_cast<std::size_t>(pick(rng))]);
      }
      std::sort(sites.begin(), sites.begin() + take);
    }
    const double y = y_base_m + L.b + L.j + row * L.s;
    for (int k = 0; k < take; ++k) {
      const int site = sites[static_cast<std::size_t>(k)];
      const int ix = site % L.nx, iz = site / L.nx;
      ParticleState p;
      p.position =
          Vec3(L.x0 + ix * L.s + jitter(rng), y + jitter(rng), L.z0 + iz * L.s + jitter(rng));
      // Uniform random rotation (K. Shoemake, "Uniform random rotations",
      // Graphics Gems III, 1992).
      const double u1 = unit(rng), u2 = unit(rng), u3 = unit(rng);
      const double s1 = std::sqrt(1.0 - u1), s2 = std::sqrt(u1);
      p.orientation = Quat(s2 * std::cos(2.0 * std::numbers::pi * u3),
                           s1 * std::sin(2.0 * std::numbers::pi * u2),
                           s1 * std::cos(2.0 * std::numbers::pi * u2),
                           s2 * std::sin(2.0 * std::numbers::pi * u3))
                          .normalized();
      p.tag = tag;
      out.push_back(p);
    }
  }
  return out;
}

BedFill::BedFill(const MixingSpec& spec, World world) : spec_(spec), world_(std::move(world)) {}

Result<BedFill> BedFill::start(const MixingSpec& spec) {
  if (Status s = validate(spec); !s.ok()) return s.error();
  SceneDef scene = fillScene(spec);
  const int first = spec.fill == FillMode::kLayered ? spec.particle_count / 2 : spec.particle_count;
  std::mt19937_64 rng = layerRng(spec.seed, 0);
  const double base = firstColumnBase(spec);
  scene.particles = pourColumn(spec, first, 0, base, rng);
  Result<World> w = World::create(scene);
  if (!w.ok()) return w.error();
  BedFill f(spec, std::move(w).value());
  f.stage_ = kFirstPour;
  f.stage_start_step_ = 0;
  f.stage_min_s_ = fallTime(spec, base + columnHeight(spec, first));
  return f;
}

namespace {

// The fill state's fields after its magic and version, and the settled
// bed's: one list each, for writing and for reading.
struct FillFields {
  std::int32_t stage = 0;
  std::int64_t start_step = 0;
  double min_s = 0;  // s
  std::vector<std::uint8_t> world;
};
template <typename IO, typename F>
void fillFields(IO& io, F& f) {
  io.pod(f.stage);
  io.pod(f.start_step);
  io.pod(f.min_s);
  io.vec(f.world);
}
struct BedFields {
  std::int32_t count = 0;
  double dt = 0;  // s
  std::vector<std::uint8_t> world;
};
template <typename IO, typename B>
void bedFields(IO& io, B& b) {
  io.pod(b.count);
  io.pod(b.dt);
  io.vec(b.world);
}

}  // namespace

Result<BedFill> BedFill::load(const MixingSpec& spec, const std::vector<std::uint8_t>& bytes) {
  byte_io::ByteReader r(bytes);
  std::uint32_t version = 0;
  FillFields ff;
  if (!r.magic(kFillMagic))
    return Error{Error::Kind::kInternal, "fill state: bad magic (not a ustir fill)"};
  r.pod(version);
  if (version != kFillVersion)
    return Error{Error::Kind::kInternal,
                 "fill state: version " + std::to_string(version) + " is not supported"};
  fillFields(r, ff);
  if (!r.ok() || r.remaining() != 0 || ff.stage < kFirstPour || ff.stage > kDone)
    return Error{Error::Kind::kInternal, "fill state: truncated or inconsistent"};
  Result<World> w = World::deserialize(fillScene(spec), ff.world);
  if (!w.ok()) return w.error();
  BedFill f(spec, std::move(w).value());
  f.stage_ = static_cast<Stage>(ff.stage);
  f.stage_start_step_ = ff.start_step;
  f.stage_min_s_ = ff.min_s;
  return f;
}

std::vector<std::uint8_t> BedFill::save() const {
  std::vector<std::uint8_t> out;
  byte_io::ByteWriter w(out);
  w.magic(kFillMagic);
  w.pod(kFillVersion);
  const FillFields ff{static_cast<std::int32_t>(stage_), stage_start_step_, stage_min_s_,
                      world_->serialize()};
  fillFields(w, ff);
  return out;
}

FillProgress BedFill::progress() const {
  FillProgress p;
  p.particles_poured = world_->size();
  p.kinetic_energy_j = world_->kineticEnergy();
  p.sim_time_s = world_->time();
  return p;
}

Status BedFill::run(Executor& executor, const std::atomic<bool>* cancel,
                    const FillProgressCallback& progress) {
  World& w = *world_;
  // Checks fall on fixed steps counted from the start of each pour, so a
  // cancelled and resumed fill settles at the same step as an uninterrupted one.
  const std::int64_t check_steps =
      std::max<std::int64_t>(1, std::llround(kSettleCheckIntervalS / w.timeStep()));
  while (stage_ != kDone) {
    const std::int64_t into = w.stepCount() - stage_start_step_;
    const std::int64_t steps = check_steps - into % check_steps;
    if (Status s = w.step(executor, steps, cancel); !s.ok()) return s;
    const int active = w.size() - w.lostCount();
    const double ke = w.kineticEnergy();
    const double ke_per_grain = ke / std::max(1, active);
    const double t_pour = static_cast<double>(w.stepCount() - stage_start_step_) * w.timeStep();
    if (progress) progress(FillProgress{w.size(), ke, w.time()});
    if (t_pour >= stage_min_s_ && ke_per_grain < kSettledKineticEnergyPerGrainJ) {
      if (stage_ == kFirstPour && spec_.fill == FillMode::kLayered) {
        // Layer 1 on top of the settled layer 0 (tag 1).
        const int second = spec_.particle_count - spec_.particle_count / 2;
        const double base =
            std::max(firstColumnBase(spec_),
                     highestCentre(w, 0) + grainBoundRadius(spec_) + kPourClearanceM);
        std::mt19937_64 rng = layerRng(spec_.seed, 1);
        const std::vector<ParticleState> batch = pourColumn(spec_, second, 1, base, rng);
        if (Status s = w.addParticles(batch); !s.ok()) return s;
        stage_ = kSecondPour;
        stage_start_step_ = w.stepCount();
        stage_min_s_ = fallTime(spec_, base + columnHeight(spec_, second));
      } else {
        if (spec_.fill == FillMode::kAllAtOnce) {
          // Lower half by centre height -> layer 0, upper half -> layer 1.
          std::vector<int> order(static_cast<std::size_t>(w.size()));
          std::iota(order.begin(), order.end(), 0);
          std::stable_sort(order.begin(), order.end(),
                           [&](int a, int b) { return w.position(a).y() < w.position(b).y(); });
          const int lower = w.size() / 2;
          for (int k = 0; k < w.size(); ++k)
            w.setTag(order[static_cast<std::size_t>(k)], k < lower ? 0 : 1);
        }
        stage_ = kDone;
      }
      continue;
    }
    if (t_pour > kMaxSettleTimeS) {
      std::ostringstream os;
      os << "fill: the bed did not settle: kinetic energy " << ke_per_grain << " J per grain after "
         << t_pour << " s of simulated time (threshold " << kSettledKineticEnergyPerGrainJ
         << " J, cap " << kMaxSettleTimeS
         << " s); check the restitution and friction, or use a smaller time step";
      return physicsError(os.str());
    }
  }
  return okStatus();
}

std::vector<std::uint8_t> BedFill::bed() const {
  std::vector<std::uint8_t> out;
  byte_io::ByteWriter w(out);
  w.magic(kBedMagic);
  w.pod(kBedVersion);
  const BedFields bf{static_cast<std::int32_t>(spec_.particle_count), world_->timeStep(),
                     world_->serialize()};
  bedFields(w, bf);
  return out;
}

namespace {

void keyDouble(std::string& key, const char* name, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s=%a;", name, v);
  key += buf;
}

void keyInt(std::string& key, const char* name, long long v) {
  key += name;
  key += '=';
  key += std::to_string(v);
  key += ';';
}

void keyMaterial(std::string& key, const char* prefix, const Material& m) {
  key += prefix;
  keyDouble(key, ".rho", m.density_kg_m3);
  keyDouble(key, ".nu", m.poisson);
  keyDouble(key, ".G", m.shear_modulus_pa);
}

void keyContact(std::string& key, const char* prefix, const ContactParams& c) {
  key += prefix;
  keyDouble(key, ".e", c.restitution);
  keyDouble(key, ".mus", c.static_friction);
  keyDouble(key, ".mur", c.rolling_friction);
}

}  // namespace

// Three grains of the spec, at the pour's step in the fill scene, above
// the parked blades: one driven into the end wall, two into each other at
// a tilt, stepped until they have bounced, and the state hashed. Any change to how this
// build moves grains (contact law, integrator, walls) changes the hash,
// so a bed poured by a build with other physics is not taken for this
// one's; a change that keeps every bit (a faster kernel) keeps it.
std::uint64_t pourPhysicsFingerprint(const MixingSpec& spec) {
  SceneDef scene = fillScene(spec);
  const double a = spec.semi_axis_long_m;
  const double y = firstColumnBase(spec) + 3.0 * a;
  const double z = 0.5 * spec.tank.tank_length_m;
  const Quat tilt(Eigen::AngleAxisd(0.4, Vec3(0.3, 0.5, 0.8).normalized()));
  ParticleState end, left, right;
  end.position = Vec3(0.0, y, a + 0.0005);
  end.velocity = Vec3(0.0, 0.0, -0.5);
  left.position = Vec3(-a - 0.0005, y, z);
  left.orientation = tilt;
  left.velocity = Vec3(0.5, 0.0, 0.0);
  left.angular_velocity = Vec3(0.0, 0.0, 3.0);
  right.position = Vec3(a + 0.0005, y + 0.0005, z);
  right.velocity = Vec3(-0.5, 0.0, 0.0);
  scene.particles = {end, left, right};
  Result<World> w = World::create(scene);
  if (!w.ok()) return 0;
  SerialExecutor serial;
  // 10 ms: each gap (up to 2 (a - r) + 1 mm for equal-volume spheres)
  // closes at 0.5-1 m/s and the grains bounce.
  const auto steps = static_cast<std::int64_t>(std::ceil(0.010 / w->timeStep()));
  if (!w->step(serial, steps).ok()) return 0;
  return w->stateHash();
}

std::string bedKey(const MixingSpec& spec) {
  std::string key = "bed1;";
  const TankGeometry& t = spec.tank;
  keyDouble(key, "R", t.tank_radius_m);
  keyDouble(key, "H", t.tank_height_m);
  keyDouble(key, "B", t.tank_length_m);
  keyInt(key, "lid", t.lid ? 1 : 0);
  keyDouble(key, "shaft_r", t.shaft_radius_m);
  keyDouble(key, "shaft_z0", t.shaft_z_min_m);
  keyDouble(key, "shaft_z1", t.shaft_z_max_m);
  keyInt(key, "blades", t.blade_count);
  keyDouble(key, "reach", t.blade_reach_m);
  keyDouble(key, "arc", t.blade_arc_radius_m);
  keyDouble(key, "width", t.blade_width_m);
  keyDouble(key, "thick", t.blade_thickness_m);
  keyDouble(key, "first_z", t.blade_first_z_m);
  keyDouble(key, "pitch", t.blade_pitch_m);
  keyDouble(key, "stagger", t.blade_stagger_deg);
  keyInt(key, "n", spec.particle_count);
  keyDouble(key, "a", spec.semi_axis_long_m);
  keyDouble(key, "c", spec.semi_axis_short_m);
  key += "shape=" + toString(spec.shape) + ";";
  keyMaterial(key, "pm", spec.particle_material);
  keyMaterial(key, "wm", spec.wall_material);
  keyContact(key, "pp", spec.particle_particle);
  keyContact(key, "pw", spec.particle_wall);
  keyDouble(key, "dt", effectiveTimeStep(fillScene(spec)));
  keyInt(key, "fill", spec.fill == FillMode::kLayered ? 0 : 1);
  key += "seed=" + std::to_string(spec.seed) + ";";
  char physics[32];
  std::snprintf(physics, sizeof physics, "physics=%016llx;",
                static_cast<unsigned long long>(pourPhysicsFingerprint(spec)));
  key += physics;
  return key;
}

Result<std::vector<std::uint8_t>> settleBed(const MixingSpec& spec, Executor& executor,
                                            const FillProgressCallback& progress,
                                            const std::atomic<bool>* cancel) {
  Result<BedFill> f = BedFill::start(spec);
  if (!f.ok()) return f.error();
  if (Status s = f->run(executor, cancel, progress); !s.ok()) return s.error();
  return f->bed();
}

Result<World> worldFromBed(const MixingSpec& spec, const std::vector<std::uint8_t>& bed) {
  byte_io::ByteReader r(bed);
  std::uint32_t version = 0;
  BedFields bf;
  if (!r.magic(kBedMagic)) return invalidArgument("bed: bad magic (not a ustir settled bed)");
  r.pod(version);
  if (version != kBedVersion)
    return invalidArgument("bed: version " + std::to_string(version) + " is not supported");
  bedFields(r, bf);
  if (!r.ok() || r.remaining() != 0) return invalidArgument("bed: truncated or inconsistent");
  const std::int32_t count = bf.count;
  const double dt = bf.dt;
  if (count != spec.particle_count)
    return invalidArgument("bed holds " + std::to_string(count) +
                           " particles but the spec's particle_count is " +
                           std::to_string(spec.particle_count));
  const SceneDef scene = stirScene(spec);
  if (dt != effectiveTimeStep(scene)) {
    std::ostringstream os;
    os << "bed was settled with time step " << dt << " s but the spec gives "
       << effectiveTimeStep(scene) << " s; use the same time_step_s / rayleigh_fraction";
    return invalidArgument(os.str());
  }
  Result<World> w = World::deserialize(scene, bf.world);
  if (!w.ok()) return invalidArgument("bed: " + w.error().message);
  const TankWallIndex ix = tankWallIndex(spec.tank);
  for (int wall : ix.turning()) w->setWallOmega(wall, shaftOmegaRadS(spec.rpm));
  return w;
}

}  // namespace ustir::core
