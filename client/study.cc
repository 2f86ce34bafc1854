// ustir-client study ...: a study's jobs submitted, followed, tabulated
// beside the paper's Table 2 and drawn (Fig. 9).
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <ostream>
#include <set>
#include <sstream>
#include <thread>

#include "client/client.h"
#include "client/format.h"

namespace ustir::client {

namespace {

constexpr auto kStudyPollInterval = std::chrono::milliseconds(1000);

std::string settingsText(const v1::StudyJob& j, const std::set<std::string>& skip = {}) {
  std::string out;
  for (const auto& s : j.settings()) {
    if (skip.contains(s.name())) continue;
    if (!out.empty()) out += ' ';
    out += s.name() + "=" + s.value();
  }
  return out;
}

std::string settingValue(const v1::StudyJob& j, const std::string& name) {
  for (const auto& s : j.settings())
    if (s.name() == name) return s.value();
  return {};
}

bool terminal(v1::JobState s) {
  return s == v1::JOB_STATE_DONE || s == v1::JOB_STATE_FAILED || s == v1::JOB_STATE_CANCELLED;
}

std::string percentDiff(double ours, double paper) {
  if (paper == 0.0) return "-";
  const double d = 100.0 * (ours - paper) / paper;
  return (d >= 0 ? "+" : "") + fixed(d, 1) + "%";
}

// "name=value name=value" of a combination's settings.
std::string combinationText(const v1::StudyCombination& c) {
  std::string out;
  for (const auto& s : c.settings()) {
    if (!out.empty()) out += ' ';
    out += s.name() + "=" + s.value();
  }
  return out;
}

// "0.2382 +- 0.0068" (the sd only from two values on).
std::string meanSdText(const v1::MeanSd& m, int n) {
  return fixed(m.mean(), 4) + (n >= 2 ? " +- " + fixed(m.sd(), 4) : std::string());
}

// A CSV field: quoted, with its quotes doubled, where it holds a comma, a
// quote or a line break.
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (const char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

bool Client::getStudy(const v1::GetStudyRequest& request, v1::Study* out, const char* what,
                      int* code) {
  grpc::ClientContext ctx;
  context(ctx);
  const grpc::Status status = stub_->GetStudy(&ctx, request, out);
  if (!status.ok()) *code = fail(status, what);
  return status.ok();
}

int Client::studySubmit(const v1::SubmitStudyRequest& request, bool follow) {
  v1::Study study;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->SubmitStudy(&ctx, request, &study);
    if (!status.ok()) return fail(status, "study submit");
  }
  if (o_.json) {
    printJson(study);
  } else {
    o_.out << "submitted study " << study.id() << ": " << study.jobs_size() << " jobs";
    if (study.jobs_size() > 0) {
      o_.out << " (" << study.jobs(0).job().id() << "-"
             << study.jobs(study.jobs_size() - 1).job().id() << ")";
    }
    o_.out << "; each scene and seed pours one bed, its other speeds start from it\n";
    for (const auto& j : study.jobs())
      o_.out << "  job " << j.job().id() << "  " << settingsText(j) << "\n";
  }
  o_.out.flush();
  return follow ? studyWatch(study.id()) : kOk;
}

int Client::studyWatch(std::int64_t id) {
  // Fits are not needed to follow; GetStudy computes them, so the poll is
  // once a second.
  std::map<std::int64_t, std::pair<int, int>> seen;  // job -> (state, samples)
  for (;;) {
    v1::GetStudyRequest request;
    request.set_id(id);
    v1::Study study;
    int code = kOk;
    if (!getStudy(request, &study, "study watch", &code)) return code;
    bool all_ended = true;
    for (const auto& j : study.jobs()) {
      const v1::Job& job = j.job();
      all_ended = all_ended && terminal(job.state());
      const std::pair<int, int> now{job.state(), job.samples_done()};
      auto it = seen.find(job.id());
      if (it != seen.end() && it->second == now) continue;
      seen[job.id()] = now;
      if (o_.json) {
        printJson(j);
        continue;
      }
      o_.out << "study " << id << " job " << job.id() << " [" << settingsText(j)
             << "]: " << stateName(job.state());
      if (job.has_last_sample()) {
        const auto& s = job.last_sample();
        o_.out << ", sample " << job.samples_done() << "/" << job.total_samples() << ", rev "
               << fixed(s.revolution(), 2) << ", S " << fixed(s.separation_index(), 4) << ", lost "
               << s.particles_lost();
      }
      if (!job.error().empty()) o_.out << " (" << job.error() << ")";
      o_.out << "\n";
    }
    o_.out.flush();
    if (all_ended) {
      if (!o_.json) {
        o_.out << "study " << id << " ended: " << study.done() << " done, " << study.failed()
               << " failed, " << study.cancelled() << " cancelled\n";
      }
      return study.failed() + study.cancelled() > 0 ? kJobFailed : kOk;
    }
    std::this_thread::sleep_for(kStudyPollInterval);
  }
}

int Client::studyCancel(std::int64_t id) {
  v1::GetStudyRequest request;
  request.set_id(id);
  v1::Study study;
  int code = kOk;
  if (!getStudy(request, &study, "study cancel", &code)) return code;
  int asked = 0;
  for (const auto& j : study.jobs()) {
    if (terminal(j.job().state())) continue;
    grpc::ClientContext ctx;
    context(ctx);
    v1::JobId job_id;
    job_id.set_id(j.job().id());
    v1::Job job;
    const grpc::Status status = stub_->CancelJob(&ctx, job_id, &job);
    // A job that ended meanwhile is not an error.
    if (!status.ok() && status.error_code() != grpc::StatusCode::FAILED_PRECONDITION)
      return fail(status, "study cancel");
    ++asked;
    if (o_.json) printJson(job);
  }
  if (!o_.json) {
    o_.out << "study " << id << ": cancel requested for " << asked << " of " << study.jobs_size()
           << " jobs (the others had ended); running ones stop within one sample\n";
  }
  return kOk;
}

int Client::studyList() {
  v1::ListStudiesRequest request;
  request.set_page_size(1000);
  bool header = false;
  for (;;) {
    v1::ListStudiesResponse response;
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->ListStudies(&ctx, request, &response);
    if (!status.ok()) return fail(status, "study list");
    for (const auto& s : response.studies()) {
      if (o_.json) {
        printJson(s);
        continue;
      }
      if (!header) {
        o_.out << std::left << std::setw(7) << "STUDY" << std::setw(6) << "JOBS" << std::setw(8)
               << "QUEUED" << std::setw(9) << "RUNNING" << std::setw(6) << "DONE" << std::setw(8)
               << "FAILED" << std::setw(21) << "CREATED"
               << "NAME\n";
        header = true;
      }
      o_.out << std::left << std::setw(7) << s.id() << std::setw(6) << s.jobs_size() << std::setw(8)
             << s.queued() << std::setw(9) << s.running() << std::setw(6) << s.done()
             << std::setw(8) << s.failed() + s.cancelled() << std::setw(21) << timeText(s.created())
             << s.name() << "\n";
    }
    if (response.next_page_token().empty()) break;
    request.set_page_token(response.next_page_token());
  }
  if (!header && !o_.json) o_.out << "no studies\n";
  return kOk;
}

int Client::studyShow(const v1::GetStudyRequest& request) {
  v1::Study study;
  int code = kOk;
  if (!getStudy(request, &study, "study show", &code)) return code;
  if (o_.json) {
    printJson(study);
    return kOk;
  }
  o_.out << "study " << study.id() << (study.name().empty() ? "" : " (" + study.name() + ")")
         << ": " << study.jobs_size() << " jobs, " << study.done() << " done, " << study.running()
         << " running, " << study.queued() << " queued, " << study.failed() << " failed, "
         << study.cancelled() << " cancelled; created " << timeText(study.created()) << "\n\n";

  o_.out << "Eq. (10) S = s0 + a exp(-b N), free fit, beside the paper's Table 2\n";
  o_.out << std::left << std::setw(6) << "JOB" << std::setw(34) << "POINT" << std::setw(10)
         << "STATE" << std::setw(7) << "REVS" << std::setw(7) << "LOST" << std::setw(8) << "s0"
         << std::setw(8) << "a" << std::setw(8) << "b" << std::setw(8) << "R^2" << std::setw(8)
         << "paper_a" << std::setw(8) << "paper_b"
         << "b vs paper\n";
  for (const auto& j : study.jobs()) {
    const v1::Job& job = j.job();
    o_.out << std::left << std::setw(6) << job.id() << std::setw(34) << settingsText(j)
           << std::setw(10) << stateName(job.state()) << std::setw(7)
           << (job.has_last_sample() ? fixed(job.last_sample().revolution(), 2) : "-")
           << std::setw(7)
           << (job.has_last_sample() ? std::to_string(job.last_sample().particles_lost()) : "-");
    if (j.has_fit()) {
      const auto& f = j.fit();
      o_.out << std::setw(8) << fixed(f.s0(), 4) << std::setw(8) << fixed(f.a(), 4) << std::setw(8)
             << fixed(f.b(), 4) << std::setw(8) << fixed(f.r_squared(), 4);
    } else {
      o_.out << std::setw(32) << "(not fitted)";
    }
    if (j.has_paper()) {
      o_.out << std::setw(8) << fixed(j.paper().a(), 4) << std::setw(8) << fixed(j.paper().b(), 4)
             << (j.has_fit() ? percentDiff(j.fit().b(), j.paper().b()) : "-");
    } else {
      o_.out << std::setw(16) << "(no paper row)"
             << "-";
    }
    o_.out << "\n";
  }

  o_.out << "\nEq. (10) with s0 held at " << fixed(study.held_s0(), 4)
         << " (a few revolutions do not see S level off; the free fit then trades s0 against a)\n";
  o_.out << std::left << std::setw(6) << "JOB" << std::setw(34) << "POINT" << std::setw(19)
         << "a +- se" << std::setw(19) << "b +- se" << std::setw(8) << "R^2" << std::setw(11)
         << "a vs paper"
         << "b vs paper\n";
  for (const auto& j : study.jobs()) {
    o_.out << std::left << std::setw(6) << j.job().id() << std::setw(34) << settingsText(j);
    if (j.has_held_fit()) {
      const auto& f = j.held_fit();
      o_.out << std::setw(19) << fixed(f.a(), 4) + " +- " + fixed(f.a_se(), 4) << std::setw(19)
             << fixed(f.b(), 4) + " +- " + fixed(f.b_se(), 4) << std::setw(8)
             << fixed(f.r_squared(), 4) << std::setw(11)
             << (j.has_paper() ? percentDiff(f.a(), j.paper().a()) : "-")
             << (j.has_paper() ? percentDiff(f.b(), j.paper().b()) : "-");
    } else {
      // A job with no sample yet has nothing to fit: say so in two words,
      // not with the fits' minimum counts.
      if (!j.job().has_last_sample())
        o_.out << "(no samples yet)";
      else
        o_.out << "(not fitted" << (j.fit_note().empty() ? "" : ": " + j.fit_note()) << ")";
    }
    o_.out << "\n";
  }

  auto pm = [](const v1::MeanSd& m) { return fixed(m.mean(), 4) + " +- " + fixed(m.sd(), 4); };
  o_.out << "\nEq. (11), pooled over the done jobs (mean +- sd):\n";
  if (study.has_s0()) {
    o_.out << "  free fits:     s0 = " << pm(study.s0()) << ", a = " << pm(study.a())
           << ", b = " << pm(study.b()) << "\n";
  } else {
    o_.out << "  free fits:     need two done jobs with a fit\n";
  }
  if (study.has_held_a()) {
    o_.out << "  s0 held:       a = " << pm(study.held_a()) << ", b = " << pm(study.held_b())
           << "\n";
  }
  o_.out << "  paper Table 2: s0 = " << pm(study.paper_s0()) << ", a = " << pm(study.paper_a())
         << ", b = " << pm(study.paper_b()) << "\n";

  // A sweep: b (s0 held) per combination of what varies besides the seed,
  // with the spread between seeds (the daemon pools them).
  const bool sweep =
      std::any_of(study.jobs().begin(), study.jobs().end(), [](const v1::StudyJob& j) {
        return std::any_of(j.settings().begin(), j.settings().end(),
                           [](const v1::StudySetting& s) { return s.name() != "rpm"; });
      });
  if (sweep) {
    o_.out << "\nPer combination (done jobs; b and a with s0 held; +- the sd between seeds):\n";
    o_.out << std::left << std::setw(40) << "SETTINGS" << std::setw(6) << "JOBS" << std::setw(7)
           << "SEEDS" << std::setw(19) << "b" << std::setw(19) << "a" << std::setw(9) << "free s0"
           << std::setw(8) << "R^2"
           << "LOST\n";
    for (const v1::StudyCombination& c : study.combinations()) {
      o_.out << std::left << std::setw(40) << combinationText(c) << std::setw(6) << c.jobs()
             << std::setw(7) << c.fitted();
      if (c.fitted() == 0) {
        o_.out << std::setw(55) << "(none done and fitted)";
      } else {
        o_.out << std::setw(19) << meanSdText(c.b(), c.fitted()) << std::setw(19)
               << meanSdText(c.a(), c.fitted()) << std::setw(9)
               << (c.has_free_s0() ? fixed(c.free_s0().mean(), 4) : "-") << std::setw(8)
               << fixed(c.r_squared(), 4);
      }
      o_.out << c.lost() << "\n";
    }
  }
  return kOk;
}

int Client::studyCompare(const v1::CompareStudiesRequest& request, const std::string& csv) {
  v1::CompareStudiesResponse table;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->CompareStudies(&ctx, request, &table);
    if (!status.ok()) return fail(status, "study compare");
  }
  if (!csv.empty()) {
    std::ostringstream file;
    file << "study_id,study_name,settings,jobs,fitted,seeds,b_by_seed,b_mean,b_sd,a_mean,a_sd,"
            "free_s0_mean,r_squared,lost,recoveries,b_change,b_change_se,paper_b,held_s0\n"
         << std::setprecision(10);
    for (const v1::StudyComparisonRow& r : table.rows()) {
      const v1::StudyCombination& c = r.combination();
      std::string seeds, bs;
      for (int k = 0; k < c.seeds_size(); ++k) {
        seeds += (k ? " " : "") + std::to_string(c.seeds(k));
        std::ostringstream b;
        b << std::setprecision(10) << c.held_b(k);
        bs += (k ? " " : "") + b.str();
      }
      file << r.study_id() << "," << csvField(r.study_name()) << "," << csvField(combinationText(c))
           << "," << c.jobs() << "," << c.fitted() << "," << seeds << "," << bs << ",";
      if (c.fitted() > 0)
        file << c.b().mean() << "," << c.b().sd() << "," << c.a().mean() << "," << c.a().sd();
      else
        file << ",,,";
      file << "," << (c.has_free_s0() ? std::to_string(c.free_s0().mean()) : "") << ","
           << (c.fitted() > 0 ? std::to_string(c.r_squared()) : "") << "," << c.lost() << ","
           << c.recoveries() << ",";
      if (r.has_b_change()) file << r.b_change();
      file << ",";
      if (r.has_b_change_se()) file << r.b_change_se();
      file << ",";
      if (c.has_paper()) file << c.paper().b();
      file << "," << table.held_s0() << "\n";
    }
    if (const int code = writeBytes(csv, file.str(), "study compare"); code != kOk) return code;
  }
  if (o_.json) {
    printJson(table);
    return kOk;
  }
  const v1::StudyComparisonRow& ref = table.rows(0);
  o_.out << "Eq. (10) with s0 held at " << fixed(table.held_s0(), 4)
         << "; b per revolution, mean +- sd over the seeds; against the reference, study "
         << ref.study_id() << " " << combinationText(ref.combination()) << "\n";
  o_.out << std::left << std::setw(7) << "STUDY" << std::setw(36) << "SETTINGS" << std::setw(7)
         << "SEEDS" << std::setw(19) << "b" << std::setw(10) << "b vs ref" << std::setw(9) << "(se)"
         << std::setw(19) << "a" << std::setw(6) << "LOST" << std::setw(7) << "RECOV"
         << "NAME\n";
  for (const v1::StudyComparisonRow& r : table.rows()) {
    const v1::StudyCombination& c = r.combination();
    o_.out << std::left << std::setw(7) << r.study_id() << std::setw(36) << combinationText(c)
           << std::setw(7) << std::to_string(c.fitted()) + "/" + std::to_string(c.jobs());
    if (c.fitted() == 0) {
      o_.out << std::setw(57) << "(none done and fitted)";
    } else {
      const bool is_ref = &r == &table.rows(0);
      std::string change = "-", se = "";
      if (is_ref) {
        change = "ref";
      } else if (r.has_b_change()) {
        change = (r.b_change() >= 0 ? "+" : "") + fixed(100.0 * r.b_change(), 1) + "%";
        if (r.has_b_change_se()) se = (r.b_change_se() >= 0 ? "+" : "") + fixed(r.b_change_se(), 1);
      }
      o_.out << std::setw(19) << meanSdText(c.b(), c.fitted()) << std::setw(10) << change
             << std::setw(9) << se << std::setw(19) << meanSdText(c.a(), c.fitted());
    }
    o_.out << std::setw(6) << c.lost() << std::setw(7) << c.recoveries() << r.study_name() << "\n";
  }
  if (ref.combination().has_paper()) {
    o_.out << "paper, Table 2 at this rpm: b = " << fixed(ref.combination().paper().b(), 4)
           << ", a = " << fixed(ref.combination().paper().a(), 4) << "\n";
  }
  o_.out << "(se: the change in standard errors of the two seed means, sqrt(sd^2/n + "
            "sd_ref^2/n_ref))\n";
  if (!csv.empty()) o_.out << "wrote " << table.rows_size() << " rows to " << csv << "\n";
  return kOk;
}

int Client::studyComparePlot(const v1::RenderComparisonPlotRequest& request,
                             const std::string& path) {
  v1::PlotImage image;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->RenderComparisonPlot(&ctx, request, &image);
    if (!status.ok()) return fail(status, "study compare");
  }
  if (const int code = writeBytes(path, image.image(), "study compare"); code != kOk) return code;
  o_.out << "wrote the comparison of " << request.ids_size() << " studies (" << image.points()
         << " seeds' b) to " << path << "\n";
  return kOk;
}

int Client::studyExportPlot(const v1::RenderStudyPlotRequest& request, const std::string& path) {
  v1::PlotImage image;
  {
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->RenderStudyPlot(&ctx, request, &image);
    if (!status.ok()) return fail(status, "study export");
  }
  if (const int code = writeBytes(path, image.image(), "study export"); code != kOk) return code;
  o_.out << "wrote the S(N) plot of study " << request.id() << " (" << image.points()
         << " points) to " << path << "\n";
  if (!image.note().empty()) o_.out << "note: " << image.note() << "\n";
  return kOk;
}

int Client::studyExportCsv(std::int64_t id, const std::string& path) {
  v1::GetStudyRequest request;
  request.set_id(id);
  v1::Study study;
  int code = kOk;
  if (!getStudy(request, &study, "study export", &code)) return code;
  std::vector<std::string> names;  // every setting of any job, in first-seen order
  for (const auto& j : study.jobs())
    for (const auto& s : j.settings())
      if (std::find(names.begin(), names.end(), s.name()) == names.end()) names.push_back(s.name());
  std::ofstream file(path);
  if (!file) {
    o_.err << "ustir-client: study export: cannot write " << path << "\n";
    return kFailed;
  }
  file << "job_id,state";
  for (const auto& n : names) file << "," << n;
  file << "," << kSampleCsvColumns << "\n" << std::setprecision(10);
  int rows = 0;
  for (const auto& j : study.jobs()) {
    v1::JobId jid;
    jid.set_id(j.job().id());
    v1::SamplesResponse samples;
    grpc::ClientContext ctx;
    context(ctx);
    const grpc::Status status = stub_->GetSamples(&ctx, jid, &samples);
    if (!status.ok()) return fail(status, "study export");
    for (const auto& s : samples.samples()) {
      file << j.job().id() << "," << stateName(j.job().state());
      for (const auto& n : names) file << "," << settingValue(j, n);
      file << ",";
      writeSampleCsv(file, s);
      ++rows;
    }
  }
  if (!file.flush()) {
    o_.err << "ustir-client: study export: error writing " << path << "\n";
    return kFailed;
  }
  o_.out << "wrote " << rows << " samples of " << study.jobs_size() << " jobs of study " << id
         << " to " << path << "\n";
  return kOk;
}

int Client::studyExportReport(const v1::RenderStudyReportRequest& request, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    o_.err << "ustir-client: study export: cannot create " << dir << ": " << ec.message() << "\n";
    return kFailed;
  }
  grpc::ClientContext ctx;
  authorize(ctx);
  auto reader = stub_->RenderStudyReport(&ctx, request);
  v1::ReportFile file;
  int files = 0;
  std::int64_t bytes = 0;
  while (reader->Read(&file)) {
    // The daemon names plain files; anything else is not written.
    const std::string& name = file.name();
    const bool plain =
        !name.empty() && name.size() <= 100 && name.front() != '.' &&
        std::all_of(name.begin(), name.end(), [](char c) {
          return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_';
        });
    if (!plain) {
      o_.err << "ustir-client: study export: skipping a file named '" << name.substr(0, 100)
             << "'\n";
      continue;
    }
    std::ofstream out(std::filesystem::path(dir) / name, std::ios::binary);
    out << file.data();
    if (!out.flush()) {
      o_.err << "ustir-client: study export: error writing " << name << " in " << dir << "\n";
      return kFailed;
    }
    ++files;
    bytes += static_cast<std::int64_t>(file.data().size());
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return fail(status, "study export");
  o_.out << "wrote the report of study " << request.id() << " (" << files << " files, " << bytes
         << " bytes) to " << dir << "/index.html\n";
  return kOk;
}

}  // namespace ustir::client
