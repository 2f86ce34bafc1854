// TestDoubleRun: a TEST DOUBLE for core::MixingRun, used only by the
// JobManager state-machine tests. It runs no physics: each advance() sleeps
// a little (checking the cancel flag like the real engine) and returns a
// synthetic sample S = 0.07 + 0.4 exp(-0.25 N). The daemon and the
// end-to-end tests use the real MixingRun::create / restore.
#pragma once

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/study/mixing_run.h"
#include "server/job_manager.h"
#include "server/translate.h"

namespace ustir::server::testing {

// Knobs and counters shared by every double an Engine makes.
struct DoubleScript {
  std::chrono::milliseconds per_sample{10};
  int fail_at = -1;  // advance() number that fails with kPhysics (-1: never)
  std::atomic<int> creates{0};
  std::atomic<int> restores{0};
  std::atomic<int> from_beds{0};    // runs made from a stored bed
  std::atomic<int> running{0};      // advance() calls in flight now
  std::atomic<int> max_running{0};  // most advance() calls in flight at once
  std::atomic<int> advances{0};
  std::atomic<double> restored_rayleigh_fraction{0.0};  // the spec's, at the last restore
};

class TestDoubleRun final : public core::MixingRun {
 public:
  TestDoubleRun(const core::MixingSpec& spec, DoubleScript& script)
      : script_(script),
        total_(
            static_cast<int>(std::lround(spec.revolutions * spec.analysis.samples_per_revolution)) +
            1),
        per_rev_(spec.analysis.samples_per_revolution),
        particles_(spec.particle_count) {}

  core::RunPhase phase() const override {
    if (!filled_) return core::RunPhase::kFilling;
    return static_cast<int>(samples_.size()) >= total_ ? core::RunPhase::kFinished
                                                       : core::RunPhase::kStirring;
  }

  core::Result<core::Sample> advance(core::Executor&, const std::atomic<bool>* cancel) override {
    const int now = ++script_.running;
    int seen = script_.max_running.load();
    while (now > seen && !script_.max_running.compare_exchange_weak(seen, now)) {
    }
    struct Leave {
      std::atomic<int>& n;
      ~Leave() { --n; }
    } leave{script_.running};
    const int call = script_.advances++;
    const auto until = std::chrono::steady_clock::now() + script_.per_sample;
    while (std::chrono::steady_clock::now() < until) {
      if (cancel && cancel->load()) {
        return core::Error{core::Error::Kind::kCancelled, "cancelled"};
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (call == script_.fail_at) {
      return core::physicsError("particle 3 exceeded 50 m/s at step 1200; halve time_step_s");
    }
    if (!filled_) bed_pending_ = true;
    filled_ = true;
    core::Sample s;
    s.index = static_cast<int>(samples_.size());
    s.revolution = static_cast<double>(s.index) / per_rev_;
    s.separation_index = 0.07 + 0.4 * std::exp(-0.25 * s.revolution);
    s.lacey_index = 1.0 - s.separation_index;
    s.particles_in_slab = particles_ / 6;
    samples_.push_back(s);
    return s;
  }

  core::FillProgress fillProgress() const override { return {filled_ ? particles_ : 0, 1e-6, 0.5}; }
  const std::vector<core::Sample>& samples() const override { return samples_; }
  std::vector<core::Trajectory> trajectories() const override {
    return {core::Trajectory{0, {{0.0, 0.01, -0.02, 0.04}}}};
  }
  std::vector<core::VelocityField> velocityFields() const override { return {}; }
  std::vector<core::FineStretch> fineStretches() const override { return {}; }
  std::vector<core::StepChange> stepChanges() const override { return {}; }
  std::string vtkSnapshot() const override {
    return "# vtk DataFile Version 3.0\ntest double, " + std::to_string(samples_.size()) + "\n";
  }
  core::Result<std::vector<core::analysis::ProjectedEllipse>> crossSection() const override {
    return std::vector<core::analysis::ProjectedEllipse>{};  // the service does not draw it
  }
  std::vector<std::uint8_t> checkpoint() const override {
    std::vector<std::uint8_t> out = {'T', 'D', static_cast<std::uint8_t>(filled_)};
    for (const auto& s : samples_) {
      std::uint8_t raw[sizeof(double)];
      std::memcpy(raw, &s.separation_index, sizeof raw);
      out.insert(out.end(), raw, raw + sizeof raw);
    }
    return out;
  }
  int totalSamples() const override { return total_; }
  // The "bed" of a double: two marker bytes and the particle count.
  std::vector<std::uint8_t> takeSettledBed() override {
    if (!bed_pending_) return {};
    bed_pending_ = false;
    return {'B', 'D', static_cast<std::uint8_t>(particles_ & 0xff)};
  }
  // A double made from a bed starts stirred (no fill).
  void startFromBed() { filled_ = true; }

  static core::Result<std::unique_ptr<core::MixingRun>> restoreFrom(
      const core::MixingSpec& spec, const std::vector<std::uint8_t>& bytes, DoubleScript& script) {
    if (bytes.size() < 3 || bytes[0] != 'T' || bytes[1] != 'D') {
      return core::Error{core::Error::Kind::kInternal, "not a test-double checkpoint"};
    }
    auto run = std::make_unique<TestDoubleRun>(spec, script);
    run->filled_ = bytes[2] != 0;
    const std::size_t n = (bytes.size() - 3) / sizeof(double);
    for (std::size_t i = 0; i < n; ++i) {
      core::Sample s;
      s.index = static_cast<int>(i);
      s.revolution = static_cast<double>(i) / run->per_rev_;
      std::memcpy(&s.separation_index, bytes.data() + 3 + i * sizeof(double), sizeof(double));
      run->samples_.push_back(s);
    }
    return std::unique_ptr<core::MixingRun>(std::move(run));
  }

 private:
  DoubleScript& script_;
  int total_;
  int per_rev_;
  int particles_;
  bool filled_ = false;
  bool bed_pending_ = false;
  std::vector<core::Sample> samples_;
};

// An Engine whose runs are TestDoubleRuns; validation mimics core::validate
// for the one field these tests break.
inline Engine testDoubleEngine(DoubleScript& script) {
  Engine e;
  e.create =
      [&script](const core::MixingSpec& spec) -> core::Result<std::unique_ptr<core::MixingRun>> {
    ++script.creates;
    return std::unique_ptr<core::MixingRun>(std::make_unique<TestDoubleRun>(spec, script));
  };
  e.restore = [&script](const core::MixingSpec& spec, const std::vector<std::uint8_t>& bytes) {
    ++script.restores;
    script.restored_rayleigh_fraction = spec.rayleigh_fraction;
    return TestDoubleRun::restoreFrom(spec, bytes, script);
  };
  e.validate = [](const core::MixingSpec& spec) -> core::Status {
    if (!(spec.rpm > 0))
      return core::invalidArgument("rpm must be > 0, got " + std::to_string(spec.rpm));
    return core::okStatus();
  };
  e.decode_spec = decodeSpec;
  e.create_from_bed = [&script](const core::MixingSpec& spec, const std::vector<std::uint8_t>& bed)
      -> core::Result<std::unique_ptr<core::MixingRun>> {
    if (bed.size() != 3 || bed[0] != 'B' || bed[1] != 'D') {
      return core::Error{core::Error::Kind::kInternal, "not a test-double bed"};
    }
    ++script.from_beds;
    auto run = std::make_unique<TestDoubleRun>(spec, script);
    run->startFromBed();
    return std::unique_ptr<core::MixingRun>(std::move(run));
  };
  // The doubles' bed depends on the grains and the seed only.
  e.bed_key = [](const core::MixingSpec& spec) {
    return "double;n=" + std::to_string(spec.particle_count) + ";seed=" + std::to_string(spec.seed);
  };
  return e;
}

}  // namespace ustir::server::testing
