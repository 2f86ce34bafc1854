#include "client/study_options.h"

#include <algorithm>
#include <ostream>
#include <utility>

namespace ustir::client {

namespace {

// One quantity that varies across the study: an option name without its
// dashes and the values it takes, in the order given.
struct Dimension {
  std::string name;
  std::vector<std::string> values;
};

std::vector<std::string> splitCommas(const std::string& text) {
  std::vector<std::string> out;
  std::string::size_type start = 0;
  for (;;) {
    const auto comma = text.find(',', start);
    out.push_back(
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return out;
    start = comma + 1;
  }
}

std::string pointText(const std::vector<Dimension>& dims, const std::vector<std::size_t>& at) {
  std::string out;
  for (std::size_t d = 0; d < dims.size(); ++d) {
    if (!out.empty()) out += ' ';
    out += dims[d].name + "=" + dims[d].values[at[d]];
  }
  return out;
}

}  // namespace

StudyOptions::StudyOptions(CLI::App& study_submit)
    : app_(study_submit), scene_(study_submit, SubmitMode::kStudyScene) {
  own_.push_back(study_submit
                     .add_option("--rpms", rpms_,
                                 "shaft speeds [rev/min], comma-separated: one job per speed "
                                 "(the paper: 10,20,30)")
                     ->delimiter(',')
                     ->required());
  own_.push_back(study_submit
                     .add_option("--seeds", seeds_,
                                 "random seeds, comma-separated: one bed per seed (default: "
                                 "--seed's)")
                     ->delimiter(','));
  own_.push_back(study_submit.add_option(
      "--vary", vary_,
      "NAME=v1,v2,...: also run the study at each of these values of the scene option --NAME "
      "(e.g. shaft-radius-mm=5,8,10); repeat for more: the study is the product of them all"));
  own_.push_back(study_submit.add_option("--name", name_, "a name for the study (free text)"));
  own_.push_back(study_submit.add_flag("--follow", follow_, "then watch the study until it ends"));
}

std::vector<std::string> StudyOptions::sceneArguments() const {
  std::vector<std::string> args;
  for (const CLI::Option* o : app_.get_options()) {
    if (o->count() == 0 || o->get_lnames().empty() ||
        std::find(own_.begin(), own_.end(), o) != own_.end() || o->get_lnames().front() == "help")
      continue;
    const std::string name = "--" + o->get_lnames().front();
    if (o->get_expected_min() == 0) {  // a flag
      args.push_back(name);
      continue;
    }
    args.push_back(name);
    for (const std::string& value : o->results()) args.push_back(value);
  }
  return args;
}

std::optional<v1::SubmitStudyRequest> StudyOptions::request(std::ostream& err) const {
  std::vector<Dimension> dims;
  for (const std::string& v : vary_) {
    const auto eq = v.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == v.size()) {
      err << "ustir-client: --vary: expected NAME=v1,v2,... (a scene option without its dashes), "
             "got '"
          << v << "'\n";
      return std::nullopt;
    }
    Dimension d{v.substr(0, eq), splitCommas(v.substr(eq + 1))};
    if (d.name == "rpm" || d.name == "seed") {
      err << "ustir-client: --vary " << d.name << ": give them with --" << d.name << "s\n";
      return std::nullopt;
    }
    const CLI::Option* o = app_.get_option_no_throw("--" + d.name);
    if (o == nullptr || std::find(own_.begin(), own_.end(), o) != own_.end() || d.name == "help") {
      err << "ustir-client: --vary " << d.name << ": not an option of `ustir-client submit` (see "
          << "study submit --help)\n";
      return std::nullopt;
    }
    if (o->get_expected_min() == 0) {
      err << "ustir-client: --vary " << d.name << ": a flag has no values to vary\n";
      return std::nullopt;
    }
    if (o->count() != 0) {
      err << "ustir-client: --vary " << d.name << ": also given as --" << d.name
          << "; give one or the other\n";
      return std::nullopt;
    }
    if (std::any_of(dims.begin(), dims.end(),
                    [&](const Dimension& x) { return x.name == d.name; })) {
      err << "ustir-client: --vary " << d.name << ": given twice; list all values in one\n";
      return std::nullopt;
    }
    if (std::any_of(d.values.begin(), d.values.end(),
                    [](const std::string& x) { return x.empty(); })) {
      err << "ustir-client: --vary " << d.name << ": an empty value in '" << v << "'\n";
      return std::nullopt;
    }
    dims.push_back(std::move(d));
  }
  if (!seeds_.empty()) {
    if (app_.get_option("--seed")->count() != 0) {
      err << "ustir-client: --seeds and --seed: give one or the other\n";
      return std::nullopt;
    }
    dims.push_back({"seed", seeds_});
  }
  dims.push_back({"rpm", rpms_});  // last: the speeds of one bed are neighbours in the queue

  std::size_t total = 1;
  for (const Dimension& d : dims) {
    if (d.values.empty()) {
      err << "ustir-client: --" << d.name << ": no values\n";
      return std::nullopt;
    }
    total *= d.values.size();
    if (total > kMaxStudyPoints) {
      err << "ustir-client: the study would have more than " << kMaxStudyPoints
          << " jobs; vary fewer values at once\n";
      return std::nullopt;
    }
  }

  const std::vector<std::string> base = sceneArguments();
  v1::SubmitStudyRequest request;
  request.set_name(name_);
  std::vector<std::size_t> at(dims.size(), 0);
  for (std::size_t point = 0; point < total; ++point) {
    std::vector<std::string> args = base;
    for (std::size_t d = 0; d < dims.size(); ++d) {
      args.push_back("--" + dims[d].name);
      args.push_back(dims[d].values[at[d]]);
    }
    CLI::App parser;
    const SubmitOptions options(parser);
    std::reverse(args.begin(), args.end());  // CLI11 takes a vector last argument first
    try {
      parser.parse(args);
    } catch (const CLI::ParseError& e) {
      err << "ustir-client: study point " << pointText(dims, at) << ": " << e.what() << "\n";
      return std::nullopt;
    }
    const auto spec = options.jobSpec(err);
    if (!spec) {
      err << "ustir-client: (at study point " << pointText(dims, at) << ")\n";
      return std::nullopt;
    }
    v1::StudyPoint* p = request.add_points();
    *p->mutable_spec() = *spec;
    for (std::size_t d = 0; d < dims.size(); ++d) {
      v1::StudySetting* s = p->add_settings();
      s->set_name(dims[d].name);
      s->set_value(dims[d].values[at[d]]);
    }
    // Next point: the last dimension turns fastest.
    for (std::size_t d = dims.size(); d-- > 0;) {
      if (++at[d] < dims[d].values.size()) break;
      at[d] = 0;
    }
  }
  return request;
}

}  // namespace ustir::client
