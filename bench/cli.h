// The command-line conventions the bench programs share (CLI11): --help
// prints every flag with its default and exits 0; a bad argument prints a
// message naming the flag and exits 2, which bench/compare_builds.sh and
// bench/particle_scaling.sh treat as a failed run. A flag given twice takes
// its last value, so a script may append a flag to arguments that already
// carry it.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace ustir::bench {

inline constexpr int kUsageExit = 2;

inline void configure(CLI::App& app) {
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

// Parses argv into the options bound to app, or exits (0 for --help, 2 for a
// bad argument).
inline void parseOrExit(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    std::exit(app.exit(e) == 0 ? 0 : kUsageExit);
  }
}

// Reports a bad argument found after parsing, the way CLI11 reports one.
[[noreturn]] inline void failFlag(const CLI::App& app, const std::string& flag,
                                  const std::string& why) {
  (void)app.exit(CLI::ValidationError(flag, why));
  std::exit(kUsageExit);
}

// "a,b,c" -> {"a", "b", "c"}; an empty item between commas is kept (and a
// check can reject it).
inline std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) out.push_back(item);
  return out;
}

inline std::string joinList(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ",") + item;
  return out;
}

// {10, 20, 30} -> "10,20,30" (shortest form, as the flags are written).
inline std::string joinNumbers(const std::vector<double>& values) {
  std::vector<std::string> items;
  for (const double v : values) {
    std::ostringstream os;
    os << v;
    items.push_back(os.str());
  }
  return joinList(items);
}

// The whole of text as a number, or nullopt ("", "1x", "x").
inline std::optional<double> parseNumber(const std::string& text) {
  char* end = nullptr;
  const double x = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0') return std::nullopt;
  return x;
}

// A CLI11 check of a comma-separated list: item_error returns why an item is
// bad, or "" when it is good. An empty list is bad.
inline CLI::Validator listCheck(std::function<std::string(const std::string&)> item_error) {
  return CLI::Validator(
      [item_error](std::string& text) -> std::string {
        const std::vector<std::string> items = splitList(text);
        if (items.empty()) return "the list is empty";
        for (const std::string& item : items)
          if (std::string why = item_error(item); !why.empty()) return why;
        return "";
      },
      "");
}

// A list of numbers; each must satisfy ok (described by what, e.g. "> 0").
inline CLI::Validator numberListCheck(std::function<bool(double)> ok, const std::string& what) {
  return listCheck([ok, what](const std::string& item) -> std::string {
    const std::optional<double> x = parseNumber(item);
    if (!x) return "not a number: '" + item + "'";
    if (!ok(*x)) return item + " is not " + what;
    return "";
  });
}

// A count (or any number) that must be >= least; CLI11 then rejects a
// fraction where the option is an integer.
inline CLI::Validator atLeast(double least) {
  return CLI::Validator(
      [least](std::string& text) -> std::string {
        const std::optional<double> x = parseNumber(text);
        if (!x) return "not a number: '" + text + "'";
        if (*x >= least) return "";
        std::ostringstream os;
        os << "must be >= " << least << ", got " << text;
        return os.str();
      },
      "");
}

// One number satisfying ok (described by what, e.g. "in (0, 1]").
inline CLI::Validator numberCheck(std::function<bool(double)> ok, const std::string& what) {
  return CLI::Validator(
      [ok, what](std::string& text) -> std::string {
        const std::optional<double> x = parseNumber(text);
        if (!x) return "not a number: '" + text + "'";
        return ok(*x) ? "" : text + " is not " + what;
      },
      "");
}

inline std::vector<double> numberList(const std::string& text) {
  std::vector<double> out;
  for (const std::string& item : splitList(text)) out.push_back(parseNumber(item).value_or(0.0));
  return out;
}

}  // namespace ustir::bench
