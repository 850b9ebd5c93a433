#include "io/npy_reader.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "io/npy_header.h"
#include "io/text_codec.h"

namespace posewatch::io::internal {
namespace {

using base::DataLossError;
using base::OutOfRangeError;
using base::Status;
using base::StatusOr;
using base::UnimplementedError;

std::string HexBytes(const uint8_t* p, size_t n) {
  std::string out;
  char buf[4];
  for (size_t i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof(buf), "%s%02x", i == 0 ? "" : " ", p[i]);
    out += buf;
  }
  return out;
}

template <int N>
void SwapEach(uint8_t* data, int64_t count) {
  for (int64_t i = 0; i < count; ++i) {
    uint8_t* p = data + i * N;
    std::reverse(p, p + N);
  }
}

void SwapBytes(uint8_t* data, int64_t num_bytes, DType dtype, int64_t item_size) {
  // Unicode elements are arrays of 4-byte code units; numeric elements are single words.
  const int64_t unit = dtype == DType::kUnicode ? 4 : item_size;
  const int64_t count = num_bytes / unit;
  switch (unit) {
    case 2: SwapEach<2>(data, count); break;
    case 4: SwapEach<4>(data, count); break;
    case 8: SwapEach<8>(data, count); break;
    default: break;
  }
}

template <int N>
void CopyItem(uint8_t* dst, const uint8_t* src, int64_t /*item_size*/) {
  std::memcpy(dst, src, N);
}
void CopyItemDynamic(uint8_t* dst, const uint8_t* src, int64_t item_size) {
  std::memcpy(dst, src, static_cast<size_t>(item_size));
}

// Rearranges column-major (Fortran) elements into row-major (C) order: element (i0..ik) sits at
// F offset sum(i_j * fstride_j) with fstride_0 = 1, fstride_j = fstride_{j-1} * shape_{j-1}.
template <void (*Copy)(uint8_t*, const uint8_t*, int64_t)>
void FortranToC(const uint8_t* src, uint8_t* dst, const std::vector<int64_t>& shape, int64_t item_size) {
  const int ndim = static_cast<int>(shape.size());
  // An empty array has nothing to move; returning before the stride products keeps them free of overflow for
  // shapes such as (2^40, 2^40, 0), whose leading extents alone overflow int64.
  for (int64_t d : shape) {
    if (d == 0) return;
  }
  std::vector<int64_t> fstride(shape.size());
  int64_t count = 1;
  for (int j = 0; j < ndim; ++j) {
    fstride[static_cast<size_t>(j)] = count;
    count *= shape[static_cast<size_t>(j)];
  }
  const int64_t inner = shape.back();
  const int64_t inner_stride = fstride.back() * item_size;
  std::vector<int64_t> index(shape.size(), 0);
  int64_t base = 0;  // F offset (elements) of the current row's first element
  for (int64_t out = 0; out < count; out += inner) {
    const uint8_t* s = src + base * item_size;
    uint8_t* d = dst + out * item_size;
    for (int64_t t = 0; t < inner; ++t) Copy(d + t * item_size, s + t * inner_stride, item_size);
    for (int j = ndim - 2; j >= 0; --j) {
      const size_t u = static_cast<size_t>(j);
      ++index[u];
      base += fstride[u];
      if (index[u] < shape[u]) break;
      base -= fstride[u] * shape[u];
      index[u] = 0;
    }
  }
}

std::vector<uint8_t> TransposeFortran(const std::vector<uint8_t>& src, const std::vector<int64_t>& shape,
                                      int64_t item_size) {
  std::vector<uint8_t> dst(src.size());
  switch (item_size) {
    case 1: FortranToC<CopyItem<1>>(src.data(), dst.data(), shape, item_size); break;
    case 2: FortranToC<CopyItem<2>>(src.data(), dst.data(), shape, item_size); break;
    case 4: FortranToC<CopyItem<4>>(src.data(), dst.data(), shape, item_size); break;
    case 8: FortranToC<CopyItem<8>>(src.data(), dst.data(), shape, item_size); break;
    default: FortranToC<CopyItemDynamic>(src.data(), dst.data(), shape, item_size); break;
  }
  return dst;
}

uint32_t LittleEndianU32(const uint8_t* p, int n) {
  uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

StatusOr<NpyArray> ReadNpyFromSource(ByteSource& source, const std::string& context, const NpyLimits& limits) {
  const int64_t total = source.size();
  if (total == 0) return DataLossError(context + ": empty file (0 bytes), expected an .npy array");

  // Magic and version.
  uint8_t prefix[12] = {};
  const int64_t first = std::min<int64_t>(total, 8);
  POSEWATCH_RETURN_IF_ERROR(source.Read(prefix, first));
  const int64_t magic_seen = std::min<int64_t>(first, kNpyMagicLength);
  if (std::memcmp(prefix, kNpyMagic, static_cast<size_t>(magic_seen)) != 0) {
    return DataLossError(context + ": not an .npy array: bad magic (expected 93 4e 55 4d 50 59 \"\\x93NUMPY\", found " +
                         HexBytes(prefix, static_cast<size_t>(magic_seen)) + ")");
  }
  if (total < 8) {
    return DataLossError(context + ": truncated .npy: " + std::to_string(total) +
                         " bytes, too short for the magic and version");
  }
  const int major = prefix[6];
  const int minor = prefix[7];
  int length_field = 0;
  if (major == 1 && minor == 0) {
    length_field = 2;
  } else if ((major == 2 || major == 3) && minor == 0) {
    length_field = 4;
  } else {
    return UnimplementedError(context + ": unsupported .npy format version " + std::to_string(major) + "." +
                              std::to_string(minor) + " (supported: 1.0, 2.0, 3.0)");
  }
  const int64_t fixed = 8 + length_field;
  if (total < fixed) {
    return DataLossError(context + ": truncated .npy: " + std::to_string(total) +
                         " bytes, too short for the header length field");
  }
  POSEWATCH_RETURN_IF_ERROR(source.Read(prefix + 8, length_field));
  const int64_t header_len = LittleEndianU32(prefix + 8, length_field);
  if (header_len > limits.max_header_bytes) {
    return OutOfRangeError(context + ": .npy header length " + std::to_string(header_len) +
                           " bytes is above the limit of " + std::to_string(limits.max_header_bytes) +
                           " (NpyLimits::max_header_bytes)");
  }
  if (total < fixed + header_len) {
    return DataLossError(context + ": truncated .npy: header declares " + std::to_string(header_len) +
                         " bytes but only " + std::to_string(total - fixed) + " follow the length field");
  }
  std::string header_text(static_cast<size_t>(header_len), '\0');
  POSEWATCH_RETURN_IF_ERROR(source.Read(header_text.data(), header_len));
  if (major == 3 && !IsValidUtf8(header_text)) {
    return DataLossError(context + ": malformed .npy header: version 3.0 header is not valid UTF-8");
  }
  POSEWATCH_ASSIGN_OR_RETURN(NpyHeader header, ParseHeaderDict(header_text, context, limits));

  // Size checks before any allocation the header could steer.
  POSEWATCH_ASSIGN_OR_RETURN(int64_t payload,
                             PayloadBytes(header.shape, header.descr.item_size, context, limits));
  const int64_t available = total - fixed - header_len;
  if (payload != available) {
    std::string shape = "(";
    for (size_t i = 0; i < header.shape.size(); ++i) shape += (i ? ", " : "") + std::to_string(header.shape[i]);
    shape += header.shape.size() == 1 ? ",)" : ")";
    return DataLossError(context + ": header declares shape " + shape + " of " + std::string(ToString(header.descr.dtype)) +
                         " = " + std::to_string(payload) + " data bytes, but " + std::to_string(available) +
                         " bytes follow the header" + (available < payload ? " (truncated)" : " (trailing bytes)"));
  }

  std::vector<uint8_t> bytes(static_cast<size_t>(payload));
  if (payload > 0) POSEWATCH_RETURN_IF_ERROR(source.Read(bytes.data(), payload));
  POSEWATCH_RETURN_IF_ERROR(source.Finish());

  if (header.descr.swap_bytes) SwapBytes(bytes.data(), payload, header.descr.dtype, header.descr.item_size);
  if (header.fortran_order && header.shape.size() > 1) {
    bytes = TransposeFortran(bytes, header.shape, header.descr.item_size);
  }
  return NpyArray::FromRaw(header.descr.dtype, std::move(header.shape), header.descr.item_size, std::move(bytes),
                           header.fortran_order);
}

}  // namespace posewatch::io::internal
