// docs/design.md, Layers: core/ may use Eigen, the
// standard library and threads only. This scans every file under core/ for
// an #include of gRPC, protobuf or SQLite, and for includes of the layers
// that sit above the core.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

TEST(Architecture, CoreIncludesNoServiceOrStorageHeaders) {
  const std::filesystem::path core = std::filesystem::path(USTIR_SOURCE_DIR) / "core";
  ASSERT_TRUE(std::filesystem::is_directory(core)) << core;
  // Prefixes of include paths the core must not use.
  const std::vector<std::string> forbidden = {"grpc",    "grpcpp/", "google/protobuf",
                                              "sqlite3", "server/", "storage/",
                                              "proto/",  "client/", "ustir/v1/"};
  // The path of an #include line, or "" when the line is not one.
  auto includedPath = [](const std::string& line) -> std::string {
    std::size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || line[i] != '#') return "";
    i = line.find_first_not_of(" \t", i + 1);
    if (i == std::string::npos || line.compare(i, 7, "include") != 0) return "";
    i = line.find_first_of("<\"", i + 7);
    if (i == std::string::npos) return "";
    const std::size_t j = line.find_first_of(">\"", i + 1);
    return line.substr(i + 1, j == std::string::npos ? std::string::npos : j - i - 1);
  };
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(core)) {
    if (!entry.is_regular_file()) continue;
    const auto ext = entry.path().extension();
    if (ext != ".h" && ext != ".cc") continue;
    ++files;
    std::ifstream in(entry.path());
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
      ++number;
      const std::string path = includedPath(line);
      for (const std::string& bad : forbidden)
        EXPECT_NE(path.rfind(bad, 0), 0u) << entry.path() << ":" << number << ": " << line;
    }
  }
  EXPECT_GT(files, 10);  // the scan saw the core, not an empty folder
}

}  // namespace
