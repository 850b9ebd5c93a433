#include "posewatch/base/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace posewatch::base {
namespace fs = std::filesystem;
namespace {

std::string ParentDir(const std::string& path) {
  fs::path p(path);
  fs::path parent = p.parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

std::string MakeTempName(const std::string& target) {
  static std::atomic<unsigned> counter{0};
  fs::path p(target);
  std::string ext = p.extension().string();
  std::ostringstream name;
  name << ParentDir(target) << "/." << p.stem().string() << ".tmp" << getpid() << "_" << counter.fetch_add(1)
       << ext;
  return name.str();
}

// What a file that is not a regular file is, for messages.
const char* KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISLNK(mode)) return "a symbolic link";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// Refuses an existing target that is not a regular file (lstat: a link is judged as a link, not its target).
Status CheckTargetKind(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return Status::Ok();
    return ErrnoStatus(errno, path, "cannot inspect the output path");
  }
  if (S_ISREG(st.st_mode)) return Status::Ok();
  if (S_ISDIR(st.st_mode)) return InvalidArgumentError(path + ": is a directory, expected a file path to write");
  if (S_ISLNK(st.st_mode)) {
    return InvalidArgumentError(path + ": is a symbolic link; posewatch writes an output by replacing a regular "
                                       "file and does not write through links (give the link's target instead)");
  }
  return InvalidArgumentError(path + ": is " + KindOf(st.st_mode) + ", not a regular file; posewatch writes an "
                                     "output by replacing a regular file and leaves this one as it is");
}

}  // namespace

Status ErrnoStatus(int errno_value, std::string_view path, std::string_view action) {
  const std::string message = std::string(path) + ": " + std::string(action) + ": " + std::strerror(errno_value);
  switch (errno_value) {
    case ENOSPC:
    case EDQUOT:
      return ResourceExhaustedError(message + " (the disk is full or the quota is reached)");
    case EFBIG:
      return ResourceExhaustedError(message + " (a file-size limit was reached)");
    case EACCES:
    case EPERM:
      return FailedPreconditionError(message + " (the folder is not writable by this user)");
    case EROFS:
      return FailedPreconditionError(message);
    case ENOENT:
    case ENOTDIR:
      return NotFoundError(message);
    case EISDIR:
      return InvalidArgumentError(message);
    case EIO:
      return DataLossError(message);
    default:
      return FailedPreconditionError(message);
  }
}

StatusOr<std::string> ReadFileToString(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return NotFoundError(path + ": no such file");
  if (fs::is_directory(path, ec)) return InvalidArgumentError(path + ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return DataLossError(path + ": cannot open for reading: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return DataLossError(path + ": read error");
  return ss.str();
}

StatusOr<std::string> ReadFileToString(const std::string& path, size_t max_bytes) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return NotFoundError(path + ": no such file");
    return DataLossError(path + ": cannot inspect: " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return InvalidArgumentError(path + ": is a directory, expected a file");
  if (S_ISREG(st.st_mode) && static_cast<uint64_t>(st.st_size) > max_bytes) {
    return OutOfRangeError(path + ": " + std::to_string(st.st_size) + " bytes, more than the " +
                           std::to_string(max_bytes) + " bytes this file may hold");
  }
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return DataLossError(path + ": cannot open for reading: " + std::strerror(errno));
  std::string out;
  out.reserve(S_ISREG(st.st_mode) ? static_cast<size_t>(st.st_size) : 4096);
  char buf[65536];
  while (out.size() <= max_bytes) {
    const ssize_t n = ::read(fd, buf, std::min(sizeof(buf), max_bytes + 1 - out.size()));
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return DataLossError(path + ": read error: " + std::strerror(err));
    }
    if (n == 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  ::close(fd);
  if (out.size() > max_bytes) {
    return OutOfRangeError(path + ": more than the " + std::to_string(max_bytes) + " bytes this file may hold");
  }
  return out;
}

Status CheckOutputFile(const std::string& path) {
  if (path.empty()) return InvalidArgumentError("output path is empty");
  const std::string dir = ParentDir(path);
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return NotFoundError(path + ": output directory '" + dir + "' does not exist");
  }
  POSEWATCH_RETURN_IF_ERROR(CheckTargetKind(path));
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    return ErrnoStatus(errno, path, "cannot write into the folder '" + dir + "'");
  }
  return Status::Ok();
}

Status CheckOutputDirectory(const std::string& path) {
  if (path.empty()) return InvalidArgumentError("output directory is empty");
  fs::path p(path);
  struct stat st {};
  // The nearest existing ancestor (or the folder itself) decides.
  while (::stat(p.c_str(), &st) != 0) {
    // ENOTDIR: a component is a file; the walk up finds it and says so below.
    if (errno != ENOENT && errno != ENOTDIR) return ErrnoStatus(errno, path, "cannot inspect '" + p.string() + "'");
    const fs::path parent = p.parent_path();
    if (parent.empty() || parent == p) {
      p = ".";
      if (::stat(p.c_str(), &st) != 0) return ErrnoStatus(errno, path, "cannot inspect the working directory");
      break;
    }
    p = parent;
  }
  if (!S_ISDIR(st.st_mode)) {
    return InvalidArgumentError(path + ": '" + p.string() + "' exists and is not a directory");
  }
  if (::access(p.c_str(), W_OK | X_OK) != 0) {
    return ErrnoStatus(errno, path, "cannot write into '" + p.string() + "'");
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  POSEWATCH_ASSIGN_OR_RETURN(AtomicFile file, AtomicFile::Create(path));
  // O_EXCL: the temporary name is ours alone; a file (or link) planted under it is never written through.
  const int fd = ::open(file.temp_path().c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoStatus(errno, path, "cannot create the temporary file " + file.temp_path());
  size_t written = 0;
  while (written < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + written, contents.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return ErrnoStatus(err, path, "write failed after " + std::to_string(written) + " of " +
                                        std::to_string(contents.size()) + " bytes");
    }
    written += static_cast<size_t>(n);
  }
  // The disk may report a full device or an I/O error only when the data is flushed: both are checked.
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    return ErrnoStatus(err, path, "flushing to disk failed");
  }
  if (::close(fd) != 0) return ErrnoStatus(errno, path, "close failed");
  return file.Commit();
}

Status CreateDirectories(const std::string& path) {
  std::error_code ec;
  if (fs::exists(path, ec)) {
    if (fs::is_directory(path, ec)) return Status::Ok();
    return InvalidArgumentError(path + ": exists and is not a directory");
  }
  fs::create_directories(path, ec);
  if (ec) {
    if (ec.value() == ENOTDIR || ec.value() == EEXIST) {
      return InvalidArgumentError(path + ": cannot create directory: " + ec.message());
    }
    return ErrnoStatus(ec.value(), path, "cannot create directory");
  }
  return Status::Ok();
}

bool PathExists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

Status CreatedDirectories::Create(const std::string& path) {
  // The missing folders, outermost first, found before anything is made.
  std::vector<std::string> missing;
  for (fs::path p = fs::path(path).lexically_normal(); !p.empty() && !PathExists(p.string());
       p = p.parent_path()) {
    missing.insert(missing.begin(), p.string());
    if (p == p.parent_path()) break;
  }
  POSEWATCH_RETURN_IF_ERROR(CreateDirectories(path));
  for (const std::string& m : missing) {
    if (fs::is_directory(m)) made_.push_back(m);
  }
  return Status::Ok();
}

CreatedDirectories::~CreatedDirectories() {
  for (auto it = made_.rbegin(); it != made_.rend(); ++it) {
    std::error_code ec;
    if (fs::is_directory(*it, ec) && fs::is_empty(*it, ec)) fs::remove(*it, ec);
  }
}

StatusOr<AtomicFile> AtomicFile::Create(const std::string& target_path) {
  // Refused here, before the caller does its work, rather than by rename() at the end (an I/O "error").
  POSEWATCH_RETURN_IF_ERROR(CheckOutputFile(target_path));
  return AtomicFile(target_path, MakeTempName(target_path));
}

AtomicFile::AtomicFile(AtomicFile&& other) noexcept
    : target_path_(std::move(other.target_path_)),
      temp_path_(std::move(other.temp_path_)),
      committed_(other.committed_) {
  other.committed_ = true;
}

AtomicFile& AtomicFile::operator=(AtomicFile&& other) noexcept {
  if (this != &other) {
    if (!committed_ && !temp_path_.empty()) std::remove(temp_path_.c_str());
    target_path_ = std::move(other.target_path_);
    temp_path_ = std::move(other.temp_path_);
    committed_ = other.committed_;
    other.committed_ = true;
  }
  return *this;
}

AtomicFile::~AtomicFile() {
  if (!committed_ && !temp_path_.empty()) std::remove(temp_path_.c_str());
}

Status AtomicFile::Commit() {
  if (committed_) return FailedPreconditionError(target_path_ + ": already committed");
  struct stat st {};
  if (::lstat(temp_path_.c_str(), &st) != 0) {
    return NotFoundError(target_path_ + ": nothing was written to " + temp_path_);
  }
  if (!S_ISREG(st.st_mode)) {
    return InvalidArgumentError(target_path_ + ": the temporary " + temp_path_ + " is " + KindOf(st.st_mode) +
                                ", expected the regular file the writer made");
  }
  // Checked again: the target may have been replaced by a link or a device while the work ran.
  POSEWATCH_RETURN_IF_ERROR(CheckTargetKind(target_path_));
  if (std::rename(temp_path_.c_str(), target_path_.c_str()) != 0) {
    return ErrnoStatus(errno, target_path_, "rename from the temporary file failed");
  }
  committed_ = true;
  return Status::Ok();
}

}  // namespace posewatch::base
