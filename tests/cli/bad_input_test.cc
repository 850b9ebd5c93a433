// The CLI bad-input suite: for each command, the inputs users get wrong. Every case runs the real
// `posewatch` binary in a child process under a 3 GiB address-space limit (so an allocation sized by a hostile
// header fails instead of succeeding on a big machine) and a wall-clock limit (a hang is a failure), and checks:
//   - the exit code: 1 (runtime error) or 2 (usage error) as the case says — or 0 with a documented invalid
//     result row for the expected degenerate inputs (NaN cameras, NaN vertices: monitors answer valid = 0);
//   - stderr names the file / field / flag (each case lists the words it must contain);
//   - no crash (signal), no "unexpected exception" (an exception escaping the library), no INTERNAL error;
//   - no half-written output: the output path of a failed run does not exist (or holds no result files), and
//     what was there before is still there (cases with a `check`);
//   - every line of stderr (each message) is under 4 KiB, whatever the input quoted.
// Cases can run the CLI under a file-size limit (a full disk, as far as the writers can tell) or, when the suite
// runs as root, as an unprivileged user (so that a read-only folder is read-only to it).
// The fixture is one tiny synthetic split made by `posewatch synth` once per build of the CLI (in the build folder);
// each case works on its own copy in a temporary folder removed when the case ends.
//
// POSEWATCH_BAD_INPUT_AS_LIMIT_MB overrides the address-space limit (0 = none: AddressSanitizer builds reserve
// terabytes of shadow memory and cannot run under it).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sys/sysmacros.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "io/raw_files.h"
#include "posewatch/base/file.h"
#include "posewatch/io/csv.h"
#include "posewatch/io/npy.h"

namespace posewatch::cli {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kDefaultAsLimitMb = 3072;
constexpr int kTimeoutSeconds = 120;
constexpr int kSequences = 5;
constexpr int kSamples = 2 * kSequences;
constexpr size_t kMaxMessageBytes = 4096;

/// Process limits of one case's run.
struct RunLimits {
  int64_t file_size_bytes = 0;  ///< RLIMIT_FSIZE (0 = none): writes beyond it fail with EFBIG
  bool unprivileged = false;    ///< when running as root, drop to uid/gid 65534 (nobody) before the exec
};

struct RunResult {
  int code = -1;       // exit status, or -1 when killed by a signal
  int signal = 0;      // the signal that ended it, 0 if it exited
  bool timed_out = false;
  std::string out;     // stdout
  std::string err;     // stderr
};

int64_t AsLimitBytes() {
  const char* env = std::getenv("POSEWATCH_BAD_INPUT_AS_LIMIT_MB");
  const int64_t mb = env != nullptr ? std::atoll(env) : kDefaultAsLimitMb;
  return mb * 1024 * 1024;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

/// Runs the CLI with `args` (no shell), stdout and stderr to files in `dir`, under the limits above.
RunResult RunCli(const std::vector<std::string>& args, const std::string& dir, const RunLimits& limits = {}) {
  const std::string out_path = dir + "/.stdout", err_path = dir + "/.stderr";
  const int64_t as_limit = AsLimitBytes();
  const pid_t pid = fork();
  if (pid == 0) {
    if (as_limit > 0) {
      rlimit lim{static_cast<rlim_t>(as_limit), static_cast<rlim_t>(as_limit)};
      setrlimit(RLIMIT_AS, &lim);
    }
    const int o = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(o, 1);
    dup2(e, 2);
    if (limits.file_size_bytes > 0) {
      rlimit lim{static_cast<rlim_t>(limits.file_size_bytes), static_cast<rlim_t>(limits.file_size_bytes)};
      setrlimit(RLIMIT_FSIZE, &lim);
    }
    if (limits.unprivileged && geteuid() == 0 &&
        (setresgid(65534, 65534, 65534) != 0 || setresuid(65534, 65534, 65534) != 0)) {
      _exit(126);
    }
    std::vector<char*> argv;
    std::string cli = POSEWATCH_CLI_PATH;
    argv.push_back(cli.data());
    std::vector<std::string> copy = args;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    setenv("POSEWATCH_THREADS", "2", 1);
    execv(cli.c_str(), argv.data());
    _exit(127);
  }
  RunResult r;
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kTimeoutSeconds);
  while (true) {
    const pid_t w = waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      r.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (WIFEXITED(status)) {
    r.code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    r.signal = WTERMSIG(status);
  }
  r.out = Slurp(out_path);
  r.err = Slurp(err_path);
  fs::remove(out_path);
  fs::remove(err_path);
  return r;
}

/// The temporary root of this test program, removed at the end.
const std::string& Root() {
  static const std::string root = [] {
    const fs::path p = fs::temp_directory_path() / ("posewatch_bad_input_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
  }();
  return root;
}

class RootCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(Root(), ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new RootCleanup);

/// One valid tiny split (5 sequences x 2 frames, small images: enough for a non-empty test split in evaluate), its
/// losses CSV and its scores CSV. ctest runs
/// every case in a process of its own, so the fixture is made once per build of the CLI into the build folder
/// (POSEWATCH_BAD_INPUT_FIXTURE, under a file lock; remade when the CLI is newer than it) and each case copies it.
const std::string& BaseSplit() {
  static const std::string base = [] {
    const std::string dir = POSEWATCH_BAD_INPUT_FIXTURE;
    fs::create_directories(dir);
    const int lock = open((dir + "/.lock").c_str(), O_RDWR | O_CREAT, 0644);
    if (lock < 0 || flock(lock, LOCK_EX) != 0) throw std::runtime_error("cannot lock " + dir);
    const std::string done = dir + "/.complete";
    std::error_code ec;
    bool fresh = fs::exists(done) && fs::last_write_time(done, ec) >= fs::last_write_time(POSEWATCH_CLI_PATH, ec);
#ifdef POSEWATCH_BAD_INPUT_MODELS
    // A generator that learnt to write another model file makes the fixture stale too.
    fresh = fresh && fs::last_write_time(done, ec) >= fs::last_write_time(POSEWATCH_BAD_INPUT_MODELS, ec);
#endif
    if (!fresh) {
      fs::remove_all(dir + "/split");
      fs::remove(done);
      const std::vector<std::vector<std::string>> steps = {
          {"--quiet", "synth", "--domain", "studio", "--sequences", std::to_string(kSequences), "--frames", "2", "--seed", "5",
           "--procedural-backgrounds", "--image-width", "160", "--image-height", "128", "--out", dir + "/split"},
          {"--quiet", "score", "--data", dir + "/split", "--monitors", "feature,canny,time", "--out",
           dir + "/scores.csv"},
          {"--quiet", "losses", "--data", dir + "/split", "--out", dir + "/losses.csv"}};
      for (const auto& args : steps) {
        const RunResult r = RunCli(args, dir);
        if (r.code != 0) throw std::runtime_error(args[1] + " failed: " + r.err);
      }
#ifdef POSEWATCH_BAD_INPUT_MODELS
      fs::remove_all(dir + "/models");
      const std::string make_models = std::string(POSEWATCH_BAD_INPUT_MODELS) + " " + dir + "/models";
      if (std::system(make_models.c_str()) != 0) throw std::runtime_error(make_models + " failed");
#endif
      std::ofstream(done) << "ok\n";
    }
    flock(lock, LOCK_UN);
    close(lock);
    return dir;
  }();
  return base;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

/// Replaces member `key` of the archive at `path` by `bytes` (a raw .npy), keeping the others.
void ReplaceMember(const std::string& path, const std::string& key, const std::string& bytes) {
  auto npz = io::NpzReader::Open(path);
  if (!npz.ok()) throw std::runtime_error(npz.status().ToString());
  std::vector<std::pair<std::string, std::string>> members;
  for (const std::string& k : npz->keys()) {
    members.emplace_back(k + ".npy", k == key ? bytes : io::SerializeNpy(npz->Read(k).value()));
  }
  WriteBytes(path, io::testing::RawStoredZip(members));
}

/// Sets float32 member `key` of the archive at `path` to `value` at flat element `element`.
void SetFloat(const std::string& path, const std::string& key, int64_t element, float value) {
  auto npz = io::NpzReader::Open(path);
  if (!npz.ok()) throw std::runtime_error(npz.status().ToString());
  io::NpzWriter w;
  for (const std::string& k : npz->keys()) {
    io::NpyArray a = npz->Read(k).value();
    if (k == key) std::memcpy(a.mutable_data() + 4 * element, &value, 4);
    w.Add(k, std::move(a));
  }
  const base::Status s = w.Write(path);
  if (!s.ok()) throw std::runtime_error(s.ToString());
}

/// Context of one case: its own copy of the split at `split`, files beside it.
struct CaseDir {
  std::string dir;    // Root()/<case>
  std::string split;  // dir/split, a copy of the base split
  std::string scores; // dir/scores.csv, a copy of the base scores
  std::string losses; // dir/losses.csv
  std::string models; // the fixture's network files (read only; LibTorch builds): estimator.pt, segmenter.pt, ...
  std::string Path(const std::string& name) const { return dir + "/" + name; }
  std::string FirstImage() const { return split + "/images/" + FirstFile(split + "/images"); }
  std::string FirstMask() const { return split + "/masks/" + FirstFile(split + "/masks"); }
  static std::string FirstFile(const std::string& folder) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(folder)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names.at(0);
  }
};

/// What must hold after the run, beyond the common checks.
enum class Expect { kRuntimeError, kUsageError, kInvalidRow, kSuccess };

struct Case {
  std::string name;
  std::function<void(const CaseDir&)> setup;  // mutates the copy (may be empty)
  std::function<std::vector<std::string>(const CaseDir&)> args;
  Expect expect;
  /// Words stderr must contain (case-sensitive); "{DIR}" becomes the case folder.
  std::vector<std::string> mentions;
  /// The output path that must not exist after the run ("{DIR}/..."); for kInvalidRow, the CSV to inspect.
  std::string output;
  /// For kInvalidRow: the column that must be 0 in row `invalid_row`.
  std::string invalid_column;
  int invalid_row = 0;
  /// Limits of the run (a file-size limit, an unprivileged user).
  RunLimits limits = {};
  /// Checks after the run beyond the common ones (what existed before is untouched, ...); empty = none.
  std::function<void(const CaseDir&)> check = nullptr;
  /// The case needs the fixture's network files (skipped in builds without LibTorch).
  bool needs_models = false;
};

std::string Expand(const std::string& s, const CaseDir& c) {
  std::string out = s;
  for (size_t p; (p = out.find("{DIR}")) != std::string::npos;) out.replace(p, 5, c.dir);
  return out;
}

using Args = std::vector<std::string>;

/// A small MJPG video of `frames` noise frames (noise: each frame compresses to several KiB), 64 x 64 px.
void WriteVideo(const std::string& path, int frames) {
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(64, 64), true);
  if (!w.isOpened()) throw std::runtime_error("OpenCV cannot write MJPG to " + path);
  cv::RNG rng(7);
  for (int f = 0; f < frames; ++f) {
    cv::Mat m(64, 64, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
    w.write(m);
  }
}

/// A MOT box file with one person in each of frames 1..frames (1-based, as MOT counts).
std::string MotBoxes(int frames) {
  std::string text;
  for (int f = 1; f <= frames; ++f) text += std::to_string(f) + ",1,12,8,30,48,1,-1,-1,-1\n";
  return text;
}

/// `posewatch watch` on the case's video.avi with its boxes.txt and the fixture's estimator, into {DIR}/out.
Args WatchArgs(const CaseDir& c, std::vector<std::string> extra = {}) {
  Args a{"watch", "--video", c.Path("video.avi"), "--estimator", c.models + "/estimator.pt", "--boxes",
         c.Path("boxes.txt"), "--out", c.Path("out")};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

void WatchInputs(const CaseDir& c, int frames) {
  WriteVideo(c.Path("video.avi"), frames);
  WriteBytes(c.Path("boxes.txt"), MotBoxes(frames));
}

std::string RulesHead() { return "{\"schema\": \"posewatch.reject_rules/1\", \"rules\": "; }

/// Flips the middle byte of a LibTorch archive: inside the weights' record, which is most of the file, so that
/// record's CRC-32 no longer matches.
void FlipMiddleByte(const std::string& path) {
  std::string bytes = base::ReadFileToString(path).value();
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x55);
  WriteBytes(path, bytes);
}

const std::string kEvilHeader = io::testing::OverflowingEmptyShapeHeader();

/// The classes of the reliability probe of the JSON, video and output paths: one case (at least) per class.
void AddReliabilityCases(const std::function<void(Case)>& add) {
  const auto score_to = [](const std::string& out) {
    return [out](const CaseDir& c) {
      return Args{"score", "--data", c.split, "--monitors", "feature,canny,time", "--out", Expand(out, c)};
    };
  };
  const auto score_rules = [](const CaseDir& c) {
    return Args{"score", "--data", c.split, "--monitors", "feature,canny,time", "--reject", c.Path("rules.json"),
                "--out", c.Path("s.csv")};
  };
  const auto deep = [](size_t n) { return std::string(n, '[') + std::string(n, ']'); };
  // ---------------------------------------------------------------- JSON nested a million deep (dump() crashed)
  add({"ScoreRejectRulesNestedAMillionDeep",
       [deep](const CaseDir& c) { WriteBytes(c.Path("rules.json"), RulesHead() + deep(1000000) + "}"); }, score_rules,
       Expect::kRuntimeError, {"--reject", "{DIR}/rules.json", "nested deeper than"}, "{DIR}/s.csv"});
  add({"MergeScoresShardMetadataNestedAMillionDeep",
       [deep](const CaseDir& c) {
         WriteBytes(c.Path("shard0.csv"), "#{\"settings\": " + deep(1000000) + "}\nindex\n0\n");
       },
       [](const CaseDir& c) { return Args{"merge-scores", "--out", c.Path("m.csv"), c.Path("shard0.csv")}; },
       Expect::kRuntimeError, {"{DIR}/shard0.csv", "nested deeper than"}, "{DIR}/m.csv"});
  add({"EstimateModelMetadataNestedDeepWithValidChecksums", nullptr,
       [](const CaseDir& c) {
         return Args{"estimate", "--model", c.models + "/deep_meta_estimator.pt", "--data", c.split, "--out",
                     c.Path("p.npz")};
       },
       Expect::kRuntimeError, {"--model", "deep_meta_estimator.pt", "nested deeper than"}, "{DIR}/p.npz", "", 0, {},
       nullptr, true});
  // ---------------------------------------------------------------- a corrupt model through the TorchScript fallback
  add({"ScoreSegModelCorruptThroughTheTorchScriptFallback",
       [](const CaseDir& c) {
         fs::copy_file(c.models + "/segmenter.pt", c.Path("seg.pt"));
         FlipMiddleByte(c.Path("seg.pt"));
       },
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--monitors", "seg", "--seg-model", c.Path("seg.pt"), "--out",
                     c.Path("s.csv")};
       },
       Expect::kRuntimeError, {"{DIR}/seg.pt", "not a whole TorchScript archive"}, "{DIR}/s.csv", "", 0, {}, nullptr,
       true});
  // ---------------------------------------------------------------- outputs that are not regular files; unwritable
  add({"ScoreOutputIsACharacterDevice",
       [](const CaseDir& c) {
         // A node of our own with /dev/null's numbers, never the system's: a regression must not replace that.
         if (mknod(c.Path("null.csv").c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) {
           WriteBytes(c.Path(".skip"), std::string("mknod (no CAP_MKNOD here?): ") + std::strerror(errno));
         }
       },
       score_to("{DIR}/null.csv"), Expect::kRuntimeError, {"--out", "{DIR}/null.csv", "character device"}, "", "", 0,
       {},
       [](const CaseDir& c) {
         struct stat st {};
         EXPECT_EQ(lstat(c.Path("null.csv").c_str(), &st), 0);
         EXPECT_TRUE(S_ISCHR(st.st_mode)) << "the device node was replaced";
       }});
  add({"ScoreOutputIsAFifo", [](const CaseDir& c) { ASSERT_EQ(mkfifo(c.Path("fifo.csv").c_str(), 0644), 0); },
       score_to("{DIR}/fifo.csv"), Expect::kRuntimeError, {"--out", "{DIR}/fifo.csv", "FIFO"}, "", "", 0, {},
       [](const CaseDir& c) {
         struct stat st {};
         EXPECT_EQ(lstat(c.Path("fifo.csv").c_str(), &st), 0);
         EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced";
       }});
  add({"ScoreOutputIsASymlinkToAnExistingFile",
       [](const CaseDir& c) {
         WriteBytes(c.Path("precious.csv"), "keep me\n");
         fs::create_symlink(c.Path("precious.csv"), c.Path("link.csv"));
       },
       score_to("{DIR}/link.csv"), Expect::kRuntimeError, {"--out", "{DIR}/link.csv", "symbolic link"}, "", "", 0, {},
       [](const CaseDir& c) {
         EXPECT_TRUE(fs::is_symlink(c.Path("link.csv")));
         EXPECT_EQ(Slurp(c.Path("precious.csv")), "keep me\n");
       }});
  add({"LossesOutputInAReadOnlyFolder",
       [](const CaseDir& c) {
         fs::create_directories(c.Path("ro"));
         WriteBytes(c.Path("ro/l.csv"), "old\n");
         chmod(c.Path("ro").c_str(), 0555);
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("ro/l.csv")}; },
       Expect::kRuntimeError, {"{DIR}/ro/l.csv", "Permission denied"}, "", "", 0, {0, true},
       [](const CaseDir& c) {
         EXPECT_EQ(Slurp(c.Path("ro/l.csv")), "old\n");
         chmod(c.Path("ro").c_str(), 0755);
       }});
  add({"ScoreOutputOnAFullDisk", [](const CaseDir& c) { WriteBytes(c.Path("s.csv"), "old\n"); },
       score_to("{DIR}/s.csv"), Expect::kRuntimeError, {"{DIR}/s.csv", "file-size limit"}, "", "", 0, {1024, false},
       [](const CaseDir& c) { EXPECT_EQ(Slurp(c.Path("s.csv")), "old\n") << "the previous output was destroyed"; }});
  // ---------------------------------------------------------------- broken output reported as written
  add({"WatchAnnotatedVideoOnAFullDisk", [](const CaseDir& c) { WatchInputs(c, 40); },
       [](const CaseDir& c) { return WatchArgs(c); }, Expect::kRuntimeError,
       {"{DIR}/out/annotated.avi", "frames written"}, "{DIR}/out/annotated.avi", "", 0, {64 * 1024, false}, nullptr,
       true});
  // ---------------------------------------------------------------- a model its own loader would refuse
  add({"TrainSegmenterOnASplitTooSmallToHoldOut", nullptr,
       [](const CaseDir& c) {
         return Args{"train-segmenter", "--data", c.split, "--heldout", "0.01", "--epochs", "1", "--out",
                     c.Path("seg.pt")};
       },
       Expect::kRuntimeError, {"dataset.npz", "too small to hold out a sequence", "--heldout"}, "{DIR}/seg.pt", "", 0,
       {}, nullptr, true});
  // ---------------------------------------------------------------- counts and sizes checked before allocating
  add({"MergeScoresHugeSampleCount",
       [](const CaseDir& c) {
         const RunResult r = RunCli({"--quiet", "score", "--data", c.split, "--monitors", "canny", "--shard", "0/1",
                                     "--out", c.Path("shard0.csv")},
                                    c.dir);
         if (r.code != 0) throw std::runtime_error(r.err);
         std::string text = Slurp(c.Path("shard0.csv"));
         const size_t at = text.find("\"samples\":");
         text.replace(at, text.find_first_of(",}", at) - at, "\"samples\":1000000000000000");
         WriteBytes(c.Path("shard0.csv"), text);
       },
       [](const CaseDir& c) { return Args{"merge-scores", "--out", c.Path("m.csv"), c.Path("shard0.csv")}; },
       Expect::kRuntimeError, {"1000000000000000 samples", "{DIR}/shard0.csv"}, "{DIR}/m.csv"});
  add({"ScoreRejectRulesBeyondTheSizeCap",
       [](const CaseDir& c) { WriteBytes(c.Path("rules.json"), RulesHead() + "[]" + std::string(5 << 20, ' ') + "}"); },
       score_rules, Expect::kRuntimeError, {"--reject", "{DIR}/rules.json", "bytes"}, "{DIR}/s.csv"});
  // ---------------------------------------------------------------- silent results, now said
  add({"ScoreEmptyRulesListWarns", [](const CaseDir& c) { WriteBytes(c.Path("rules.json"), RulesHead() + "[]}"); },
       score_rules, Expect::kSuccess, {"{DIR}/rules.json", "holds no rules"}, ""});
  add({"WatchTruncatedVideoSaysItEndedEarly",
       [](const CaseDir& c) {
         WatchInputs(c, 40);
         const std::string bytes = Slurp(c.Path("video.avi"));
         WriteBytes(c.Path("video.avi"), bytes.substr(0, bytes.size() / 2));
       },
       [](const CaseDir& c) { return WatchArgs(c, {"--no-video"}); }, Expect::kSuccess,
       {"{DIR}/video.avi", "ended after", "container says 40"}, "", "", 0, {}, nullptr, true});
  add({"WatchBoxesForFramesTheVideoDoesNotHave",
       [](const CaseDir& c) {
         WatchInputs(c, 10);
         WriteBytes(c.Path("boxes.txt"), MotBoxes(10) + "500,2,1,1,20,30,1,-1,-1,-1\n");
       },
       [](const CaseDir& c) { return WatchArgs(c, {"--no-video"}); }, Expect::kSuccess,
       {"{DIR}/boxes.txt", "frames 500 to 500", "beyond the video's 10 frames"}, "", "", 0, {}, nullptr, true});
  // ---------------------------------------------------------------- messages that quoted megabytes; --reject
  add({"ScoreRejectRulesWithAMegabyteValue",
       [](const CaseDir& c) {
         WriteBytes(c.Path("rules.json"), RulesHead() + "[{\"monitor\": \"canny\", \"max_badness\": \"" +
                                              std::string(1 << 20, 'h') + "\"}]}");
       },
       score_rules, Expect::kRuntimeError, {"{DIR}/rules.json", "rules[0].max_badness", "1048578 bytes"},
       "{DIR}/s.csv"});
  add({"WatchBoxesFieldWithNulBytes",
       [](const CaseDir& c) {
         WatchInputs(c, 10);
         WriteBytes(c.Path("boxes.txt"), "1,1,12" + std::string("\0\0", 2) + std::string(1 << 20, '7') + ",8,30,48,1\n");
       },
       [](const CaseDir& c) { return WatchArgs(c); }, Expect::kRuntimeError,
       {"--boxes", "{DIR}/boxes.txt", "field 3", "'12\\x00\\x00777"}, "{DIR}/out", "", 0, {}, nullptr, true});
  add({"WatchRejectForAMonitorThatIsNotRunning", [](const CaseDir& c) { WatchInputs(c, 10); },
       [](const CaseDir& c) { return WatchArgs(c, {"--reject", "atom=0.5"}); }, Expect::kRuntimeError,
       {"--reject", "'atom'", "running: canny, feature, time"}, "{DIR}/out", "", 0, {}, nullptr, true});
  add({"WatchFeatureLevelsAboveSixteen", [](const CaseDir& c) { WatchInputs(c, 10); },
       [](const CaseDir& c) { return WatchArgs(c, {"--feature-levels", "17"}); }, Expect::kUsageError,
       {"--feature-levels"}, "{DIR}/out", "", 0, {}, nullptr, true});
  // ---------------------------------------------------------------- late failures and leftovers
  add({"ScoreOutputFolderMissingFailsBeforeTheWork", nullptr, score_to("{DIR}/nope/s.csv"), Expect::kRuntimeError,
       {"--out", "{DIR}/nope/s.csv", "does not exist"}, "{DIR}/nope"});
  // score and watch build their suites with one library function: a learned monitor of another body model is
  // refused by both in the same words.
  add({"ScoreAtomOfAnotherBodyModelIsRefused", nullptr,
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--monitors", "canny", "--atom", c.models + "/probe_other_body.pt",
                     "--out", c.Path("s.csv")};
       },
       Expect::kRuntimeError,
       {"--atom", "probe_other_body.pt", "trained on meshes of 100 vertices, the data's body model"}, "{DIR}/s.csv",
       "", 0, {}, nullptr, true});
  add({"WatchAtomOfAnotherBodyModelIsRefusedAsScoreRefusesIt", [](const CaseDir& c) { WatchInputs(c, 4); },
       [](const CaseDir& c) { return WatchArgs(c, {"--atom", c.models + "/probe_other_body.pt"}); },
       Expect::kRuntimeError,
       {"--atom", "probe_other_body.pt", "trained on meshes of 100 vertices, the data's body model"}, "{DIR}/out",
       "", 0, {}, nullptr, true});
  add({"ExportOfATextFileNamesItNotAModel", [](const CaseDir& c) { WriteBytes(c.Path("notes.pt"), "not a model\n"); },
       [](const CaseDir& c) { return Args{"export", "--model", c.Path("notes.pt"), "--out", c.Path("x.onnx")}; },
       Expect::kRuntimeError, {"{DIR}/notes.pt", "not a posewatch model"}, "{DIR}/x.onnx", "", 0, {}, nullptr, true});
  add({"ExportOfAnUnknownFormatNamesIt", nullptr,
       [](const CaseDir& c) {
         return Args{"export", "--model", c.models + "/segmenter.pt", "--format", "tensorrt", "--out", c.Path("x.onnx")};
       },
       Expect::kRuntimeError, {"format", "'tensorrt'"}, "{DIR}/x.onnx", "", 0, {}, nullptr, true});
  add({"ExportVerifyWithoutDataFailsBeforeWriting", nullptr,
       [](const CaseDir& c) {
         return Args{"export", "--model", c.models + "/segmenter.pt", "--out", c.Path("x.onnx"), "--verify"};
       },
       Expect::kRuntimeError, {"--verify", "--data"}, "{DIR}/x.onnx", "", 0, {}, nullptr, true});
  add({"ExportOutputFolderMissingFailsBeforeTheWork", nullptr,
       [](const CaseDir& c) {
         return Args{"export", "--model", c.models + "/estimator.pt", "--out", c.Path("nope/x.onnx")};
       },
       Expect::kRuntimeError, {"{DIR}/nope/x.onnx", "does not exist"}, "{DIR}/nope", "", 0, {}, nullptr, true});
  add({"EstimateOutputFolderMissingFailsBeforeTheWork", nullptr,
       [](const CaseDir& c) {
         return Args{"estimate", "--model", c.models + "/estimator.pt", "--data", c.split, "--out",
                     c.Path("nope/p.npz")};
       },
       Expect::kRuntimeError, {"--out", "{DIR}/nope/p.npz", "does not exist"}, "{DIR}/nope", "", 0, {}, nullptr, true});
  add({"WatchFailingLateLeavesNoOutFolder", [](const CaseDir& c) { WatchInputs(c, 10); },
       [](const CaseDir& c) { return WatchArgs(c, {"--frames", "1000:2000"}); }, Expect::kRuntimeError,
       {"{DIR}/video.avi", "no frame in the range"}, "{DIR}/out", "", 0, {}, nullptr, true});
  add({"TrainEstimatorFailingCreatesNoParentsOfOut", nullptr,
       [](const CaseDir& c) {
         return Args{"train-estimator", "--data", c.Path("nope"), "--epochs", "1", "--out", c.Path("a/b/est.pt")};
       },
       Expect::kRuntimeError, {"--data", "{DIR}/nope"}, "{DIR}/a", "", 0, {}, nullptr, true});
  // ---------------------------------------------------------------- huge floats that were cast to integers
  add({"WatchBoxesWithACoordinateBeyondAnyImage",
       [](const CaseDir& c) {
         WatchInputs(c, 10);
         WriteBytes(c.Path("boxes.txt"), "1,1,1e300,8,30,48,1\n");
       },
       [](const CaseDir& c) { return WatchArgs(c); }, Expect::kRuntimeError,
       {"--boxes", "{DIR}/boxes.txt", "left: expected a value in [-1e6, 1e6] px"}, "{DIR}/out", "", 0, {}, nullptr,
       true});
  add({"WatchBoxesWithAFrameBeyondAnyVideo",
       [](const CaseDir& c) {
         WatchInputs(c, 10);
         WriteBytes(c.Path("boxes.txt"), "1e300,1,1,8,30,48,1\n");
       },
       [](const CaseDir& c) { return WatchArgs(c); }, Expect::kRuntimeError,
       {"--boxes", "{DIR}/boxes.txt", "frame: expected an integer in [1, 1e9]"}, "{DIR}/out", "", 0, {}, nullptr,
       true});
}

std::vector<Case> AllCases() {
  std::vector<Case> cases;
  const auto add = [&](Case c) { cases.push_back(std::move(c)); };
  // ---------------------------------------------------------------- controls: the unmodified copy works, so
  // that each bad case below fails because of its own change
  add({"ControlLosses", nullptr,
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; }, Expect::kSuccess,
       {}, ""});
  add({"ControlScore", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "feature,canny,time", "--out", c.Path("s.csv")}; },
       Expect::kSuccess, {}, ""});
  add({"ControlEvaluate", nullptr,
       [](const CaseDir& c) {
         return Args{"evaluate", "--data", c.split, "--scores", c.scores, "--losses", c.losses, "--bootstrap", "0",
                     "--out", c.Path("report")};
       },
       Expect::kSuccess, {}, ""});
  // ---------------------------------------------------------------- losses: archives
  add({"LossesMissingData", nullptr,
       [](const CaseDir& c) { return Args{"losses", "--data", c.Path("nope"), "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"{DIR}/nope"}, "{DIR}/l.csv"});
  add({"LossesEmptyDatasetNpz", [](const CaseDir& c) { WriteBytes(c.split + "/dataset.npz", ""); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"dataset.npz", "empty"}, "{DIR}/l.csv"});
  add({"LossesTruncatedDatasetNpz",
       [](const CaseDir& c) {
         const std::string p = c.split + "/dataset.npz";
         const std::string bytes = base::ReadFileToString(p).value();
         WriteBytes(p, bytes.substr(0, bytes.size() / 2));
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"dataset.npz"}, "{DIR}/l.csv"});
  add({"LossesGarbageDatasetNpz", [](const CaseDir& c) { WriteBytes(c.split + "/dataset.npz", std::string(4096, '\x5a')); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"dataset.npz", "zip"}, "{DIR}/l.csv"});
  add({"LossesCorruptMemberCrc",
       [](const CaseDir& c) {
         // Flip a byte inside the stored data of the last member: the CRC no longer matches.
         const std::string p = c.split + "/dataset.npz";
         std::string bytes = base::ReadFileToString(p).value();
         const size_t cd = bytes.rfind(std::string("PK\x01\x02", 4));
         bytes[cd - 40] = static_cast<char>(bytes[cd - 40] ^ 0x55);
         WriteBytes(p, bytes);
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"dataset.npz"}, "{DIR}/l.csv"});
  add({"LossesOverflowingShapeInDataset",
       [](const CaseDir& c) { ReplaceMember(c.split + "/dataset.npz", "S", io::testing::RawNpy(kEvilHeader)); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"dataset.npz", "'S'", "overflows"}, "{DIR}/l.csv"});
  add({"LossesHugeShapeHeaderInPredictions",
       [](const CaseDir& c) {
         // 10^12 x 6890 x 3 float32: a 82 TB claim that must be refused before any allocation.
         ReplaceMember(c.split + "/predictions.npz", "pred_vertices",
                       io::testing::RawNpy("{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000000, 6890, 3), }"));
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"predictions.npz", "pred_vertices"}, "{DIR}/l.csv"});
  add({"LossesShapeClaimBeyondTheBytes",
       [](const CaseDir& c) {
         ReplaceMember(c.split + "/predictions.npz", "pred_camera",
                       io::testing::RawNpy("{'descr': '<f4', 'fortran_order': False, 'shape': (100000000, 3), }",
                                       std::string(72, '\0')));
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"predictions.npz", "pred_camera", "truncated"}, "{DIR}/l.csv"});
  add({"LossesPickledObjectMember",
       [](const CaseDir& c) {
         ReplaceMember(c.split + "/predictions.npz", "pred_camera",
                       io::testing::RawNpy("{'descr': '|O', 'fortran_order': False, 'shape': (6, 3), }", "\x80\x02."));
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"predictions.npz", "pred_camera", "object"}, "{DIR}/l.csv"});
  add({"LossesWrongPredictionCount",
       [](const CaseDir& c) {
         const float cam[6] = {1, 0, 0, 1, 0, 0};
         ReplaceMember(c.split + "/predictions.npz", "pred_camera", io::SerializeNpy(io::NpyArray::FromFloat32({2, 3}, cam)));
       },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"predictions.npz", "pred_camera"}, "{DIR}/l.csv"});
  add({"LossesCorruptGtMask", [](const CaseDir& c) { WriteBytes(c.FirstMask(), "\x89PNG\r\n\x1a\n garbage"); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"masks/"}, "{DIR}/l.csv"});
  add({"LossesGtMaskOfTheWrongSize",
       [](const CaseDir& c) { cv::imwrite(c.FirstMask(), cv::Mat(1, 1, CV_8UC1, cv::Scalar(255))); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"masks/", "mask is 1x1, expected the size of its image"}, "{DIR}/l.csv"});
  add({"LossesOutputIsADirectory", [](const CaseDir& c) { fs::create_directories(c.Path("outdir.csv")); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("outdir.csv")}; },
       Expect::kRuntimeError, {"{DIR}/outdir.csv"}, ""});
  add({"LossesOutputUnderARegularFile", [](const CaseDir& c) { WriteBytes(c.Path("file"), "x"); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--out", c.Path("file/l.csv")}; },
       Expect::kRuntimeError, {"{DIR}/file/l.csv"}, ""});
  // ---------------------------------------------------------------- losses: dataset descriptions
  add({"LossesGarbageJson", [](const CaseDir& c) { WriteBytes(c.Path("d.json"), "{\"dataset\": [1, 2,"); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.Path("d.json"), "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"{DIR}/d.json"}, "{DIR}/l.csv"});
  add({"LossesJsonWrongType", [](const CaseDir& c) { WriteBytes(c.Path("d.json"), "{\"dataset\": 42}"); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.Path("d.json"), "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"{DIR}/d.json", "dataset"}, "{DIR}/l.csv"});
  add({"LossesJsonNamesMissingFiles",
       [](const CaseDir& c) { WriteBytes(c.Path("d.json"), "{\"dataset\": \"absent.npz\", \"predictions\": \"p.npz\"}"); },
       [](const CaseDir& c) { return Args{"losses", "--data", c.Path("d.json"), "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"absent.npz"}, "{DIR}/l.csv"});
  add({"LossesGarbageBodyModel", [](const CaseDir& c) { WriteBytes(c.Path("body.npz"), std::string(100, '\x01')); },
       [](const CaseDir& c) {
         return Args{"losses", "--data", c.split, "--body-model", c.Path("body.npz"), "--out", c.Path("l.csv")};
       },
       Expect::kRuntimeError, {"{DIR}/body.npz"}, "{DIR}/l.csv"});
  add({"LossesUnknownMeshSource", nullptr,
       [](const CaseDir& c) { return Args{"losses", "--data", c.split, "--mesh", "best", "--out", c.Path("l.csv")}; },
       Expect::kRuntimeError, {"best"}, "{DIR}/l.csv"});
  // ---------------------------------------------------------------- score
  add({"ScoreMissingImage", [](const CaseDir& c) { fs::remove(c.FirstImage()); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"images/", "missing"}, "{DIR}/s.csv"});
  add({"ScoreCorruptImage", [](const CaseDir& c) { WriteBytes(c.FirstImage(), "\x89PNG\r\n\x1a\nnot really"); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"images/"}, "{DIR}/s.csv"});
  add({"ScoreEmptyImage", [](const CaseDir& c) { WriteBytes(c.FirstImage(), ""); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"images/"}, "{DIR}/s.csv"});
  add({"ScoreNanCameraIsAnInvalidRow",
       [](const CaseDir& c) { SetFloat(c.split + "/predictions.npz", "pred_camera", 0, std::nanf("")); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "feature,canny", "--out", c.Path("s.csv")}; },
       Expect::kInvalidRow, {}, "{DIR}/s.csv", "canny_valid", 0});
  add({"ScoreInfiniteCameraIsAnInvalidRow",
       [](const CaseDir& c) { SetFloat(c.split + "/predictions.npz", "pred_camera", 3 * 2 + 1, INFINITY); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "canny", "--out", c.Path("s.csv")}; },
       Expect::kInvalidRow, {}, "{DIR}/s.csv", "canny_valid", 2});
  add({"ScoreNegativeCameraScaleIsAnInvalidRow",
       [](const CaseDir& c) { SetFloat(c.split + "/predictions.npz", "pred_camera", 3 * 1, -0.9f); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "canny", "--out", c.Path("s.csv")}; },
       Expect::kInvalidRow, {}, "{DIR}/s.csv", "canny_valid", 1});
  add({"ScoreNanVerticesAreAnInvalidRow",
       [](const CaseDir& c) { SetFloat(c.split + "/predictions.npz", "pred_vertices", 5, std::nanf("")); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "feature,canny,time", "--out", c.Path("s.csv")}; },
       Expect::kInvalidRow, {}, "{DIR}/s.csv", "time_valid", 0});
  add({"ScorePredictionsFolderMissingABatch",
       [](const CaseDir& c) {
         // A folder of per-batch files whose second batch is missing: 3 rows for a 10-sample split.
         auto npz = io::NpzReader::Open(c.split + "/predictions.npz");
         io::NpzWriter w;
         for (const std::string& k : npz->keys()) {
           io::NpyArray a = npz->Read(k).value();
           std::vector<int64_t> shape = a.shape();
           shape[0] = 3;
           io::NpyArray half(a.dtype(), shape);
           std::memcpy(half.mutable_data(), a.data(), static_cast<size_t>(half.num_bytes()));
           w.Add(k, std::move(half));
         }
         fs::create_directories(c.Path("preds"));
         (void)w.Write(c.Path("preds/batch_0.npz"));
         fs::remove(c.split + "/predictions.npz");
       },
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--predictions", c.Path("preds"), "--out", c.Path("s.csv")};
       },
       Expect::kRuntimeError, {"{DIR}/preds"}, "{DIR}/s.csv"});
  add({"ScoreEmptyPredictionsFolder", [](const CaseDir& c) { fs::create_directories(c.Path("preds")); },
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--predictions", c.Path("preds"), "--out", c.Path("s.csv")};
       },
       Expect::kRuntimeError, {"{DIR}/preds", "no .npz"}, "{DIR}/s.csv"});
  add({"ScoreGarbageBatchInPredictionsFolder",
       [](const CaseDir& c) {
         fs::create_directories(c.Path("preds"));
         fs::copy_file(c.split + "/predictions.npz", c.Path("preds/batch_0.npz"));
         WriteBytes(c.Path("preds/batch_1.npz"), "PK\x03\x04 truncated");
       },
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--predictions", c.Path("preds"), "--out", c.Path("s.csv")};
       },
       Expect::kRuntimeError, {"batch_1.npz"}, "{DIR}/s.csv"});
  add({"ScoreUnknownMonitor", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "feature,bogus", "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"bogus"}, "{DIR}/s.csv"});
  add({"ScoreMonitorListedTwice", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "time,time", "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"--monitors", "time"}, "{DIR}/s.csv"});
  add({"ScoreSegWithoutMasks", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--monitors", "seg", "--out", c.Path("s.csv")}; },
       Expect::kRuntimeError, {"--seg-masks"}, "{DIR}/s.csv"});
  add({"ScoreSegMasksOfTheWrongSize",
       [](const CaseDir& c) {
         const uint8_t one = 255;
         io::NpzWriter w;
         w.Add("masks", io::NpyArray::FromUInt8({1, 1, 1}, &one));
         (void)w.Write(c.Path("masks.npz"));
       },
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--monitors", "seg,time", "--seg-masks", c.Path("masks.npz"), "--out",
                     c.Path("s.csv")};
       },
       // A monitor facing an unusable mask judges nothing (documented: valid = 0 and a reason, logged per monitor).
       Expect::kInvalidRow, {"{DIR}/masks.npz", "mask is 1x1, expected the image's size"}, "{DIR}/s.csv", "seg_valid", 0});
  add({"ScoreTimeHistoryZero", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--time-history", "0", "--out", c.Path("s.csv")}; },
       Expect::kUsageError, {"--time-history"}, "{DIR}/s.csv"});
  add({"ScoreTimeHistoryAbsurd", nullptr,
       [](const CaseDir& c) {
         return Args{"score", "--data", c.split, "--time-history", "99999999999999999999", "--out", c.Path("s.csv")};
       },
       Expect::kUsageError, {"--time-history"}, "{DIR}/s.csv"});
  add({"ScoreFeatureLevelsZero", nullptr,
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--feature-levels", "0", "--out", c.Path("s.csv")}; },
       Expect::kUsageError, {"--feature-levels"}, "{DIR}/s.csv"});
  add({"ScoreNegativeThreads", nullptr,
       [](const CaseDir& c) { return Args{"--threads", "-3", "score", "--data", c.split, "--out", c.Path("s.csv")}; },
       Expect::kUsageError, {"--threads"}, "{DIR}/s.csv"});
  add({"ScoreOutputIsADirectory", [](const CaseDir& c) { fs::create_directories(c.Path("outdir.csv")); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--out", c.Path("outdir.csv")}; },
       Expect::kRuntimeError, {"{DIR}/outdir.csv"}, ""});
  add({"ScoreOutputUnderARegularFile", [](const CaseDir& c) { WriteBytes(c.Path("file"), "x"); },
       [](const CaseDir& c) { return Args{"score", "--data", c.split, "--out", c.Path("file/s.csv")}; },
       Expect::kRuntimeError, {"{DIR}/file/s.csv"}, ""});
  // ---------------------------------------------------------------- evaluate: score CSVs
  const auto eval_args = [](const CaseDir& c) {
    return Args{"evaluate", "--data", c.split, "--scores", c.scores, "--losses", c.losses, "--bootstrap", "0",
                "--out", c.Path("report")};
  };
  add({"EvaluateScoresWithABadCell",
       [](const CaseDir& c) {
         io::CsvTable t = io::ReadCsv(c.scores).value();
         std::string text = io::SerializeCsv(t);
         const size_t line = text.find('\n', text.find('\n') + 1);  // end of the first data row
         text.insert(line, "x");  // "...,0.123x": the last cell of row 1 is no number
         WriteBytes(c.scores, text);
       },
       eval_args, Expect::kRuntimeError, {"scores.csv", "row 1"}, "{DIR}/report/results.json"});
  add({"EvaluateScoresMissingTheIndexColumn",
       [](const CaseDir& c) {
         std::string text = base::ReadFileToString(c.scores).value();
         text.replace(0, 5, "indx");
         WriteBytes(c.scores, text);
       },
       eval_args, Expect::kRuntimeError, {"scores.csv", "index"}, "{DIR}/report/results.json"});
  add({"EvaluateScoresWithoutMonitorColumns",
       [](const CaseDir& c) {
         std::string text = "index\n";
         for (int i = 0; i < kSamples; ++i) text += std::to_string(i) + "\n";
         WriteBytes(c.scores, text);
       },
       eval_args, Expect::kRuntimeError, {"scores.csv"}, "{DIR}/report/results.json"});
  add({"EvaluateEmptyScores", [](const CaseDir& c) { WriteBytes(c.scores, ""); }, eval_args,
       Expect::kRuntimeError, {"scores.csv"}, "{DIR}/report/results.json"});
  add({"EvaluateUnterminatedQuoteInScores",
       [](const CaseDir& c) { WriteBytes(c.scores, base::ReadFileToString(c.scores).value() + "\"7,1,2\n"); },
       eval_args, Expect::kRuntimeError, {"scores.csv"}, "{DIR}/report/results.json"});
  add({"EvaluateScoresWithTooFewRows",
       [](const CaseDir& c) {
         std::string text = base::ReadFileToString(c.scores).value();
         text.resize(text.rfind('\n', text.size() - 2) + 1);  // drop the last row
         WriteBytes(c.scores, text);
       },
       eval_args, Expect::kRuntimeError, {"scores.csv"}, "{DIR}/report/results.json"});
  add({"EvaluateBinaryGarbageScores", [](const CaseDir& c) { WriteBytes(c.scores, std::string("\xff\xfe\0\x01\"\r", 6)); },
       eval_args, Expect::kRuntimeError, {"scores.csv"}, "{DIR}/report/results.json"});
  add({"EvaluateLossesWithABadCell",
       [](const CaseDir& c) {
         std::string text = base::ReadFileToString(c.losses).value();
         text.insert(text.find(',', text.find('\n')) + 1, "zz");  // the first row's mask_iou cell
         WriteBytes(c.losses, text);
       },
       eval_args, Expect::kRuntimeError, {"losses.csv", "mask_iou"}, "{DIR}/report/results.json"});
  add({"EvaluateRejectFractionAbsurd", nullptr,
       [](const CaseDir& c) {
         return Args{"evaluate", "--data", c.split, "--scores", c.scores, "--reject-fraction", "5", "--out", c.Path("report")};
       },
       Expect::kUsageError, {"--reject-fraction"}, "{DIR}/report"});
  add({"EvaluateNegativeBootstrap", nullptr,
       [](const CaseDir& c) {
         return Args{"evaluate", "--data", c.split, "--scores", c.scores, "--bootstrap", "-1", "--out", c.Path("report")};
       },
       Expect::kUsageError, {"--bootstrap"}, "{DIR}/report"});
  add({"EvaluateUnknownInvalidPolicy", nullptr,
       [](const CaseDir& c) {
         return Args{"evaluate", "--data", c.split, "--scores", c.scores, "--invalid", "random", "--bootstrap", "0",
                     "--out", c.Path("report")};
       },
       Expect::kRuntimeError, {"random"}, "{DIR}/report/results.json"});
  add({"EvaluateOutputIsARegularFile", [](const CaseDir& c) { WriteBytes(c.Path("report"), "x"); }, eval_args,
       Expect::kRuntimeError, {"{DIR}/report"}, ""});
  // ---------------------------------------------------------------- body
  add({"BodyForwardGarbageParams", [](const CaseDir& c) { WriteBytes(c.Path("p.npz"), std::string(64, '\0')); },
       [](const CaseDir& c) { return Args{"body", "forward", "--params", c.Path("p.npz"), "--out", c.Path("o.npz")}; },
       Expect::kRuntimeError, {"{DIR}/p.npz"}, "{DIR}/o.npz"});
  add({"BodyForwardOverflowingShapeParams",
       [](const CaseDir& c) { WriteBytes(c.Path("p.npz"), io::testing::RawStoredZip({{"pose.npy", io::testing::RawNpy(kEvilHeader)}})); },
       [](const CaseDir& c) { return Args{"body", "forward", "--params", c.Path("p.npz"), "--out", c.Path("o.npz")}; },
       Expect::kRuntimeError, {"{DIR}/p.npz", "pose"}, "{DIR}/o.npz"});
  add({"BodyForwardWrongPoseShape",
       [](const CaseDir& c) {
         const float pose[5] = {0, 0, 0, 0, 0};
         io::NpzWriter w;
         w.Add("pose", io::NpyArray::FromFloat32({1, 5}, pose));
         (void)w.Write(c.Path("p.npz"));
       },
       [](const CaseDir& c) { return Args{"body", "forward", "--params", c.Path("p.npz"), "--out", c.Path("o.npz")}; },
       Expect::kRuntimeError, {"{DIR}/p.npz", "pose"}, "{DIR}/o.npz"});
  add({"BodyForwardNanPoseIsAnErrorOrFiniteOutput",
       [](const CaseDir& c) {
         std::vector<float> pose(72, 0.f);
         pose[3] = std::nanf("");
         io::NpzWriter w;
         w.Add("pose", io::NpyArray::FromFloat32({1, 72}, pose.data()));
         (void)w.Write(c.Path("p.npz"));
       },
       [](const CaseDir& c) { return Args{"body", "forward", "--params", c.Path("p.npz"), "--out", c.Path("o.npz")}; },
       Expect::kRuntimeError, {"{DIR}/p.npz", "pose"}, "{DIR}/o.npz"});
  add({"BodyInfoTruncatedModel",
       [](const CaseDir& c) {
         const RunResult r = RunCli({"body", "export-builtin", "--out", c.Path("m.npz")}, c.dir);
         if (r.code != 0) throw std::runtime_error(r.err);
         const std::string bytes = base::ReadFileToString(c.Path("m.npz")).value();
         WriteBytes(c.Path("m.npz"), bytes.substr(0, bytes.size() - 1000));
       },
       [](const CaseDir& c) { return Args{"body", "info", "--model", c.Path("m.npz")}; }, Expect::kRuntimeError,
       {"{DIR}/m.npz"}, ""});
  add({"BodyInfoEmptyModel", [](const CaseDir& c) { WriteBytes(c.Path("m.npz"), ""); },
       [](const CaseDir& c) { return Args{"body", "info", "--model", c.Path("m.npz")}; }, Expect::kRuntimeError,
       {"{DIR}/m.npz", "empty"}, ""});
  add({"BodyExportToADirectory", [](const CaseDir& c) { fs::create_directories(c.Path("m.npz")); },
       [](const CaseDir& c) { return Args{"body", "export-builtin", "--out", c.Path("m.npz")}; }, Expect::kRuntimeError,
       {"{DIR}/m.npz"}, ""});
  add({"BodyRenderSheetAbsurdCellWidth", nullptr,
       [](const CaseDir& c) { return Args{"body", "render-sheet", "--cell-width", "-5", "--out", c.Path("s.png")}; },
       Expect::kUsageError, {"--cell-width"}, "{DIR}/s.png"});
  // ---------------------------------------------------------------- synth
  add({"SynthZeroSequences", nullptr,
       [](const CaseDir& c) { return Args{"synth", "--domain", "studio", "--sequences", "0", "--frames", "2", "--out", c.Path("o")}; },
       Expect::kUsageError, {"--sequences"}, "{DIR}/o"});
  add({"SynthAbsurdImageWidth", nullptr,
       [](const CaseDir& c) {
         return Args{"synth", "--domain", "studio", "--sequences", "1", "--frames", "1", "--image-width", "1000000",
                     "--out", c.Path("o")};
       },
       Expect::kUsageError, {"--image-width"}, "{DIR}/o"});
  add({"SynthUnknownSimOption", nullptr,
       [](const CaseDir& c) {
         return Args{"synth", "--domain", "studio", "--sequences", "1", "--frames", "1", "--procedural-backgrounds",
                     "--sim-option", "no_such_knob=3", "--out", c.Path("o")};
       },
       Expect::kRuntimeError, {"no_such_knob"}, "{DIR}/o/dataset.npz"});
  add({"SynthGarbageBodyModel", [](const CaseDir& c) { WriteBytes(c.Path("b.npz"), "PK\x05\x06"); },
       [](const CaseDir& c) {
         return Args{"synth", "--domain", "studio", "--sequences", "1", "--frames", "1", "--procedural-backgrounds",
                     "--body-model", c.Path("b.npz"), "--out", c.Path("o")};
       },
       Expect::kRuntimeError, {"{DIR}/b.npz"}, "{DIR}/o"});
  add({"SynthOutputIsARegularFile", [](const CaseDir& c) { WriteBytes(c.Path("o"), "x"); },
       [](const CaseDir& c) {
         return Args{"synth", "--domain", "studio", "--sequences", "1", "--frames", "1", "--procedural-backgrounds",
                     "--out", c.Path("o")};
       },
       Expect::kRuntimeError, {"{DIR}/o"}, ""});
  add({"SynthPreviewOfANonSplit", [](const CaseDir& c) { fs::create_directories(c.Path("empty")); },
       [](const CaseDir& c) { return Args{"synth", "--preview", c.Path("empty"), "--out", c.Path("sheet.png")}; },
       Expect::kRuntimeError, {"{DIR}/empty"}, "{DIR}/sheet.png"});
  add({"SynthStatsOfAMissingSplit", nullptr,
       [](const CaseDir& c) { return Args{"synth", "--stats", c.Path("nope"), "--out", c.Path("h.png")}; },
       Expect::kRuntimeError, {"{DIR}/nope"}, "{DIR}/h.png"});
  // ---------------------------------------------------------------- demo
  add({"DemoUnknownPreset", nullptr,
       [](const CaseDir& c) { return Args{"demo", "--preset", "huge", "--out", c.Path("demo")}; }, Expect::kUsageError,
       {"--preset"}, "{DIR}/demo"});
  AddReliabilityCases(add);
  return cases;
}

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class BadInput : public ::testing::TestWithParam<Case> {};

TEST_P(BadInput, AnswersCleanlyNamingTheCulprit) {
  const Case& k = GetParam();
  CaseDir c;
  c.dir = Root() + "/" + k.name;
  fs::remove_all(c.dir);
  fs::create_directories(c.dir);
  c.split = c.dir + "/split";
  c.scores = c.dir + "/scores.csv";
  c.losses = c.dir + "/losses.csv";
  fs::copy(BaseSplit() + "/split", c.split, fs::copy_options::recursive);
  fs::copy_file(BaseSplit() + "/scores.csv", c.scores);
  fs::copy_file(BaseSplit() + "/losses.csv", c.losses);
  c.models = BaseSplit() + "/models";
  if (k.needs_models && !fs::exists(c.models + "/estimator.pt")) {
    fs::remove_all(c.dir);
    GTEST_SKIP() << "needs the network files of a LibTorch build (bad_input_models)";
  }
  if (k.setup) k.setup(c);
  if (fs::exists(c.Path(".skip"))) {
    const std::string why = Slurp(c.Path(".skip"));
    fs::remove_all(c.dir);
    GTEST_SKIP() << why;
  }

  const RunResult r = RunCli(k.args(c), c.dir, k.limits);
  ASSERT_FALSE(r.timed_out) << k.name << ": no answer within " << kTimeoutSeconds << " s";
  ASSERT_EQ(r.signal, 0) << k.name << ": killed by signal " << r.signal << " (" << strsignal(r.signal)
                         << ")\nstderr:\n" << r.err;
  EXPECT_EQ(r.err.find("unexpected exception"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("INTERNAL"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("AddressSanitizer"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("runtime error:"), std::string::npos) << r.err;  // UBSan
  {
    std::istringstream lines(r.err);
    for (std::string line; std::getline(lines, line);) {
      EXPECT_LT(line.size(), kMaxMessageBytes) << "a message of " << line.size() << " bytes: " << line.substr(0, 200);
    }
  }
  switch (k.expect) {
    case Expect::kRuntimeError: EXPECT_EQ(r.code, 1) << r.err; break;
    case Expect::kUsageError: EXPECT_EQ(r.code, 2) << r.err; break;
    case Expect::kInvalidRow:
    case Expect::kSuccess: EXPECT_EQ(r.code, 0) << r.err; break;
  }
  for (const std::string& word : k.mentions) {
    EXPECT_NE(r.err.find(Expand(word, c)), std::string::npos) << "stderr does not mention '" << Expand(word, c)
                                                              << "':\n" << r.err;
  }
  if (k.expect == Expect::kInvalidRow) {
    auto table = io::ReadCsv(Expand(k.output, c));
    ASSERT_TRUE(table.ok()) << table.status().ToString();
    auto valid = table->GetColumn(k.invalid_column);
    ASSERT_TRUE(valid.ok()) << valid.status().ToString();
    EXPECT_EQ(valid->at(static_cast<size_t>(k.invalid_row)), "0") << k.invalid_column;
    const std::string badness = k.invalid_column.substr(0, k.invalid_column.size() - 6) + "_badness";
    EXPECT_EQ(table->GetColumn(badness)->at(static_cast<size_t>(k.invalid_row)), "") << badness << " must be NaN";
    // The run carried on: other rows or other monitors still carry verdicts.
    int64_t valid_cells = 0;
    for (const std::string& col : table->columns()) {
      if (col.size() < 6 || col.compare(col.size() - 6, 6, "_valid") != 0) continue;
      const std::vector<std::string> cells = table->GetColumn(col).value();
      for (const std::string& v : cells) valid_cells += v == "1";
    }
    EXPECT_GT(valid_cells, 0);
  } else if (!k.output.empty()) {
    EXPECT_FALSE(fs::exists(Expand(k.output, c))) << "a failed run left " << Expand(k.output, c);
  }
  if (k.check) k.check(c);
  // No stray temporary files of the atomic writers beside the outputs.
  for (const auto& e : fs::recursive_directory_iterator(c.dir)) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.find(".tmp"), std::string::npos) << "temporary file left: " << e.path().string();
  }
  fs::remove_all(c.dir);
}

std::string CaseName(const ::testing::TestParamInfo<Case>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(Cli, BadInput, ::testing::ValuesIn(AllCases()), CaseName);

}  // namespace
}  // namespace posewatch::cli
