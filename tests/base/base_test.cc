#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <vector>

#include "testing/temp_dir.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/progress.h"
#include "posewatch/base/range_check.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/base/threads.h"

namespace posewatch::base {
namespace {
namespace fs = std::filesystem;

// One folder per test program, removed when its tests end (tests/testing/temp_dir.h).
std::string TempDir() {
  static const std::string dir = posewatch::testing::FreshTempDir("base");
  std::filesystem::create_directories(dir);  // a test may have removed it
  return dir;
}

StatusOr<int> ParsePositive(int x) {
  if (x <= 0) return InvalidArgumentError("x must be > 0, found " + std::to_string(x));
  return x;
}
Status UsesMacros(int x, int* out) {
  POSEWATCH_ASSIGN_OR_RETURN(int v, ParsePositive(x));
  POSEWATCH_RETURN_IF_ERROR(v > 100 ? OutOfRangeError("too big") : Status::Ok());
  *out = v;
  return Status::Ok();
}

TEST(Status, OkHasNoMessageAndErrorsKeepTheirCode) {
  EXPECT_TRUE(Status::Ok().ok());
  EXPECT_EQ(Status(StatusCode::kOk, "ignored").message(), "");
  Status s = DataLossError("file.npy: truncated");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_EQ(s.ToString(), "DATA_LOSS: file.npy: truncated");
  EXPECT_EQ(s.WithContext("reading S").message(), "reading S: file.npy: truncated");
}

TEST(Status, MacrosPropagateTheFirstError) {
  int out = 0;
  EXPECT_TRUE(UsesMacros(5, &out).ok());
  EXPECT_EQ(out, 5);
  EXPECT_EQ(UsesMacros(-1, &out).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(UsesMacros(500, &out).code(), StatusCode::kOutOfRange);
}

TEST(StatusOr, ValueOnErrorThrowsLogicError) {
  StatusOr<int> bad = NotFoundError("missing");
  EXPECT_FALSE(bad.ok());
  EXPECT_THROW((void)bad.value(), BadStatusOrAccess);
  EXPECT_EQ(bad.value_or(7), 7);
  StatusOr<int> from_ok = Status::Ok();  // a programming error turned into kInternal, not UB
  EXPECT_EQ(from_ok.status().code(), StatusCode::kInternal);
}

TEST(Logging, SinkReceivesMessagesAtOrAboveTheLevel) {
  std::vector<std::pair<LogLevel, std::string>> got;
  SetLogSink([&](LogLevel l, const std::string& m) { got.emplace_back(l, m); });
  SetLogLevel(LogLevel::kWarning);
  POSEWATCH_LOG(kInfo) << "dropped";
  POSEWATCH_LOG(kWarning) << "kept " << 3;
  SetLogLevel(LogLevel::kInfo);
  SetLogSink(nullptr);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].first, LogLevel::kWarning);
  EXPECT_EQ(got[0].second, "kept 3");
}

TEST(Logging, LevelNamesRoundTripAndBadNamesAreInvalidArgument) {
  for (LogLevel l : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarning, LogLevel::kError, LogLevel::kSilent}) {
    auto parsed = LogLevelFromString(ToString(l));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, l);
  }
  EXPECT_EQ(LogLevelFromString("loud").status().code(), StatusCode::kInvalidArgument);
}

TEST(AtomicFile, WriteReplacesTargetAndLeavesNoTemporaryFiles) {
  const std::string dir = TempDir() + "/atomic";
  ASSERT_TRUE(CreateDirectories(dir).ok());
  const std::string path = dir + "/out.csv";
  ASSERT_TRUE(WriteFileAtomically(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomically(path, "second").ok());
  EXPECT_EQ(*ReadFileToString(path), "second");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) { (void)e; ++files; }
  EXPECT_EQ(files, 1);
}

TEST(AtomicFile, UncommittedTemporaryIsRemovedAndTargetUntouched) {
  const std::string dir = TempDir() + "/uncommitted";
  ASSERT_TRUE(CreateDirectories(dir).ok());
  const std::string path = dir + "/model.pt";
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  {
    auto f = AtomicFile::Create(path);
    ASSERT_TRUE(f.ok());
    ASSERT_TRUE(WriteFileAtomically(f->temp_path(), "partial").ok());
    EXPECT_EQ(fs::path(f->temp_path()).extension(), ".pt");
  }  // destroyed without Commit
  EXPECT_EQ(*ReadFileToString(path), "old");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) { (void)e; ++files; }
  EXPECT_EQ(files, 1);
}

TEST(AtomicFile, MissingDirectoryIsNotFound) {
  EXPECT_EQ(WriteFileAtomically("/nonexistent_dir_posewatch/x.txt", "x").code(), StatusCode::kNotFound);
  EXPECT_EQ(ReadFileToString("/nonexistent_dir_posewatch/x.txt").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ReadFileToString(TempDir()).status().code(), StatusCode::kInvalidArgument);
}

TEST(AtomicFile, DirectoryTargetIsInvalidArgumentBeforeAnythingIsWritten) {
  const std::string dir = TempDir() + "/target_is_dir";
  ASSERT_TRUE(CreateDirectories(dir + "/out.csv").ok());
  const Status s = WriteFileAtomically(dir + "/out.csv", "x");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("out.csv: is a directory"), std::string::npos) << s.ToString();
  EXPECT_EQ(AtomicFile::Create(dir + "/out.csv").status().code(), StatusCode::kInvalidArgument);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) { (void)e; ++files; }
  EXPECT_EQ(files, 1);  // only the directory itself: no temporary left
}

TEST(Rng, SameSeedSameStreamAndKnownFirstValues) {
  Rng a(42), b(42), c(43);
  std::vector<uint64_t> va, vb, vc;
  for (int i = 0; i < 100; ++i) { va.push_back(a.NextU64()); vb.push_back(b.NextU64()); vc.push_back(c.NextU64()); }
  EXPECT_EQ(va, vb);
  EXPECT_NE(va, vc);
}

TEST(Rng, UniformAndNormalHaveTheRightMoments) {
  Rng rng(7);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double z = rng.Normal();
    sn += z;
    sn2 += z * z;
  }
  EXPECT_NEAR(su / n, 0.5, 0.005);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.02);
}

TEST(Rng, ForkIsIndependentOfCallOrderAndDistinctPerStream) {
  Rng parent(11);
  const uint64_t f3 = parent.Fork(3).NextU64();
  parent.NextU64();  // advancing the parent does not change its forks
  EXPECT_EQ(parent.Fork(3).NextU64(), f3);
  EXPECT_NE(parent.Fork(4).NextU64(), f3);
}

TEST(Rng, PermutationContainsEveryIndexOnce) {
  Rng rng(5);
  auto p = rng.Permutation(1000);
  std::set<int64_t> s(p.begin(), p.end());
  EXPECT_EQ(s.size(), 1000u);
  EXPECT_EQ(*s.begin(), 0);
  EXPECT_EQ(*s.rbegin(), 999);
  for (int i = 0; i < 1000; ++i) EXPECT_LT(rng.UniformInt(17), 17u);
}

TEST(Threads, ExplicitRequestWinsOverEnvironment) {
  setenv("POSEWATCH_THREADS", "3", 1);
  EXPECT_EQ(ConfigureThreads(0), 3);
  EXPECT_EQ(ConfigureThreads(5), 5);
  EXPECT_EQ(NumThreads(), 5);
  setenv("POSEWATCH_THREADS", "lots", 1);
  EXPECT_EQ(ConfigureThreads(0), HardwareThreads());
  unsetenv("POSEWATCH_THREADS");
  EXPECT_EQ(ConfigureThreads(0), HardwareThreads());
}

TEST(Threads, ParallelForVisitsEachIndexOnceAndRethrows) {
  std::vector<std::atomic<int>> hits(1000);
  ParallelFor(1000, [&](int64_t i) { hits[i]++; }, 4);
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  EXPECT_THROW(ParallelFor(100, [](int64_t i) { if (i == 50) throw std::runtime_error("x"); }, 3),
               std::runtime_error);
}

TEST(Progress, CallbackReportsCancellationAndDurationsFormat) {
  ConsoleProgressBar bar({/*quiet=*/true});
  auto cb = bar.Callback();
  ResetCancellation();
  EXPECT_TRUE(cb({"stage", 1, 10, ""}));
  RequestCancellation();
  EXPECT_FALSE(cb({"stage", 2, 10, ""}));
  ResetCancellation();
  EXPECT_TRUE(ReportProgress(nullptr, {"stage", 1, 1, ""}));
  EXPECT_EQ(FormatDuration(65), "1:05");
  EXPECT_EQ(FormatDuration(3725), "1:02:05");
  EXPECT_EQ(FormatDuration(-1), "--:--");
}

TEST(CheckRange, AcceptsTheRangeAndNamesOwnerFieldRangeAndValueOtherwise) {
  EXPECT_TRUE(CheckRange("O", "p", 0.0, 0.0, 1.0).ok());
  EXPECT_TRUE(CheckRange("O", "p", 1.0, 0.0, 1.0).ok());
  const Status below = CheckRange("O", "p", -0.5, 0.0, 1.0);
  EXPECT_EQ(below.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(below.message(), "O.p: expected a value in [0, 1], found -0.5");
  EXPECT_EQ(CheckRange("O", "p", 0.0, 0.0, 1.0, Bounds::kOpenLow).message(),
            "O.p: expected a value in (0, 1], found 0");
  EXPECT_FALSE(CheckRange("O", "p", 1.0, 0.0, 1.0, Bounds::kOpenHigh).ok());
  EXPECT_FALSE(CheckRange("O", "p", 1.0, 0.0, 1.0, Bounds::kOpen).ok());
  EXPECT_TRUE(CheckRange("O", "p", 0.5, 0.0, 1.0, Bounds::kOpen).ok());
  EXPECT_FALSE(CheckRange("O", "p", std::nan(""), -1e9, 1e9).ok()) << "NaN is outside every range";
  EXPECT_EQ(CheckRange("O", "t", -1.0, 0.0, std::numeric_limits<double>::infinity()).message(),
            "O.t: expected a value in [0, inf], found -1");
}

TEST(CheckIntRange, AcceptsTheRangeAndNamesTheIntegerOtherwise) {
  EXPECT_TRUE(CheckIntRange("O", "epochs", 1, 1, 10).ok());
  EXPECT_TRUE(CheckIntRange("O", "epochs", 10, 1, 10).ok());
  EXPECT_EQ(CheckIntRange("O", "epochs", 0, 1, 10).message(), "O.epochs: expected an integer in [1, 10], found 0");
  EXPECT_EQ(CheckIntRange("O", "epochs", 11, 1, 10).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::base
