// The options of `ustir-client study submit` and the study they make: the
// scene options of `submit`, the speeds (--rpms), the seeds (--seeds) and
// sweeps over any other scene option (--vary NAME=v1,v2,...). The study's
// points are the product of these; each point is the scene options as
// given plus that point's values, parsed exactly as `submit` parses them,
// so a bad value is refused with the option named before anything is sent.
#pragma once

#include <CLI/CLI.hpp>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "client/submit_options.h"
#include "ustir/v1/jobs.pb.h"

namespace ustir::client {

// Points per study at most (ustird refuses more too).
inline constexpr std::size_t kMaxStudyPoints = 1000;

class StudyOptions {
 public:
  explicit StudyOptions(CLI::App& study_submit);
  StudyOptions(const StudyOptions&) = delete;
  StudyOptions& operator=(const StudyOptions&) = delete;

  // The request for the parsed options, or nullopt after writing to err
  // why an option is bad (naming it, and the point).
  std::optional<v1::SubmitStudyRequest> request(std::ostream& err) const;
  bool follow() const { return follow_; }

 private:
  // The scene options given on the command line, as arguments again.
  std::vector<std::string> sceneArguments() const;

  CLI::App& app_;
  SubmitOptions scene_;
  std::vector<std::string> rpms_, seeds_, vary_;
  std::string name_;
  bool follow_ = false;
  std::vector<const CLI::Option*> own_;  // the study's options, not the scene's
};

}  // namespace ustir::client
