// Text helpers shared by the client's commands: times, fixed-point
// numbers and durations as the tables print them.
#pragma once

#include <google/protobuf/timestamp.pb.h>

#include <cmath>
#include <ctime>
#include <iomanip>
#include <sstream>
#include <string>

namespace ustir::client {

// Local time "YYYY-mm-dd HH:MM:SS", "-" when unset.
inline std::string timeText(const google::protobuf::Timestamp& t) {
  if (t.seconds() == 0 && t.nanos() == 0) return "-";
  const std::time_t secs = static_cast<std::time_t>(t.seconds());
  std::tm tm{};
  localtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

inline std::string fixed(double value, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << value;
  return s.str();
}

// 42s, 3m05s, 2h10m; "?" for a negative or non-finite value.
inline std::string duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  std::ostringstream out;
  if (s >= 3600)
    out << s / 3600 << "h" << std::setw(2) << std::setfill('0') << (s % 3600) / 60 << "m";
  else if (s >= 60)
    out << s / 60 << "m" << std::setw(2) << std::setfill('0') << s % 60 << "s";
  else
    out << s << "s";
  return out.str();
}

// The sample columns of the CSV exports, and one sample's row (the
// caller sets the stream's precision).
inline constexpr const char* kSampleCsvColumns =
    "index,revolution,sim_time_s,separation_index,lacey_index,particles_in_slab,"
    "particles_lost,wall_time_s,recoveries,max_overlap_fraction,pinches";

template <typename Out, typename S>
void writeSampleCsv(Out& out, const S& s) {
  out << s.index() << "," << s.revolution() << "," << s.sim_time_s() << "," << s.separation_index()
      << "," << s.lacey_index() << "," << s.particles_in_slab() << "," << s.particles_lost() << ","
      << s.wall_time_s() << "," << s.recoveries() << "," << s.max_overlap_fraction() << ","
      << s.pinches() << "\n";
}

}  // namespace ustir::client
