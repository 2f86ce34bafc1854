// The one-way dependencies of the README's "Architecture" table, as include
// rules: for each folder, the include-path prefixes no file under it may
// use. A layer that includes a layer above it (or a library it must not
// link) fails here with the file and line, before it becomes a link-order
// puzzle or a circular dependency.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

struct IncludeRule {
  std::string dir;                     // relative to the source root
  std::vector<std::string> forbidden;  // include-path prefixes
  std::string why;
};

const std::vector<IncludeRule>& rules() {
  static const std::vector<IncludeRule> table = {
      {"core",
       {"grpc", "grpcpp/", "google/protobuf", "sqlite3", "server/", "storage/", "proto/", "client/",
        "ustir/v1/", "plot/"},
       "the core uses Eigen, the standard library and threads only"},
      {"storage",
       {"core/", "proto/", "ustir/v1/", "grpc", "grpcpp/", "google/protobuf", "server/", "client/"},
       "storage keeps plain records; server/translate.cc maps them"},
      {"client",
       {"core/", "storage/", "sqlite3", "server/"},
       "the client speaks the ustir.v1 API only"},
      {"plot", {"server/", "storage/", "client/", "grpc"}, "plots draw plain core data"},
      {"worker",
       {"sqlite3", "storage/job_store.h", "server/job_manager.h", "server/service"},
       "a worker holds no database and serves nothing: it reports to ustird"},
      {"core/analysis", {"core/study/"}, "analyses know nothing of the study that calls them"},
      {"core/dem",
       {"core/analysis/", "core/study/"},
       "the engine sits below the analyses and the study"},
  };
  return table;
}

// The path of an #include line, or "" when the line is not one.
std::string includedPath(const std::string& line) {
  std::size_t i = line.find_first_not_of(" \t");
  if (i == std::string::npos || line[i] != '#') return "";
  i = line.find_first_not_of(" \t", i + 1);
  if (i == std::string::npos || line.compare(i, 7, "include") != 0) return "";
  i = line.find_first_of("<\"", i + 7);
  if (i == std::string::npos) return "";
  const std::size_t j = line.find_first_of(">\"", i + 1);
  return line.substr(i + 1, j == std::string::npos ? std::string::npos : j - i - 1);
}

bool isSource(const std::filesystem::path& p) {
  const auto ext = p.extension();
  return ext == ".h" || ext == ".hpp" || ext == ".cc" || ext == ".cpp";
}

TEST(Architecture, EveryFolderKeepsItsIncludeRules) {
  const std::filesystem::path root(USTIR_SOURCE_DIR);
  for (const IncludeRule& rule : rules()) {
    SCOPED_TRACE(rule.dir + ": " + rule.why);
    const std::filesystem::path dir = root / rule.dir;
    ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
    int files = 0;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
      if (!entry.is_regular_file() || !isSource(entry.path())) continue;
      ++files;
      std::ifstream in(entry.path());
      ASSERT_TRUE(in) << entry.path();
      const std::string shown = std::filesystem::relative(entry.path(), root).string();
      std::string line;
      for (int number = 1; std::getline(in, line); ++number) {
        const std::string path = includedPath(line);
        if (path.empty()) continue;
        for (const std::string& bad : rule.forbidden)
          if (path.rfind(bad, 0) == 0)
            ADD_FAILURE() << shown << ":" << number << ": includes " << path << " (no " << bad
                          << " under " << rule.dir << "/)";
      }
    }
    // An empty or mistyped folder would pass every rule without looking.
    EXPECT_GT(files, 0) << "no sources scanned under " << dir;
  }
}

// The scanner itself: a rule that cannot see an include proves nothing.
TEST(Architecture, IncludedPathReadsBothForms) {
  EXPECT_EQ(includedPath("#include <grpcpp/grpcpp.h>"), "grpcpp/grpcpp.h");
  EXPECT_EQ(includedPath("  #  include \"core/study/tank.h\"  // why"), "core/study/tank.h");
  EXPECT_EQ(includedPath("// #include <sqlite3.h>"), "");
  EXPECT_EQ(includedPath("#define X 1"), "");
}

}  // namespace
