// Fuzzes .npz archives (stored and deflate-compressed members, the zip directory, member limits):
// NpzReader::Open then Read of every member (at most 64 members; members are capped at 64 MiB).
// Properties: no crash, no exception; each member read twice gives the same result (no state left behind);
// the readable members written back with NpzWriter, stored and compressed, read back identical.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "posewatch/io/npy.h"

using namespace posewatch;

namespace {

bool SameArray(const io::NpyArray& a, const io::NpyArray& b) {
  return a.dtype() == b.dtype() && a.shape() == b.shape() && a.item_size() == b.item_size() &&
         a.num_bytes() == b.num_bytes() &&
         (a.num_bytes() == 0 || std::memcmp(a.data(), b.data(), static_cast<size_t>(a.num_bytes())) == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::WriteScratch("input.npz", std::string_view(reinterpret_cast<const char*>(data), size));
  io::NpyLimits limits;
  limits.max_bytes = int64_t{64} << 20;
  base::StatusOr<io::NpzReader> npz = io::NpzReader::Open(path, limits);
  if (!npz.ok()) return 0;
  io::NpzWriter writer;
  std::vector<std::pair<std::string, io::NpyArray>> good;
  size_t tried = 0;
  for (const std::string& key : npz->keys()) {
    if (++tried > 64) break;
    base::StatusOr<io::NpyArray> a = npz->Read(key);
    base::StatusOr<io::NpyArray> again = npz->Read(key);
    FUZZ_CHECK(a.status().code() == again.status().code(), "two reads of '" + key + "' disagree");
    if (!a.ok()) continue;
    FUZZ_CHECK(SameArray(*a, *again), "two reads of '" + key + "' gave different arrays");
    if (key.empty() || key.find('/') != std::string::npos || key.find('\0') != std::string::npos ||
        writer.Has(key)) {
      continue;  // keys the writer refuses
    }
    writer.Add(key, *a);
    good.emplace_back(key, std::move(a).value());
  }
  if (good.empty()) return 0;
  for (bool compressed : {false, true}) {
    base::StatusOr<std::string> bytes = writer.Serialize(compressed);
    FUZZ_CHECK(bytes.ok(), bytes.status().ToString());
    const std::string out = fuzz::WriteScratch("roundtrip.npz", *bytes);
    base::StatusOr<io::NpzReader> back = io::NpzReader::Open(out, limits);
    FUZZ_CHECK(back.ok(), back.status().ToString());
    for (const auto& [key, array] : good) {
      base::StatusOr<io::NpyArray> b = back->Read(key);
      FUZZ_CHECK(b.ok(), "round trip of '" + key + "': " + b.status().ToString());
      FUZZ_CHECK(SameArray(array, *b), "round trip changed '" + key + "'");
    }
  }
  return 0;
}
