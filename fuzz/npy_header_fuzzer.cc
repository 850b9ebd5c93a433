// Fuzzes the .npy header dict parser (ParseHeaderDict, ParseDescr, PayloadBytes) on raw header text.
// Properties: no exception, no UB; a parsed header that fits the limits formats back (FormatNpyPrefix) to a
// header that parses to the same dtype and shape; PayloadBytes is a Status for every parsed shape.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "io/npy_header.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  io::NpyLimits limits;
  base::StatusOr<io::internal::NpyHeader> header = io::internal::ParseHeaderDict(text, "fuzz.npy", limits);
  if (!header.ok()) return 0;
  base::StatusOr<int64_t> bytes =
      io::internal::PayloadBytes(header->shape, header->descr.item_size, "fuzz.npy", limits);
  if (!bytes.ok()) return 0;
  // Round trip through the writer's prefix (C order, little-endian, the same dtype).
  const std::string prefix = io::internal::FormatNpyPrefix(header->descr.dtype, header->descr.item_size, header->shape);
  const size_t fixed = prefix[6] == 1 ? 10 : 12;
  base::StatusOr<io::internal::NpyHeader> back =
      io::internal::ParseHeaderDict(std::string_view(prefix).substr(fixed), "prefix", limits);
  FUZZ_CHECK(back.ok(), back.status().ToString());
  FUZZ_CHECK(back->shape == header->shape, "shape changed in the round trip");
  FUZZ_CHECK(back->descr.dtype == header->descr.dtype && back->descr.item_size == header->descr.item_size,
             "dtype changed in the round trip");
  FUZZ_CHECK(!back->fortran_order, "FormatNpyPrefix wrote Fortran order");
  return 0;
}
