// posewatch/base/file.h — whole-file reads and atomic writes.
//
// Every output posewatch writes goes through an atomic write: the bytes go to a temporary file in the same
// directory, which is renamed over the target only when complete, so an interrupted run never leaves a
// half-written file and never destroys the previous version.
//
//   POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically("out/scores.csv", csv_text));
//
//   // For writers that need a path of their own (libzip, cv::imwrite):
//   POSEWATCH_ASSIGN_OR_RETURN(auto file, base::AtomicFile::Create("out/model.pt"));
//   torch::save(model, file.temp_path());
//   POSEWATCH_RETURN_IF_ERROR(file.Commit());
//
// Thread-safety: functions are safe to call concurrently on different paths.
#pragma once

#include <string>
#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::base {

/// Reads a whole file. Errors: kNotFound (missing), kInvalidArgument (a directory), kDataLoss (read error).
StatusOr<std::string> ReadFileToString(const std::string& path);

/// Writes `contents` to `path` atomically (temp file + fsync + rename). Creates no directories.
/// Errors: kNotFound (parent directory missing), kInvalidArgument (the target is a directory), kInternal (I/O
/// failure); the target is untouched on failure.
Status WriteFileAtomically(const std::string& path, std::string_view contents);

/// Creates `path` and its parents if missing. Errors: kInvalidArgument when a component is a regular file.
Status CreateDirectories(const std::string& path);

/// True when `path` exists (any kind).
bool PathExists(const std::string& path);

/// A temporary file beside a target path, renamed onto the target by Commit(); removed by the destructor
/// when not committed. Movable, not copyable.
class AtomicFile {
 public:
  /// Errors: kNotFound when the target's directory does not exist, kInvalidArgument when the target is a
  /// directory.
  static StatusOr<AtomicFile> Create(const std::string& target_path);
  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();

  /// Where the caller writes. Ends with the target's extension so that extension-sniffing writers work.
  const std::string& temp_path() const { return temp_path_; }
  const std::string& target_path() const { return target_path_; }
  /// Renames the temporary file onto the target. Errors: kNotFound if nothing was written, kInternal.
  Status Commit();

 private:
  AtomicFile(std::string target, std::string temp) : target_path_(std::move(target)), temp_path_(std::move(temp)) {}
  std::string target_path_;
  std::string temp_path_;
  bool committed_ = false;
};

}  // namespace posewatch::base
