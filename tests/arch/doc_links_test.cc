// Citations of Markdown files resolve inside the repository. Code, tests
// and docs point readers at docs/design.md and the other pages by name; a
// page renamed, moved or never added leaves those pointers dangling, and a
// page that lives outside the repository is one a reader of the repository
// cannot open. This scans the sources, scripts, build files and docs for a
// token ending in ".md" and checks that the file exists, relative to the
// citing file's folder or to the repository root. A citation may name a
// section, as an anchor after '#' or as a capitalised name after a comma
// and a space; that section must then be a heading of the page.
// Two design notes kept outside the repository must not be cited at all.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

bool isPathChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' ||
         c == '/';
}
bool isWordChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// GitHub's anchor for a heading: lower case, spaces to hyphens, other
// punctuation dropped.
std::string slug(const std::string& heading) {
  std::string out;
  for (unsigned char c : heading) {
    if (std::isalnum(c) || c == '-' || c == '_')
      out += static_cast<char>(std::tolower(c));
    else if (c == ' ')
      out += '-';
  }
  return out;
}

struct Citation {
  std::string target;   // as written, a path relative to the citing file or the root
  std::string anchor;   // after '#', or empty
  std::string section;  // after ", " when it starts with a capital, or empty
};

// Every Markdown citation on one line. A URL ("https://...") is not one.
std::vector<Citation> citationsIn(const std::string& line) {
  std::vector<Citation> found;
  for (std::size_t pos = line.find(".md"); pos != std::string::npos;
       pos = line.find(".md", pos + 3)) {
    std::size_t end = pos + 3;
    if (end < line.size() && isWordChar(line[end])) continue;  // ".mdx", ".md5"
    std::size_t start = pos;
    while (start > 0 && isPathChar(line[start - 1])) --start;
    if (start == pos) continue;  // ".md" alone, as in an extension list
    if ((start > 0 && line[start - 1] == ':') || line.compare(start, 2, "//") == 0) continue;
    Citation c;
    c.target = line.substr(start, end - start);
    if (end < line.size() && line[end] == '#') {
      std::size_t a = end + 1;
      while (a < line.size() && (isWordChar(line[a]) || line[a] == '-')) ++a;
      c.anchor = line.substr(end + 1, a - end - 1);
      end = a;
    }
    if (line.compare(end, 2, ", ") == 0 && end + 2 < line.size() &&
        std::isupper(static_cast<unsigned char>(line[end + 2]))) {
      const std::size_t stop = line.find_first_of(".,;:()[]`\"'", end + 2);
      std::string s =
          line.substr(end + 2, stop == std::string::npos ? std::string::npos : stop - end - 2);
      while (!s.empty() && s.back() == ' ') s.pop_back();
      c.section = s;
    }
    found.push_back(c);
  }
  return found;
}

// The headings of a Markdown page, outside fenced code blocks, without
// their leading '#'s.
std::vector<std::string> headingsOf(const fs::path& page) {
  std::vector<std::string> headings;
  std::ifstream in(page);
  std::string line;
  bool fenced = false;
  while (std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) fenced = !fenced;
    if (fenced || line.empty() || line[0] != '#') continue;
    const std::size_t text = line.find_first_not_of("# ");
    if (text != std::string::npos) headings.push_back(line.substr(text));
  }
  return headings;
}

bool skippedDirectory(const fs::path& dir) {
  const std::string name = dir.filename().string();
  return name.rfind("build", 0) == 0 || name.rfind('.', 0) == 0 || name == "node_modules" ||
         name == "third-party" || name == "third_party";
}

bool scanned(const fs::path& file) {
  static const std::vector<std::string> kExtensions = {".h",  ".cc",  ".md",   ".proto",
                                                       ".sh", ".txt", ".cmake"};
  const std::string ext = file.extension().string();
  return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
}

std::vector<fs::path> scannedFiles(const fs::path& root) {
  std::vector<fs::path> files;
  fs::recursive_directory_iterator it(root), end;
  for (; it != end; ++it) {
    if (it->is_directory() && skippedDirectory(it->path())) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file() && scanned(it->path())) files.push_back(it->path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The cited page, relative to the citing file's folder or to the root; a
// path that climbs out of the repository does not count, even where the
// file exists.
std::optional<fs::path> resolve(const fs::path& root, const fs::path& citing,
                                const std::string& target) {
  std::string relative = target;
  while (!relative.empty() && relative[0] == '/') relative.erase(0, 1);
  for (const fs::path& base : {citing.parent_path(), root}) {
    const fs::path p = (base / relative).lexically_normal();
    const std::string inside = p.lexically_relative(root).string();
    if (inside.empty() || inside.rfind("..", 0) == 0) continue;
    if (fs::is_regular_file(p)) return p;
  }
  return std::nullopt;
}

// The parser on made-up lines (each built from pieces, so that the scan
// below does not take them for citations of this file).
TEST(Architecture, DocCitationParserFindsPagesAnchorsAndSections) {
  const std::string md = ".md";
  std::vector<Citation> c = citationsIn("see docs/design" + md + ", Hard cases: the pinch");
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].target, "docs/design" + md);
  EXPECT_EQ(c[0].section, "Hard cases");
  c = citationsIn("[a](../docs/design" + md + "#sampling-grid) and README" + md + ".");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].target, "../docs/design" + md);
  EXPECT_EQ(c[0].anchor, "sampling-grid");
  EXPECT_EQ(c[1].target, "README" + md);
  EXPECT_TRUE(c[1].anchor.empty() && c[1].section.empty());
  EXPECT_TRUE(
      citationsIn("https://example.org/x" + md + " and *" + md + " and a" + md + "x").empty());
  EXPECT_EQ(slug("Shaft and blades (ours)"), "shaft-and-blades-ours");
}

TEST(Architecture, CitedMarkdownFilesAndSectionsExistInTheRepository) {
  const fs::path root = fs::path(USTIR_SOURCE_DIR).lexically_normal();
  ASSERT_TRUE(fs::is_directory(root / "docs")) << root;
  // Spelled in pieces so that this file does not cite them itself.
  const std::vector<std::string> outside = {std::string("DESIGN") + ".md",
                                            std::string("STYLE") + ".md"};
  std::map<fs::path, std::vector<std::string>> headings;
  int files = 0;
  int citations = 0;
  for (const fs::path& file : scannedFiles(root)) {
    ++files;
    const std::string where = fs::relative(file, root).string();
    std::ifstream in(file);
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
      ++number;
      const std::string at = where + ":" + std::to_string(number) + ": ";
      bool cites_outside = false;
      for (const std::string& name : outside) {
        if (line.find(name) == std::string::npos) continue;
        cites_outside = true;
        ADD_FAILURE() << at << "cites " << name
                      << ", which lives outside the repository; cite a section of "
                         "docs/design.md instead";
      }
      for (const Citation& c : citationsIn(line)) {
        ++citations;
        if (cites_outside) continue;  // reported once above
        const std::optional<fs::path> page = resolve(root, file, c.target);
        if (!page) {
          ADD_FAILURE() << at << "cites " << c.target << ", which is not in the repository";
          continue;
        }
        if (c.anchor.empty() && c.section.empty()) continue;
        if (!headings.count(*page)) headings[*page] = headingsOf(*page);
        const std::vector<std::string>& hs = headings[*page];
        if (!c.anchor.empty() && std::none_of(hs.begin(), hs.end(), [&](const std::string& h) {
              return slug(h) == lower(c.anchor);
            }))
          ADD_FAILURE() << at << "cites " << c.target << "#" << c.anchor
                        << ", but that page has no such heading";
        // A section name may wrap onto the next line, so a prefix of a
        // heading counts, as does a heading followed by more words.
        const std::string s = lower(c.section);
        if (!s.empty() && std::none_of(hs.begin(), hs.end(), [&](const std::string& h) {
              const std::string l = lower(h);
              return l.rfind(s, 0) == 0 || s.rfind(l, 0) == 0;
            }))
          ADD_FAILURE() << at << "cites " << c.target << ", " << c.section
                        << ", but that page has no such heading";
      }
    }
  }
  EXPECT_GT(files, 50);      // the scan saw the repository, not an empty folder
  EXPECT_GT(citations, 10);  // and recognised citations in it
}

}  // namespace
