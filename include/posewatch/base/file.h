// posewatch/base/file.h — whole-file reads and the one way outputs are written.
//
// Every output posewatch writes goes through an atomic write: the bytes go to a temporary file in the same
// directory, which is renamed over the target only when every write, the flush and the close succeeded, so an
// interrupted or failed run never leaves a half-written file and never destroys the previous version.
//
//   POSEWATCH_RETURN_IF_ERROR(base::CheckOutputFile("out/scores.csv"));   // before the work: fail in milliseconds
//   ...
//   POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically("out/scores.csv", csv_text));
//
//   // For writers that need a path of their own (libzip, cv::imwrite):
//   POSEWATCH_ASSIGN_OR_RETURN(auto file, base::AtomicFile::Create("out/model.pt"));
//   torch::save(model, file.temp_path());
//   POSEWATCH_RETURN_IF_ERROR(file.Commit());
//
// Contract of the output path: it may be missing or an existing regular file (which is replaced). Anything else
// is refused before a byte is written and left as it is: a directory, a symbolic link (posewatch never writes
// through a link: the rename would replace the link, not what it points to — give the link's target instead), a
// character or block device (/dev/null), a FIFO, a socket. Errors name the path and map the system's reason to a
// code: kNotFound (the folder does not exist), kInvalidArgument (the target is not a regular file),
// kFailedPrecondition (permission denied, read-only file system), kResourceExhausted (disk full, quota, file-size
// limit), kDataLoss (an I/O error of the device); never kInternal for a destination the user chose.
//
// Thread-safety: functions are safe to call concurrently on different paths.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::base {

/// Reads a whole file. Errors: kNotFound (missing), kInvalidArgument (a directory), kDataLoss (read error).
StatusOr<std::string> ReadFileToString(const std::string& path);

/// Reads a whole file of at most `max_bytes` bytes: a bigger one (or an endless one, a FIFO or a device) is
/// refused after reading max_bytes + 1 bytes, never read whole. Errors: as above, and kOutOfRange "<path>: more
/// than <max_bytes> bytes".
StatusOr<std::string> ReadFileToString(const std::string& path, size_t max_bytes);

/// The Status for a failed system call on an output path: "<path>: <action>: <strerror>" with the code of the
/// contract above (ENOSPC, EDQUOT, EFBIG -> kResourceExhausted; EACCES, EPERM, EROFS -> kFailedPrecondition;
/// ENOENT, ENOTDIR -> kNotFound; EISDIR -> kInvalidArgument; EIO -> kDataLoss; others kFailedPrecondition).
Status ErrnoStatus(int errno_value, std::string_view path, std::string_view action);

/// Whether `path` can be written as an output (the contract above), without creating anything: the folder exists
/// and is writable, the target is missing or a regular file. Commands call it before their work starts.
Status CheckOutputFile(const std::string& path);

/// Whether `path` can be used as an output folder: an existing directory that is writable, or a missing one whose
/// nearest existing ancestor is a writable directory. Creates nothing. Errors: kInvalidArgument when it or an
/// ancestor is not a directory, kFailedPrecondition when the place it would be made in is not writable.
Status CheckOutputDirectory(const std::string& path);

/// Writes `contents` to `path` atomically (temp file, every write checked, fsync, close, rename). Creates no
/// directories. Errors: as the contract above; the target is untouched and no temporary file is left on failure.
Status WriteFileAtomically(const std::string& path, std::string_view contents);

/// Creates `path` and its parents if missing. Errors: kInvalidArgument when a component is a regular file,
/// ErrnoStatus's codes otherwise (a read-only parent: kFailedPrecondition).
Status CreateDirectories(const std::string& path);

/// True when `path` exists (any kind).
bool PathExists(const std::string& path);

/// Output folders made for one run, removed again by the destructor unless Keep() was called — only those this
/// object made, deepest first, and only while empty — so that a run that fails leaves no empty --out (nor its
/// parents) behind, and never touches a folder that existed before or holds anything.
///   base::CreatedDirectories made;
///   POSEWATCH_RETURN_IF_ERROR(made.Create(out_dir));
///   ... work that may fail ...
///   made.Keep();
class CreatedDirectories {
 public:
  CreatedDirectories() = default;
  CreatedDirectories(const CreatedDirectories&) = delete;
  CreatedDirectories& operator=(const CreatedDirectories&) = delete;
  ~CreatedDirectories();
  /// As CreateDirectories, remembering each folder it made.
  Status Create(const std::string& path);
  /// The run succeeded: keep every folder.
  void Keep() { made_.clear(); }

 private:
  std::vector<std::string> made_;  // in the order made (parents first)
};

/// A temporary file beside a target path, renamed onto the target by Commit(); removed by the destructor
/// when not committed. Movable, not copyable.
class AtomicFile {
 public:
  /// Errors: CheckOutputFile's (the target is checked here, before the caller's writer runs).
  static StatusOr<AtomicFile> Create(const std::string& target_path);
  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();

  /// Where the caller writes. Ends with the target's extension so that extension-sniffing writers work.
  const std::string& temp_path() const { return temp_path_; }
  const std::string& target_path() const { return target_path_; }
  /// Renames the temporary file onto the target, after checking again that the target is missing or a regular
  /// file. The caller's writer is responsible for its own write errors (and for fsync where it wants one:
  /// WriteFileAtomically does). Errors: kNotFound if nothing was written, kInvalidArgument when the temporary is
  /// not a regular file or the target became something else, ErrnoStatus's codes for the rename.
  Status Commit();

 private:
  AtomicFile(std::string target, std::string temp) : target_path_(std::move(target)), temp_path_(std::move(temp)) {}
  std::string target_path_;
  std::string temp_path_;
  bool committed_ = false;
};

}  // namespace posewatch::base
