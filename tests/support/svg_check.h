// Structural checks of an SVG drawn by Cairo, shared by tests/plot and
// tests/server: well-formed XML (matched, properly nested tags, quoted
// attributes, one root) and the elements drawn outside <defs> (where Cairo
// keeps font glyphs), so that data marks can be counted by their colour.
#pragma once

#include <cctype>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "plot/plot.h"

namespace ustir::test_support {

struct SvgElement {
  std::string name;
  std::map<std::string, std::string> attributes;
};

// The drawn elements, or nullopt with *why set when the text is not
// well-formed.
inline std::optional<std::vector<SvgElement>> parseSvg(const std::string& s, std::string* why) {
  std::vector<SvgElement> drawn;
  std::vector<std::string> stack;
  int defs_depth = 0;
  bool root_seen = false;
  std::size_t i = 0;
  auto fail = [&](const std::string& msg) -> std::optional<std::vector<SvgElement>> {
    *why = msg + " at byte " + std::to_string(i);
    return std::nullopt;
  };
  while (i < s.size()) {
    if (s[i] != '<') {
      ++i;
      continue;
    }
    if (s.compare(i, 4, "<!--") == 0) {
      const auto end = s.find("-->", i);
      if (end == std::string::npos) return fail("unterminated comment");
      i = end + 3;
      continue;
    }
    if (s.compare(i, 2, "<?") == 0 || s.compare(i, 2, "<!") == 0) {
      const auto end = s.find('>', i);
      if (end == std::string::npos) return fail("unterminated declaration");
      i = end + 1;
      continue;
    }
    if (s.compare(i, 2, "</") == 0) {
      const auto end = s.find('>', i);
      if (end == std::string::npos) return fail("unterminated end tag");
      const std::string name = s.substr(i + 2, end - i - 2);
      if (stack.empty() || stack.back() != name) return fail("mismatched </" + name + ">");
      if (name == "defs") --defs_depth;
      stack.pop_back();
      i = end + 1;
      continue;
    }
    ++i;
    std::size_t j = i;
    while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == ':' ||
                            s[j] == '-' || s[j] == '_')) {
      ++j;
    }
    SvgElement e;
    e.name = s.substr(i, j - i);
    if (e.name.empty()) return fail("empty tag name");
    if (stack.empty() && root_seen) return fail("second root element");
    root_seen = true;
    i = j;
    bool self_closing = false;
    for (;;) {
      while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
      if (i >= s.size()) return fail("unterminated tag <" + e.name);
      if (s[i] == '>') {
        ++i;
        break;
      }
      if (s.compare(i, 2, "/>") == 0) {
        self_closing = true;
        i += 2;
        break;
      }
      const auto eq = s.find('=', i);
      if (eq == std::string::npos || eq + 1 >= s.size()) return fail("attribute without value");
      const std::string key = s.substr(i, eq - i);
      const char quote = s[eq + 1];
      if (quote != '"' && quote != '\'') return fail("unquoted attribute " + key);
      const auto close = s.find(quote, eq + 2);
      if (close == std::string::npos) return fail("unterminated attribute " + key);
      if (e.attributes.count(key) != 0) return fail("duplicate attribute " + key);
      e.attributes[key] = s.substr(eq + 2, close - eq - 2);
      i = close + 1;
    }
    if (e.name == "defs" && !self_closing) ++defs_depth;
    if (defs_depth == 0) drawn.push_back(e);
    if (!self_closing) stack.push_back(e.name);
  }
  if (!stack.empty()) return fail("unclosed <" + stack.back() + ">");
  if (!root_seen) return fail("no root element");
  return drawn;
}

// Elements whose style gives `property` ("fill" or "stroke") the colour
// `color`; Cairo writes "fill:rgb(12.2%,46.7%,70.6%)", rounded to 0.1 %, so
// channels match within 0.003.
inline int countColored(const std::vector<SvgElement>& drawn, const std::string& property,
                        const plot::Rgb& color) {
  int n = 0;
  for (const SvgElement& e : drawn) {
    const auto it = e.attributes.find("style");
    if (it == e.attributes.end()) continue;
    std::istringstream decls(it->second);
    for (std::string decl; std::getline(decls, decl, ';');) {
      const auto colon = decl.find(':');
      if (colon == std::string::npos) continue;
      std::string key = decl.substr(0, colon);
      key.erase(0, key.find_first_not_of(' '));
      const std::string value = decl.substr(colon + 1);
      if (key != property || value.rfind("rgb(", 0) != 0) continue;
      double c[3];
      std::istringstream v(value.substr(4));
      char sep;
      for (double& x : c) {
        v >> x;
        if (v.peek() == '%') {
          v >> sep;
          x /= 100.0;
        } else {
          x /= 255.0;
        }
        v >> sep;  // ',' or ')'
      }
      if (std::abs(c[0] - color.r) < 3e-3 && std::abs(c[1] - color.g) < 3e-3 &&
          std::abs(c[2] - color.b) < 3e-3) {
        ++n;
      }
    }
  }
  return n;
}

// Elements drawn with a dash pattern (a style whose stroke-dasharray is
// not "none").
inline int countDashed(const std::vector<SvgElement>& drawn) {
  int n = 0;
  for (const SvgElement& e : drawn) {
    const auto it = e.attributes.find("style");
    if (it != e.attributes.end() && it->second.find("stroke-dasharray") != std::string::npos &&
        it->second.find("stroke-dasharray:none") == std::string::npos)
      ++n;
  }
  return n;
}

}  // namespace ustir::test_support
