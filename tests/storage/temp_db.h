// A database file in a fresh temporary directory, removed afterwards.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/support/temp_dir.h"

namespace ustir::storage::testing {

// A temporary directory named ustir-storage-XXXXXX.
class TempDir : public test_support::TempDir {
 public:
  TempDir() : test_support::TempDir("ustir-storage") {}
};

}  // namespace ustir::storage::testing
