// tests/learn/scoped_dir.h — a per-test temporary folder, removed when the test ends.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <unistd.h>

namespace posewatch::learn::testing {

class ScopedDir {
 public:
  /// TMPDIR/posewatch_<prefix>_<test name>_<pid>, emptied first.
  explicit ScopedDir(const std::string& prefix) {
    const ::testing::TestInfo* t = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("posewatch_" + prefix + "_" + std::string(t->name()) + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScopedDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScopedDir(const ScopedDir&) = delete;
  ScopedDir& operator=(const ScopedDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

}  // namespace posewatch::learn::testing
