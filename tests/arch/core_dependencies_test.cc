// STYLE.md "Layout shows the architecture": core/ may use Eigen, the
// standard library and threads only. This scans every file under core/ for
// an #include of gRPC, protobuf or SQLite, and for includes of the layers
// that sit above the core.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

namespace {

TEST(Architecture, CoreIncludesNoServiceOrStorageHeaders) {
  const std::filesystem::path core = std::filesystem::path(USTIR_SOURCE_DIR) / "core";
  ASSERT_TRUE(std::filesystem::is_directory(core)) << core;
  const std::regex forbidden(
      R"(^\s*#\s*include\s*[<"](grpc|grpcpp|google/protobuf|sqlite3|server/|storage/|proto/|client/|ustir/v1/))");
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
      EXPECT_FALSE(std::regex_search(line, forbidden))
          << entry.path() << ":" << number << ": " << line;
    }
  }
  EXPECT_GT(files, 10);  // the scan saw the core, not an empty folder
}

}  // namespace
