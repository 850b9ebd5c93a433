// tests/testing/temp_dir.h — temporary folders for tests that clean up after themselves, also when a test is run
// by hand outside ctest (ctest additionally points TMPDIR at build/test-tmp and removes it after the run).
//
//   const std::string dir = posewatch::testing::FreshTempDir("round_trip");   // removed when the program ends
//   {
//     posewatch::testing::ScopedTempDir scratch("json");                      // removed at the end of the scope
//     WriteSomething(scratch.path() + "/a.json");
//   }
//
// Thread-safety: FreshTempDir may be called from several threads (unique names); a ScopedTempDir belongs to one.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

namespace posewatch::testing {

/// The per-process root of a test program's temporary folders (<tmp>/posewatch_test_<pid>), removed with
/// everything below it when the program's tests end (a gtest environment registered on first use).
inline const std::filesystem::path& TempRoot() {
  class Cleanup : public ::testing::Environment {
   public:
    explicit Cleanup(std::filesystem::path root) : root_(std::move(root)) {}
    void TearDown() override {
      std::error_code ec;
      std::filesystem::remove_all(root_, ec);
    }

   private:
    std::filesystem::path root_;
  };
  static const std::filesystem::path root = [] {
    const std::filesystem::path r =
        std::filesystem::temp_directory_path() / ("posewatch_test_" + std::to_string(::getpid()));
    ::testing::AddGlobalTestEnvironment(new Cleanup(r));
    return r;
  }();
  return root;
}

/// A fresh empty folder under TempRoot(), unique per call ("<tag>_<n>").
inline std::string FreshTempDir(const std::string& tag) {
  static std::atomic<int> counter{0};
  const std::filesystem::path p = TempRoot() / (tag + "_" + std::to_string(counter++));
  std::error_code ec;
  std::filesystem::remove_all(p, ec);
  std::filesystem::create_directories(p);
  return p.string();
}

/// A fresh empty folder under TempRoot() removed with its contents when the object is destroyed.
class ScopedTempDir {
 public:
  explicit ScopedTempDir(const std::string& tag) : path_(FreshTempDir(tag)) {}
  ~ScopedTempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;
  const std::string& path() const { return path_; }
  /// path() + "/" + name.
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace posewatch::testing
