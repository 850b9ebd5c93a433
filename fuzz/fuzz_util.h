// fuzz/fuzz_util.h — shared helpers of the libFuzzer harnesses.
//
// Each harness is one LLVMFuzzerTestOneInput over a parser of outside input. Harnesses check properties, not only
// crashes: FUZZ_CHECK aborts (a libFuzzer "crash" with the input saved) when a property fails, e.g. the memory
// and file parsers disagree, or a write -> read round trip changes a value. A Status error is a normal outcome;
// an exception escaping a function whose contract says Status is a failure (libFuzzer reports the uncaught
// exception as a crash because harnesses do not catch it).
//
// Files: each process works in its own folder under $TMPDIR (removed at a normal exit; a crash or a kill leaves
// it, so scripts/run-fuzz.sh gives each run a TMPDIR of its own and removes it); ScratchDir() also holds a tiny
// valid dataset (6 samples, a 50-vertex body model) for the harnesses that need one around the fuzzed file.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#define FUZZ_CHECK(cond, what)                                                                        \
  do {                                                                                                \
    if (!(cond)) {                                                                                    \
      std::fprintf(stderr, "FUZZ_CHECK failed at %s:%d: %s\n  %s\n", __FILE__, __LINE__, #cond,     \
                   std::string(what).c_str());                                                        \
      std::abort();                                                                                   \
    }                                                                                                 \
  } while (0)

namespace posewatch::fuzz {

/// The bound every error message must stay under, whatever the input quotes (the CLI bad-input suite's too).
inline constexpr size_t kMaxMessageBytes = 4096;

/// This process's scratch folder, created on first use and removed when the process exits normally.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const std::filesystem::path p =
        std::filesystem::temp_directory_path() / ("posewatch_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                      ("posewatch_fuzz_" + std::to_string(::getpid())),
                                  ec);
    });
    return p.string();
  }();
  return dir;
}

/// Writes `bytes` to ScratchDir()/name and returns the path.
inline std::string WriteScratch(const std::string& name, std::string_view bytes) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

/// Splits `data` at the separator "\n--8<--\n" into at most `max_parts` parts (the last takes the rest): lets one
/// fuzz input describe several files (the batches of a predictions folder).
inline std::vector<std::string_view> SplitParts(std::string_view data, size_t max_parts) {
  static constexpr std::string_view kSep = "\n--8<--\n";
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < max_parts) {
    const size_t p = data.find(kSep);
    if (p == std::string_view::npos) break;
    parts.push_back(data.substr(0, p));
    data.remove_prefix(p + kSep.size());
  }
  parts.push_back(data);
  return parts;
}

}  // namespace posewatch::fuzz
