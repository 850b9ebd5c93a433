// posewatch/io/npy.h — NumPy .npy / .npz reading and writing, and a typed accessor layer.
//
// Every real dataset in this field is an .npz written by numpy (GraphCMR / SPIN layout). This module reads
// .npy format versions 1.0, 2.0 and 3.0 (bool, (u)int8..64, float16/32/64, fixed-width bytes `|S<n>` and
// UTF-32 unicode `<U<n>`, little- and big-endian, C and Fortran order) and .npz archives both stored
// (`numpy.savez`) and deflate-compressed (`numpy.savez_compressed`), one member at a time. It writes .npy
// and .npz (stored or compressed) that numpy reads back exactly.
//
//   POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open("h36m_valid_protocol1.npz"));
//   POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> S, npz.GetFloat32("S", {-1, 24, 4}));   // [N,24,4]
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<std::string> names, npz.GetStrings("imgname", {S.shape[0]}));
//
//   io::NpzWriter out;
//   out.Add("pred_camera", io::NpyArray::FromFloat32({n, 3}, cams.data()));
//   POSEWATCH_RETURN_IF_ERROR(out.Write("predictions.npz", /*compressed=*/false));   // atomic
//
// In memory an NpyArray is always C-ordered and in native byte order: a Fortran-ordered or big-endian file
// reads back with the same logical indexing as numpy gives it.
//
// Errors (never a crash, never an allocation sized by an unchecked header):
//   kNotFound        file or key missing
//   kDataLoss        truncated file, bad magic, malformed header, header shape inconsistent with the bytes
//   kUnimplemented   object arrays / pickles, structured dtypes, unsupported versions
//   kInvalidArgument typed accessor: wrong dtype kind or shape (message names file, key, expected, found)
//   kOutOfRange      header declares a size beyond the configured limits
// Every message starts with the file path (and the key for npz members).
//
// Thread-safety: NpyArray is a value. An NpzReader may be shared across threads for reading (each Read opens
// its own zip handle); NpzWriter is not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::io {

enum class DType {
  kBool,
  kInt8,
  kUInt8,
  kInt16,
  kUInt16,
  kInt32,
  kUInt32,
  kInt64,
  kUInt64,
  kFloat16,
  kFloat32,
  kFloat64,
  kBytes,    ///< fixed-width byte string `|S<n>`; item_size = n
  kUnicode,  ///< fixed-width UTF-32 string `<U<n>`; item_size = 4n
};

/// "float32", "bytes", ...
std::string_view ToString(DType dtype);
/// Inverse of ToString. Errors: kInvalidArgument naming the unknown name.
base::StatusOr<DType> DTypeFromString(std::string_view name);
/// True for the bool/int/uint/float kinds.
bool IsNumeric(DType dtype);

/// A dense n-d array in C order and native byte order.
class NpyArray {
 public:
  NpyArray() = default;
  /// Allocates a zero-filled array. `item_size` is required for kBytes / kUnicode (bytes per element).
  NpyArray(DType dtype, std::vector<int64_t> shape, int64_t item_size = 0);

  DType dtype() const { return dtype_; }
  const std::vector<int64_t>& shape() const { return shape_; }
  int ndim() const { return static_cast<int>(shape_.size()); }
  /// Number of elements (product of shape; 1 for a 0-d array).
  int64_t size() const;
  /// Bytes per element.
  int64_t item_size() const { return item_size_; }
  /// Whether the file it came from was Fortran-ordered (data() is C-ordered regardless).
  bool was_fortran_order() const { return was_fortran_; }

  const uint8_t* data() const { return data_.data(); }
  uint8_t* mutable_data() { return data_.data(); }
  int64_t num_bytes() const { return static_cast<int64_t>(data_.size()); }

  /// Numeric values converted to the requested type (bool -> 0/1, float16 widened). Errors: kInvalidArgument
  /// for string dtypes. Integers wider than the target are converted with static_cast semantics.
  /// ToInt64 of a float array: each value must be integral and within int64 (else kInvalidArgument naming
  /// the first offending element) — a float index or count is accepted, 2.5 or NaN is not.
  base::StatusOr<std::vector<float>> ToFloat32() const;
  base::StatusOr<std::vector<double>> ToFloat64() const;
  base::StatusOr<std::vector<int64_t>> ToInt64() const;
  /// Elements of a kBytes or kUnicode array as UTF-8 with trailing NUL padding removed. kBytes elements are
  /// returned as stored (no transcoding). Errors: kInvalidArgument for numeric dtypes, kDataLoss for a
  /// unicode element holding a value that is not a code point (a surrogate or above U+10FFFF).
  base::StatusOr<std::vector<std::string>> ToStrings() const;

  static NpyArray FromFloat32(std::vector<int64_t> shape, const float* values);
  static NpyArray FromFloat64(std::vector<int64_t> shape, const double* values);
  static NpyArray FromInt32(std::vector<int64_t> shape, const int32_t* values);
  static NpyArray FromInt64(std::vector<int64_t> shape, const int64_t* values);
  static NpyArray FromUInt8(std::vector<int64_t> shape, const uint8_t* values);
  static NpyArray FromBool(std::vector<int64_t> shape, const bool* values);
  /// A 1-d string array. `unicode` = true writes `<U<n>` (Python 3 style), false writes `|S<n>`;
  /// n = the longest string's length (in code points / bytes), at least 1. Input is UTF-8; with
  /// unicode = true each ill-formed UTF-8 sequence becomes U+FFFD.
  static NpyArray FromStrings(const std::vector<std::string>& values, bool unicode = true);

  /// Internal: used by the parser. Takes ownership of C-ordered native-endian bytes.
  static NpyArray FromRaw(DType dtype, std::vector<int64_t> shape, int64_t item_size, std::vector<uint8_t> bytes,
                          bool was_fortran);

 private:
  DType dtype_ = DType::kFloat32;
  std::vector<int64_t> shape_;
  int64_t item_size_ = 4;
  bool was_fortran_ = false;
  std::vector<uint8_t> data_;
};

/// Limits that protect against absurd headers. Defaults accommodate every dataset in this field
/// (the largest, Human3.6M protocol 1 images list, is well under 1 GiB per member).
struct NpyLimits {
  /// Largest member payload accepted, in bytes. Default 8 GiB.
  int64_t max_bytes = int64_t{8} << 30;
  /// Largest header accepted, in bytes. Default 1 MiB (numpy's own limit is far lower in practice).
  int64_t max_header_bytes = int64_t{1} << 20;
  /// Largest number of dimensions. Default 32 (numpy's limit).
  int max_ndim = 32;
};

/// Parses the bytes of a .npy file. `context` (a path, "file.npz:key") prefixes every error message.
base::StatusOr<NpyArray> ParseNpy(std::string_view bytes, const std::string& context,
                                  const NpyLimits& limits = {});
/// Serialises as .npy format 1.0 (2.0 when the header needs it), little-endian, C order. The bytes are
/// identical to what numpy 1.24's `np.save` writes for the same C-contiguous little-endian array (same header
/// text, growth padding and 64-byte alignment). Thread-safe.
std::string SerializeNpy(const NpyArray& array);

/// Reads an .npy file; the payload is read straight into the array after the header's sizes have been
/// checked against the file's size. Errors as listed at the top; kNotFound for a missing file,
/// kInvalidArgument for a directory. Thread-safe.
base::StatusOr<NpyArray> ReadNpy(const std::string& path, const NpyLimits& limits = {});
/// Atomic write (temp + rename). Errors: kNotFound (directory missing), kInternal (I/O). Thread-safe.
base::Status WriteNpy(const std::string& path, const NpyArray& array);

/// A numeric array converted to T, with its shape. Elements are C-ordered: element (i,j,k) of shape
/// [A,B,C] is data[(i*B + j)*C + k].
template <typename T>
struct Array {
  std::vector<int64_t> shape;
  std::vector<T> data;
  int64_t size() const { return static_cast<int64_t>(data.size()); }
  int64_t dim(int i) const { return shape.at(static_cast<size_t>(i)); }
};

/// Checks `found` against `expected`, where -1 in `expected` matches any extent. Returns kInvalidArgument
/// naming `context`, the expected and the found shape, e.g. "data.npz: key 'S': expected shape [N,24,4],
/// found [100,24,3]".
base::Status CheckShape(const std::vector<int64_t>& found, const std::vector<int64_t>& expected,
                        const std::string& context);
/// True when `found` has the rank of `expected` and equal extents where `expected` is not -1.
/// Throws std::invalid_argument when `expected` holds an extent below -1 (a caller bug, not a data error).
bool ShapeMatches(const std::vector<int64_t>& found, const std::vector<int64_t>& expected);
/// "[N,24,4]" style formatting (-1 printed as N / ?).
std::string ShapeToString(const std::vector<int64_t>& shape);

/// Reads members of an .npz archive on demand. Opening reads only the zip directory.
class NpzReader {
 public:
  /// Errors: kNotFound (missing file), kDataLoss (not a zip archive / corrupt directory).
  static base::StatusOr<NpzReader> Open(const std::string& path, const NpyLimits& limits = {});

  const std::string& path() const { return path_; }
  /// Keys in archive order, without the ".npy" suffix.
  const std::vector<std::string>& keys() const { return keys_; }
  bool Has(const std::string& key) const;

  /// Reads and parses one member. Errors: kNotFound (no such key, message lists the keys present), kDataLoss.
  base::StatusOr<NpyArray> Read(const std::string& key) const;

  /// Typed accessors: read `key`, check the dtype kind and the shape (`expected`, -1 = any), convert.
  /// GetFloat32 / GetFloat64 / GetInt64 accept any numeric dtype (see NpyArray::ToInt64 for floats);
  /// a string array or a shape mismatch gives kInvalidArgument, e.g.
  /// "data.npz: key 'S': expected float array of shape [N,24,4], found int64 [100,24,3]".
  base::StatusOr<Array<float>> GetFloat32(const std::string& key, const std::vector<int64_t>& expected) const;
  base::StatusOr<Array<double>> GetFloat64(const std::string& key, const std::vector<int64_t>& expected) const;
  base::StatusOr<Array<int64_t>> GetInt64(const std::string& key, const std::vector<int64_t>& expected) const;
  /// A string array (bytes or unicode) of the expected shape.
  base::StatusOr<std::vector<std::string>> GetStrings(const std::string& key,
                                                      const std::vector<int64_t>& expected) const;

 private:
  std::string path_;
  std::vector<std::string> keys_;
  std::vector<std::string> member_names_;  // as stored in the zip ("S.npy")
  NpyLimits limits_;
};

/// Reads every member of the zip archive at `path` to its end, so that libzip checks each one's CRC-32 against the
/// zip directory: for archives that another library parses without checking them (LibTorch's model files, whose
/// reader crashes on some corrupt records instead of throwing). Reads the whole file once, 64 KiB at a
/// time. Errors: kNotFound (missing file), kInvalidArgument (a directory), kDataLoss naming the path and the member
/// (an empty file, not a zip archive, corrupt directory, a member that fails its checksum or ends before its size).
/// Thread-safe.
///
///   POSEWATCH_RETURN_IF_ERROR(io::VerifyZipArchive("out/demo/atom.pt"));
base::Status VerifyZipArchive(const std::string& path);

/// Collects arrays and writes them as an .npz archive.
class NpzWriter {
 public:
  /// Adds or replaces a member. `key` must be non-empty and contain no '/'.
  void Add(const std::string& key, NpyArray array);
  bool Has(const std::string& key) const;
  /// The archive's bytes, as Write would store them. Errors: kInvalidArgument (bad key), kInternal (libzip).
  base::StatusOr<std::string> Serialize(bool compressed = false) const;
  /// Writes atomically. compressed = false matches numpy.savez, true matches numpy.savez_compressed
  /// (deflate at zlib level 6). Members are named "<key>.npy", dated 1980-01-01 00:00 like numpy's.
  /// Output is deterministic: members in insertion order, fixed timestamps, so the same arrays give the
  /// same bytes. Errors: kInvalidArgument (bad key), kNotFound (missing directory), kInternal (libzip).
  base::Status Write(const std::string& path, bool compressed = false) const;

 private:
  std::vector<std::pair<std::string, NpyArray>> members_;
};

}  // namespace posewatch::io
