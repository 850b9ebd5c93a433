// io/npy_header.h (private) — the .npy header: the Python-literal dict, the dtype descr, the prefix.
//
// A .npy file is: magic "\x93NUMPY", major, minor, header length (uint16 LE for 1.0, uint32 LE for 2.0/3.0),
// then the header — a Python dict literal such as `{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }`
// padded with spaces and a final '\n' — then the raw data.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/io/npy.h"

namespace posewatch::io::internal {

inline constexpr char kNpyMagic[] = "\x93NUMPY";
inline constexpr int kNpyMagicLength = 6;

/// A parsed dtype descr such as '<f4', '>U7', '|S3'.
struct Descr {
  DType dtype = DType::kFloat32;
  int64_t item_size = 4;
  /// Whether the stored bytes are in the opposite of the host byte order (multi-byte elements only).
  bool swap_bytes = false;
};

/// The three fields of a header dict.
struct NpyHeader {
  Descr descr;
  bool fortran_order = false;
  std::vector<int64_t> shape;
};

/// Parses a descr string. Errors (each message prefixed with `context`): kUnimplemented for object, complex,
/// datetime, void and long-double dtypes; kDataLoss for strings numpy would not produce ('<x4', 'i3', 'S0');
/// kOutOfRange for a string width above `limits.max_bytes`.
base::StatusOr<Descr> ParseDescr(std::string_view descr, const std::string& context, const NpyLimits& limits);

/// Parses the header dict text (the bytes after the length field). Tolerant of whitespace, key order, single or
/// double quotes, trailing commas and Python-2 long suffixes (`3L`); strict about types: exactly the keys
/// descr / fortran_order / shape, descr a string, fortran_order True/False, shape a tuple of non-negative ints.
/// Errors: kDataLoss (syntax, keys, types, negative extent), kUnimplemented (structured descr: a list),
/// kOutOfRange (more than limits.max_ndim dimensions, an extent above int64).
base::StatusOr<NpyHeader> ParseHeaderDict(std::string_view text, const std::string& context,
                                          const NpyLimits& limits);

/// Product of `shape` and `item_size`, guarding overflow. Errors: kOutOfRange (overflow, or above max_bytes).
base::StatusOr<int64_t> PayloadBytes(const std::vector<int64_t>& shape, int64_t item_size,
                                     const std::string& context, const NpyLimits& limits);

/// The descr numpy writes for `dtype` stored little-endian ('<f4', '|b1', '|S5', '<U3').
std::string DescrString(DType dtype, int64_t item_size);

/// The complete prefix (magic, version, length, padded header dict) exactly as numpy 1.24's
/// `format.write_array` writes it for a C-ordered little-endian array: keys sorted, 21-digit growth padding
/// after the dict, 64-byte alignment, version 1.0 unless the header needs 2.0.
std::string FormatNpyPrefix(DType dtype, int64_t item_size, const std::vector<int64_t>& shape);

}  // namespace posewatch::io::internal
