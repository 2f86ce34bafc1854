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

}  // namespace ustir::client
