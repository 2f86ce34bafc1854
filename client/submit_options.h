// The options of `ustir-client submit` and the JobSpec they make. Only the
// options given on the command line are set in the JobSpec; ustird fills
// every other field with the MixingSpec default. The defaults shown in
// --help are therefore claims about core::MixingSpec{}, which the client
// cannot include (it speaks the API only): tests/client checks each of them
// against it.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <deque>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "ustir/v1/jobs.pb.h"

namespace ustir::client {

// Spheres per grain of "--shape multisphere" without ":N".
inline constexpr int kMultisphereDefaultSpheres = 5;

// kJob: the options of `submit`. kStudyScene: the same scene options for
// `study submit`, without --rpm and --follow (a study gives the speeds and
// follows all of its jobs itself).
enum class SubmitMode { kJob, kStudyScene };

class SubmitOptions {
 public:
  // Adds every option of the submit command to `submit`; CLI11 writes into
  // this object while parsing, so it must outlive the parse.
  explicit SubmitOptions(CLI::App& submit, SubmitMode mode = SubmitMode::kJob);
  SubmitOptions(const SubmitOptions&) = delete;
  SubmitOptions& operator=(const SubmitOptions&) = delete;

  // The JobSpec of the parsed options, or nullopt after writing to err why
  // an option is bad (naming it).
  std::optional<v1::JobSpec> jobSpec(std::ostream& err) const;
  bool follow() const { return follow_; }

 private:
  // A length given on the command line in millimetres; the JobSpec field it
  // sets is in metres.
  struct MillimetreOption {
    CLI::Option* option = nullptr;
    double mm = 0.0;
    std::function<void(v1::JobSpec&, double)> set_m;
  };

  double rpm_ = 0, revs_ = 0, time_step_ = 0, rayleigh_ = 0, interval_ = 0, stagger_deg_ = 0;
  int particles_ = 0, samples_per_rev_ = 0, trajectory_random_ = 0, blades_ = 0, grid_nx_ = 0,
      grid_ny_ = 0;
  std::uint64_t seed_ = 0;
  std::string shape_, fill_;
  bool lid_ = false, follow_ = false;
  std::vector<int> snapshot_revs_, trajectory_particles_;
  std::vector<double> velocity_angles_;

  CLI::Option* o_revs_ = nullptr;
  CLI::Option* o_particles_ = nullptr;
  CLI::Option* o_shape_ = nullptr;
  CLI::Option* o_dt_ = nullptr;
  CLI::Option* o_rayleigh_ = nullptr;
  CLI::Option* o_seed_ = nullptr;
  CLI::Option* o_fill_ = nullptr;
  CLI::Option* o_lid_ = nullptr;
  CLI::Option* o_spr_ = nullptr;
  CLI::Option* o_blades_ = nullptr;
  CLI::Option* o_stagger_ = nullptr;
  CLI::Option* o_grid_nx_ = nullptr;
  CLI::Option* o_grid_ny_ = nullptr;
  CLI::Option* o_traj_random_ = nullptr;
  CLI::Option* o_interval_ = nullptr;
  std::deque<MillimetreOption> lengths_;  // a deque keeps each option's address
};

}  // namespace ustir::client
