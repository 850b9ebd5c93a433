// Fuzzes whole .npy files: ParseNpy (memory) and ReadNpy (file) on the same bytes.
// Properties: both give the same status code and, when they succeed, the same dtype, shape and bytes; a parsed
// array serialises (SerializeNpy) to bytes that parse back to the same dtype, shape and bytes; the typed
// conversions never throw.
#include <cstdint>
#include <cstring>
#include <string>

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
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  io::NpyLimits limits;
  limits.max_bytes = int64_t{64} << 20;  // keep the fuzzer's memory bounded; the limit logic is the same
  base::StatusOr<io::NpyArray> mem = io::ParseNpy(bytes, "fuzz.npy", limits);
  const std::string path = fuzz::WriteScratch("input.npy", bytes);
  base::StatusOr<io::NpyArray> file = io::ReadNpy(path, limits);
  FUZZ_CHECK(mem.status().code() == file.status().code(),
             "memory: " + mem.status().ToString() + " / file: " + file.status().ToString());
  if (!mem.ok()) return 0;
  FUZZ_CHECK(SameArray(*mem, *file), "memory and file parse disagree");
  const std::string written = io::SerializeNpy(*mem);
  base::StatusOr<io::NpyArray> back = io::ParseNpy(written, "roundtrip.npy", limits);
  FUZZ_CHECK(back.ok(), back.status().ToString());
  FUZZ_CHECK(SameArray(*mem, *back), "write -> read changed the array");
  if (io::IsNumeric(mem->dtype())) {
    (void)mem->ToFloat32();
    (void)mem->ToFloat64();
    (void)mem->ToInt64();
  } else {
    base::StatusOr<std::vector<std::string>> strings = mem->ToStrings();
    if (strings.ok() && mem->ndim() == 1) {
      // Strings written back (same kind) read back as the same strings.
      const io::NpyArray again = io::NpyArray::FromStrings(*strings, mem->dtype() == io::DType::kUnicode);
      FUZZ_CHECK(again.ToStrings().value() == *strings, "FromStrings -> ToStrings changed a value");
    }
  }
  return 0;
}
