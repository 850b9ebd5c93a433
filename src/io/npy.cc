#include "posewatch/io/npy.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "io/float16.h"
#include "io/npy_header.h"
#include "io/npy_reader.h"
#include "io/text_codec.h"
#include "posewatch/base/file.h"

namespace posewatch::io {
namespace {

using base::DataLossError;
using base::InvalidArgumentError;
using base::NotFoundError;
using base::Status;
using base::StatusOr;

constexpr bool kHostLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

int64_t NumericItemSize(DType dtype) {
  switch (dtype) {
    case DType::kBool:
    case DType::kInt8:
    case DType::kUInt8: return 1;
    case DType::kInt16:
    case DType::kUInt16:
    case DType::kFloat16: return 2;
    case DType::kInt32:
    case DType::kUInt32:
    case DType::kFloat32: return 4;
    case DType::kInt64:
    case DType::kUInt64:
    case DType::kFloat64: return 8;
    case DType::kBytes:
    case DType::kUnicode: return 0;
  }
  return 0;
}

int64_t CheckedElementCount(const std::vector<int64_t>& shape) {
  int64_t count = 1;
  for (int64_t d : shape) {
    if (d < 0) throw std::invalid_argument("NpyArray: negative extent in shape " + ShapeToString(shape));
    if (d != 0 && count > std::numeric_limits<int64_t>::max() / d) {
      throw std::invalid_argument("NpyArray: shape " + ShapeToString(shape) + " overflows");
    }
    count *= d;
  }
  return count;
}

template <typename T>
T LoadAs(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

// Calls fn(index, value) for every element, with value in the element's own C++ type (bool as uint8 0/1,
// float16 widened to float).
template <typename Fn>
void ForEachNumeric(const NpyArray& a, Fn&& fn) {
  const uint8_t* p = a.data();
  const int64_t n = a.size();
  switch (a.dtype()) {
    case DType::kBool:
      for (int64_t i = 0; i < n; ++i) fn(i, static_cast<uint8_t>(p[i] != 0));
      break;
    case DType::kInt8:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<int8_t>(p + i));
      break;
    case DType::kUInt8:
      for (int64_t i = 0; i < n; ++i) fn(i, p[i]);
      break;
    case DType::kInt16:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<int16_t>(p + 2 * i));
      break;
    case DType::kUInt16:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<uint16_t>(p + 2 * i));
      break;
    case DType::kInt32:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<int32_t>(p + 4 * i));
      break;
    case DType::kUInt32:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<uint32_t>(p + 4 * i));
      break;
    case DType::kInt64:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<int64_t>(p + 8 * i));
      break;
    case DType::kUInt64:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<uint64_t>(p + 8 * i));
      break;
    case DType::kFloat16:
      for (int64_t i = 0; i < n; ++i) fn(i, internal::HalfToFloat(LoadAs<uint16_t>(p + 2 * i)));
      break;
    case DType::kFloat32:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<float>(p + 4 * i));
      break;
    case DType::kFloat64:
      for (int64_t i = 0; i < n; ++i) fn(i, LoadAs<double>(p + 8 * i));
      break;
    case DType::kBytes:
    case DType::kUnicode:
      throw std::logic_error("ForEachNumeric on a string array");
  }
}

template <typename Out>
StatusOr<std::vector<Out>> ConvertNumeric(const NpyArray& a, const char* target) {
  if (!IsNumeric(a.dtype())) {
    return InvalidArgumentError("cannot convert a " + std::string(ToString(a.dtype())) + " array to " + target);
  }
  std::vector<Out> out(static_cast<size_t>(a.size()));
  ForEachNumeric(a, [&](int64_t i, auto v) { out[static_cast<size_t>(i)] = static_cast<Out>(v); });
  return out;
}

template <typename T>
NpyArray FromValues(DType dtype, std::vector<int64_t> shape, const T* values) {
  NpyArray a(dtype, std::move(shape));
  if (a.num_bytes() > 0) std::memcpy(a.mutable_data(), values, static_cast<size_t>(a.num_bytes()));
  return a;
}

// A ByteSource over memory (ParseNpy).
class MemorySource : public internal::ByteSource {
 public:
  MemorySource(std::string_view bytes, const std::string& context) : bytes_(bytes), context_(context) {}
  int64_t size() const override { return static_cast<int64_t>(bytes_.size()); }
  Status Read(void* dst, int64_t n) override {
    if (n > static_cast<int64_t>(bytes_.size() - pos_)) return DataLossError(context_ + ": unexpected end of data");
    std::memcpy(dst, bytes_.data() + pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    return Status::Ok();
  }
  Status Finish() override {
    if (pos_ != bytes_.size()) return DataLossError(context_ + ": trailing bytes after the array data");
    return Status::Ok();
  }

 private:
  std::string_view bytes_;
  const std::string& context_;
  size_t pos_ = 0;
};

// A ByteSource over a file (ReadNpy): the size comes from fstat, the payload is read straight into place.
class FileSource : public internal::ByteSource {
 public:
  FileSource(std::FILE* file, int64_t size, const std::string& path) : file_(file), size_(size), path_(path) {}
  ~FileSource() override { std::fclose(file_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;
  int64_t size() const override { return size_; }
  Status Read(void* dst, int64_t n) override {
    const size_t got = std::fread(dst, 1, static_cast<size_t>(n), file_);
    if (static_cast<int64_t>(got) != n) {
      return DataLossError(path_ + ": read failed after " + std::to_string(got) + " of " + std::to_string(n) +
                           " bytes" + (std::ferror(file_) ? std::string(": ") + std::strerror(errno) : ""));
    }
    return Status::Ok();
  }
  Status Finish() override {
    if (std::fgetc(file_) != EOF) return DataLossError(path_ + ": file grew while it was read");
    return Status::Ok();
  }

 private:
  std::FILE* file_;
  int64_t size_;
  const std::string& path_;
};

}  // namespace

std::string_view ToString(DType dtype) {
  switch (dtype) {
    case DType::kBool: return "bool";
    case DType::kInt8: return "int8";
    case DType::kUInt8: return "uint8";
    case DType::kInt16: return "int16";
    case DType::kUInt16: return "uint16";
    case DType::kInt32: return "int32";
    case DType::kUInt32: return "uint32";
    case DType::kInt64: return "int64";
    case DType::kUInt64: return "uint64";
    case DType::kFloat16: return "float16";
    case DType::kFloat32: return "float32";
    case DType::kFloat64: return "float64";
    case DType::kBytes: return "bytes";
    case DType::kUnicode: return "unicode";
  }
  return "unknown";
}

StatusOr<DType> DTypeFromString(std::string_view name) {
  for (DType d : {DType::kBool, DType::kInt8, DType::kUInt8, DType::kInt16, DType::kUInt16, DType::kInt32,
                  DType::kUInt32, DType::kInt64, DType::kUInt64, DType::kFloat16, DType::kFloat32, DType::kFloat64,
                  DType::kBytes, DType::kUnicode}) {
    if (ToString(d) == name) return d;
  }
  return InvalidArgumentError("unknown dtype name '" + std::string(name) +
                              "' (expected bool, int8..int64, uint8..uint64, float16/32/64, bytes, unicode)");
}

bool IsNumeric(DType dtype) { return dtype != DType::kBytes && dtype != DType::kUnicode; }

NpyArray::NpyArray(DType dtype, std::vector<int64_t> shape, int64_t item_size)
    : dtype_(dtype), shape_(std::move(shape)) {
  const int64_t natural = NumericItemSize(dtype);
  if (natural > 0) {
    if (item_size != 0 && item_size != natural) {
      throw std::invalid_argument("NpyArray: item_size " + std::to_string(item_size) + " does not match " +
                                  std::string(ToString(dtype)));
    }
    item_size_ = natural;
  } else {
    if (item_size <= 0 || (dtype == DType::kUnicode && item_size % 4 != 0)) {
      throw std::invalid_argument("NpyArray: string dtype " + std::string(ToString(dtype)) +
                                  " needs a positive item_size (a multiple of 4 for unicode), got " +
                                  std::to_string(item_size));
    }
    item_size_ = item_size;
  }
  const int64_t count = CheckedElementCount(shape_);
  if (count != 0 && item_size_ > std::numeric_limits<int64_t>::max() / count) {
    throw std::invalid_argument("NpyArray: byte size overflows");
  }
  data_.assign(static_cast<size_t>(count * item_size_), 0);
}

int64_t NpyArray::size() const {
  int64_t count = 1;
  for (int64_t d : shape_) count *= d;
  return count;
}

StatusOr<std::vector<float>> NpyArray::ToFloat32() const { return ConvertNumeric<float>(*this, "float32"); }
StatusOr<std::vector<double>> NpyArray::ToFloat64() const { return ConvertNumeric<double>(*this, "float64"); }

StatusOr<std::vector<int64_t>> NpyArray::ToInt64() const {
  if (!IsNumeric(dtype_)) {
    return InvalidArgumentError("cannot convert a " + std::string(ToString(dtype_)) + " array to int64");
  }
  std::vector<int64_t> out(static_cast<size_t>(size()));
  Status status;
  ForEachNumeric(*this, [&](int64_t i, auto v) {
    using V = decltype(v);
    if constexpr (std::is_floating_point_v<V>) {
      // 2^63 is exactly representable; every double in [-2^63, 2^63) converts without UB.
      constexpr double kLimit = 9223372036854775808.0;
      const double d = static_cast<double>(v);
      if (!status.ok()) return;
      if (!(d >= -kLimit && d < kLimit) || std::trunc(d) != d) {
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.17g", d);
        status = InvalidArgumentError("element " + std::to_string(i) + " of the " + std::string(ToString(dtype_)) +
                                      " array is " + buf + ", not an integer representable as int64");
        return;
      }
      out[static_cast<size_t>(i)] = static_cast<int64_t>(d);
    } else {
      out[static_cast<size_t>(i)] = static_cast<int64_t>(v);
    }
  });
  if (!status.ok()) return status;
  return out;
}

StatusOr<std::vector<std::string>> NpyArray::ToStrings() const {
  if (dtype_ != DType::kBytes && dtype_ != DType::kUnicode) {
    return InvalidArgumentError("cannot convert a " + std::string(ToString(dtype_)) + " array to strings");
  }
  const int64_t n = size();
  std::vector<std::string> out(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* p = data_.data() + i * item_size_;
    std::string& s = out[static_cast<size_t>(i)];
    if (dtype_ == DType::kBytes) {
      int64_t len = item_size_;
      while (len > 0 && p[len - 1] == 0) --len;
      s.assign(reinterpret_cast<const char*>(p), static_cast<size_t>(len));
    } else {
      int64_t len = item_size_ / 4;
      while (len > 0 && LoadAs<uint32_t>(p + 4 * (len - 1)) == 0) --len;
      for (int64_t k = 0; k < len; ++k) {
        const char32_t cp = LoadAs<uint32_t>(p + 4 * k);
        if (!internal::AppendUtf8(cp, &s)) {
          char buf[16];
          std::snprintf(buf, sizeof(buf), "0x%X", static_cast<unsigned>(cp));
          return DataLossError("element " + std::to_string(i) + " holds " + buf +
                               ", which is not a Unicode code point");
        }
      }
    }
  }
  return out;
}

NpyArray NpyArray::FromFloat32(std::vector<int64_t> shape, const float* values) {
  return FromValues(DType::kFloat32, std::move(shape), values);
}
NpyArray NpyArray::FromFloat64(std::vector<int64_t> shape, const double* values) {
  return FromValues(DType::kFloat64, std::move(shape), values);
}
NpyArray NpyArray::FromInt32(std::vector<int64_t> shape, const int32_t* values) {
  return FromValues(DType::kInt32, std::move(shape), values);
}
NpyArray NpyArray::FromInt64(std::vector<int64_t> shape, const int64_t* values) {
  return FromValues(DType::kInt64, std::move(shape), values);
}
NpyArray NpyArray::FromUInt8(std::vector<int64_t> shape, const uint8_t* values) {
  return FromValues(DType::kUInt8, std::move(shape), values);
}
NpyArray NpyArray::FromBool(std::vector<int64_t> shape, const bool* values) {
  NpyArray a(DType::kBool, std::move(shape));
  for (int64_t i = 0; i < a.size(); ++i) a.data_[static_cast<size_t>(i)] = values[i] ? 1 : 0;
  return a;
}

NpyArray NpyArray::FromStrings(const std::vector<std::string>& values, bool unicode) {
  const int64_t n = static_cast<int64_t>(values.size());
  if (!unicode) {
    int64_t width = 1;
    for (const auto& v : values) width = std::max<int64_t>(width, static_cast<int64_t>(v.size()));
    NpyArray a(DType::kBytes, {n}, width);
    for (int64_t i = 0; i < n; ++i) {
      const std::string& v = values[static_cast<size_t>(i)];
      std::memcpy(a.data_.data() + i * width, v.data(), v.size());
    }
    return a;
  }
  std::vector<std::u32string> decoded;
  decoded.reserve(values.size());
  int64_t width = 1;
  for (const auto& v : values) {
    decoded.push_back(internal::DecodeUtf8Lossy(v));
    width = std::max<int64_t>(width, static_cast<int64_t>(decoded.back().size()));
  }
  NpyArray a(DType::kUnicode, {n}, width * 4);
  for (int64_t i = 0; i < n; ++i) {
    const std::u32string& v = decoded[static_cast<size_t>(i)];
    for (size_t k = 0; k < v.size(); ++k) {
      const uint32_t cp = static_cast<uint32_t>(v[k]);
      std::memcpy(a.data_.data() + i * width * 4 + static_cast<int64_t>(k) * 4, &cp, 4);
    }
  }
  return a;
}

NpyArray NpyArray::FromRaw(DType dtype, std::vector<int64_t> shape, int64_t item_size, std::vector<uint8_t> bytes,
                           bool was_fortran) {
  NpyArray a;
  a.dtype_ = dtype;
  const int64_t natural = NumericItemSize(dtype);
  a.item_size_ = natural > 0 ? natural : item_size;
  if (a.item_size_ <= 0) throw std::invalid_argument("NpyArray::FromRaw: string dtype needs a positive item_size");
  const int64_t count = CheckedElementCount(shape);
  if (static_cast<int64_t>(bytes.size()) / a.item_size_ != count ||
      static_cast<int64_t>(bytes.size()) % a.item_size_ != 0) {
    throw std::invalid_argument("NpyArray::FromRaw: " + std::to_string(bytes.size()) + " bytes do not match shape " +
                                ShapeToString(shape) + " of " + std::to_string(a.item_size_) + "-byte elements");
  }
  a.shape_ = std::move(shape);
  a.data_ = std::move(bytes);
  a.was_fortran_ = was_fortran;
  return a;
}

StatusOr<NpyArray> ParseNpy(std::string_view bytes, const std::string& context, const NpyLimits& limits) {
  MemorySource source(bytes, context);
  return internal::ReadNpyFromSource(source, context, limits);
}

std::string SerializeNpy(const NpyArray& array) {
  std::string out = internal::FormatNpyPrefix(array.dtype(), array.item_size(), array.shape());
  const size_t header = out.size();
  out.append(reinterpret_cast<const char*>(array.data()), static_cast<size_t>(array.num_bytes()));
  if (!kHostLittleEndian) {
    // In memory the array is native (big-endian here); the file says '<'.
    const int64_t unit = array.dtype() == DType::kUnicode ? 4 : (array.dtype() == DType::kBytes ? 1 : array.item_size());
    for (size_t i = header; unit > 1 && i + static_cast<size_t>(unit) <= out.size(); i += static_cast<size_t>(unit)) {
      std::reverse(out.begin() + static_cast<std::ptrdiff_t>(i), out.begin() + static_cast<std::ptrdiff_t>(i) + unit);
    }
  }
  return out;
}

StatusOr<NpyArray> ReadNpy(const std::string& path, const NpyLimits& limits) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return NotFoundError(path + ": no such file");
    return DataLossError(path + ": cannot stat: " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return InvalidArgumentError(path + ": is a directory, expected an .npy file");
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return DataLossError(path + ": cannot open for reading: " + std::strerror(errno));
  FileSource source(file, static_cast<int64_t>(st.st_size), path);
  return internal::ReadNpyFromSource(source, path, limits);
}

Status WriteNpy(const std::string& path, const NpyArray& array) {
  return base::WriteFileAtomically(path, SerializeNpy(array));
}

std::string ShapeToString(const std::vector<int64_t>& shape) {
  std::string out = "[";
  bool named_n = false;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) out += ",";
    if (shape[i] == -1) {
      out += named_n ? "?" : "N";
      named_n = true;
    } else {
      out += std::to_string(shape[i]);
    }
  }
  return out + "]";
}

bool ShapeMatches(const std::vector<int64_t>& found, const std::vector<int64_t>& expected) {
  if (found.size() != expected.size()) return false;
  for (size_t i = 0; i < found.size(); ++i) {
    if (expected[i] < -1) {
      throw std::invalid_argument("expected shape " + ShapeToString(expected) + " has an extent below -1");
    }
    if (expected[i] != -1 && expected[i] != found[i]) return false;
  }
  return true;
}

Status CheckShape(const std::vector<int64_t>& found, const std::vector<int64_t>& expected,
                  const std::string& context) {
  if (ShapeMatches(found, expected)) return Status::Ok();
  return InvalidArgumentError(context + ": expected shape " + ShapeToString(expected) + ", found " +
                              ShapeToString(found));
}

}  // namespace posewatch::io
