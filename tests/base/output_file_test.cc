// The output-writing helper (base/file.h): what it refuses to replace, and how it reports destinations it cannot
// write. Each case checks that nothing was destroyed and no temporary file was left.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <string>

#include "posewatch/base/file.h"
#include "testing/temp_dir.h"

namespace posewatch::base {
namespace {
namespace fs = std::filesystem;
using posewatch::testing::ScopedTempDir;

int Entries(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++n;
  }
  return n;
}

// Runs `body` in a child process (its exit code is the result), for cases that change process-wide state: a
// file-size limit, the effective user.
int InChild(const std::function<int()>& body) {
  const pid_t pid = fork();
  if (pid == 0) _exit(body());
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 100 + WTERMSIG(status);
}

TEST(AtomicFile, CharacterDeviceTargetIsRefusedAndLeftUntouched) {
  // Create only: it is the check every writer goes through. WriteFileAtomically is never pointed at /dev/null,
  // so that a regression cannot replace the system's node when the tests run as root.
  const StatusOr<AtomicFile> f = AtomicFile::Create("/dev/null");
  EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("/dev/null: is a character device"), std::string::npos)
      << f.status().message();
  EXPECT_EQ(CheckOutputFile("/dev/null").code(), StatusCode::kInvalidArgument);
  struct stat st {};
  ASSERT_EQ(::lstat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST(AtomicFile, FifoTargetIsRefusedBeforeAnythingIsWritten) {
  ScopedTempDir dir("out_fifo");
  const std::string fifo = dir.File("out.csv");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  const Status s = WriteFileAtomically(fifo, "x");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("is a FIFO"), std::string::npos) << s.ToString();
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_EQ(Entries(dir.path()), 1);
}

TEST(AtomicFile, SymbolicLinkTargetIsRefusedAndNeitherTheLinkNorItsTargetChanges) {
  ScopedTempDir dir("out_link");
  ASSERT_TRUE(WriteFileAtomically(dir.File("real.csv"), "precious").ok());
  fs::create_symlink(dir.File("real.csv"), dir.File("link.csv"));
  const Status s = WriteFileAtomically(dir.File("link.csv"), "new");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("link.csv: is a symbolic link"), std::string::npos) << s.ToString();
  EXPECT_TRUE(fs::is_symlink(dir.File("link.csv")));
  EXPECT_EQ(*ReadFileToString(dir.File("real.csv")), "precious");
  EXPECT_EQ(Entries(dir.path()), 2);
}

TEST(AtomicFile, UnwritableFolderIsFailedPreconditionNamingThePath) {
  ScopedTempDir dir("out_readonly");
  const std::string ro = dir.File("ro");
  ASSERT_TRUE(CreateDirectories(ro).ok());
  ASSERT_TRUE(WriteFileAtomically(ro + "/old.csv", "old").ok());
  ASSERT_EQ(::chmod(ro.c_str(), 0555), 0);
  // Root writes anywhere: the check then runs as an unprivileged user, in a child process.
  const int code = InChild([&] {
    if (::geteuid() == 0 && ::setresuid(65534, 65534, 65534) != 0) return 90;
    const Status check = CheckOutputFile(ro + "/old.csv");
    const Status write = WriteFileAtomically(ro + "/old.csv", "new");
    const Status folder = CheckOutputDirectory(ro + "/sub/dir");
    if (check.code() != StatusCode::kFailedPrecondition) return 1;
    if (write.code() != StatusCode::kFailedPrecondition) return 2;
    if (write.message().find(ro + "/old.csv") == std::string::npos) return 3;
    if (write.message().find("Permission denied") == std::string::npos) return 4;
    if (folder.code() != StatusCode::kFailedPrecondition) return 5;
    return 0;
  });
  ::chmod(ro.c_str(), 0755);
  EXPECT_EQ(code, 0) << "1-5: which check failed; 90: setresuid failed";
  EXPECT_EQ(*ReadFileToString(ro + "/old.csv"), "old");
  EXPECT_EQ(Entries(ro), 1);
}

TEST(WriteFileAtomically, FileSizeLimitIsResourceExhaustedAndKeepsTheOldFile) {
  ScopedTempDir dir("out_fsize");
  const std::string path = dir.File("scores.csv");
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  const int code = InChild([&] {
    ::signal(SIGXFSZ, SIG_IGN);  // as the CLI does: the write fails with EFBIG instead of killing the process
    rlimit lim{4096, 4096};
    if (::setrlimit(RLIMIT_FSIZE, &lim) != 0) return 90;
    const Status s = WriteFileAtomically(path, std::string(100000, 'x'));
    if (s.code() != StatusCode::kResourceExhausted) return 1;
    if (s.message().find(path + ": write failed after 4096 of 100000 bytes") == std::string::npos) return 2;
    return 0;
  });
  EXPECT_EQ(code, 0);
  EXPECT_EQ(*ReadFileToString(path), "old");
  EXPECT_EQ(Entries(dir.path()), 1);  // no temporary left
}

TEST(ErrnoStatus, MapsTheSystemsReasonsToCodesNamingThePath) {
  EXPECT_EQ(ErrnoStatus(ENOSPC, "o.csv", "write").code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(ErrnoStatus(EFBIG, "o.csv", "write").code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(ErrnoStatus(EDQUOT, "o.csv", "write").code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(ErrnoStatus(EACCES, "o.csv", "write").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(ErrnoStatus(EROFS, "o.csv", "write").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(ErrnoStatus(ENOENT, "o.csv", "write").code(), StatusCode::kNotFound);
  EXPECT_EQ(ErrnoStatus(EIO, "o.csv", "write").code(), StatusCode::kDataLoss);
  const Status s = ErrnoStatus(ENOSPC, "out/o.csv", "write failed");
  EXPECT_EQ(s.message().rfind("out/o.csv: write failed: No space left on device", 0), 0u) << s.message();
}

TEST(CheckOutputDirectory, AcceptsAMissingFolderUnderAWritableOneAndRefusesOneUnderAFile) {
  ScopedTempDir dir("out_dir_check");
  EXPECT_TRUE(CheckOutputDirectory(dir.File("a/b/c")).ok());
  EXPECT_FALSE(PathExists(dir.File("a")));  // creates nothing
  ASSERT_TRUE(WriteFileAtomically(dir.File("file"), "x").ok());
  const Status s = CheckOutputDirectory(dir.File("file/sub"));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("is not a directory"), std::string::npos) << s.ToString();
}

TEST(CreatedDirectories, RemovesOnlyTheEmptyFoldersItMadeUnlessKept) {
  ScopedTempDir dir("created_dirs");
  ASSERT_TRUE(CreateDirectories(dir.File("old")).ok());
  {
    CreatedDirectories made;
    ASSERT_TRUE(made.Create(dir.File("old/new/deeper")).ok());
    ASSERT_TRUE(made.Create(dir.File("kept/full")).ok());
    ASSERT_TRUE(WriteFileAtomically(dir.File("kept/full/result.csv"), "x").ok());
  }  // a failed run
  EXPECT_TRUE(fs::is_directory(dir.File("old")));
  EXPECT_FALSE(PathExists(dir.File("old/new")));
  EXPECT_TRUE(PathExists(dir.File("kept/full/result.csv")));
  {
    CreatedDirectories made;
    ASSERT_TRUE(made.Create(dir.File("ok/out")).ok());
    made.Keep();
  }
  EXPECT_TRUE(fs::is_directory(dir.File("ok/out")));
}

}  // namespace
}  // namespace posewatch::base
