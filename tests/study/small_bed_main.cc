// Settles the small scene's layered bed (small_scene.h) and writes it to
// the file named on the command line, so that ctest settles it once for
// all the study test processes (its fixture small_bed) instead of once in
// each. Written to a temporary name and renamed: a reader never sees half
// a bed.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>

#include "tests/study/small_scene.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s BED_FILE\n", argv[0]);
    return 2;
  }
  try {
    const std::vector<std::uint8_t> bed = ustir::core::testing::settleSmallBed();
    const std::filesystem::path out = argv[1], tmp = out.string() + ".tmp";
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      f.write(reinterpret_cast<const char*>(bed.data()), static_cast<std::streamsize>(bed.size()));
      if (!f.flush()) {
        std::fprintf(stderr, "small_bed: cannot write %s\n", tmp.c_str());
        return 1;
      }
    }
    std::filesystem::rename(tmp, out);
    std::printf("small_bed: %zu bytes to %s\n", bed.size(), out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "small_bed: %s\n", e.what());
    return 1;
  }
}
