#include "posewatch/base/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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

}  // namespace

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

Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  POSEWATCH_ASSIGN_OR_RETURN(AtomicFile file, AtomicFile::Create(path));
  int fd = ::open(file.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return InternalError(path + ": cannot create temporary file: " + std::strerror(errno));
  size_t written = 0;
  while (written < contents.size()) {
    ssize_t n = ::write(fd, contents.data() + written, contents.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string err = std::strerror(errno);
      ::close(fd);
      return InternalError(path + ": write failed: " + err);
    }
    written += static_cast<size_t>(n);
  }
  ::fsync(fd);
  if (::close(fd) != 0) return InternalError(path + ": close failed: " + std::strerror(errno));
  return file.Commit();
}

Status CreateDirectories(const std::string& path) {
  std::error_code ec;
  if (fs::exists(path, ec)) {
    if (fs::is_directory(path, ec)) return Status::Ok();
    return InvalidArgumentError(path + ": exists and is not a directory");
  }
  fs::create_directories(path, ec);
  if (ec) return InvalidArgumentError(path + ": cannot create directory: " + ec.message());
  return Status::Ok();
}

bool PathExists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

StatusOr<AtomicFile> AtomicFile::Create(const std::string& target_path) {
  if (target_path.empty()) return InvalidArgumentError("output path is empty");
  const std::string dir = ParentDir(target_path);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return NotFoundError(target_path + ": output directory '" + dir + "' does not exist");
  }
  // Refused here, before the caller does its work, rather than by rename() at the end (an I/O "error").
  if (fs::is_directory(target_path, ec)) {
    return InvalidArgumentError(target_path + ": is a directory, expected a file path to write");
  }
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
  std::error_code ec;
  if (!fs::exists(temp_path_, ec)) return NotFoundError(target_path_ + ": nothing was written to " + temp_path_);
  if (std::rename(temp_path_.c_str(), target_path_.c_str()) != 0) {
    return InternalError(target_path_ + ": rename from temporary file failed: " + std::strerror(errno));
  }
  committed_ = true;
  return Status::Ok();
}

}  // namespace posewatch::base
