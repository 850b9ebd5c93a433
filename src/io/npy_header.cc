#include "io/npy_header.h"

#include <algorithm>
#include <cctype>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <unordered_set>

namespace posewatch::io::internal {
namespace {

using base::DataLossError;
using base::OutOfRangeError;
using base::Status;
using base::StatusOr;
using base::UnimplementedError;

constexpr bool kHostLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;
// Deep nesting can only come from a hostile file; numpy's descr lists nest two or three levels.
constexpr int kMaxNesting = 16;
// Items a tuple or list, and entries a dict, may hold: the dimension limit, and at least this many (a header
// holds 3 keys and up to NpyLimits::max_ndim extents; unsupported structured descr lists get room to be named as
// such). Without a cap a 1 MiB header of "1, 1, ..." built ~350 000 parsed values (~100 bytes each, 36 MB) only
// to be rejected for its dimension count (bench_io's shape-tuple row).
constexpr size_t kMinSequenceItems = 1024;

// The subset of Python literals a .npy header can contain.
struct PyValue {
  enum class Kind { kString, kInt, kBool, kNone, kTuple, kList, kDict };
  Kind kind = Kind::kNone;
  std::string text;         // kString
  int64_t integer = 0;      // kInt
  bool int_overflow = false;  // kInt: the literal does not fit in int64
  bool boolean = false;     // kBool
  std::vector<PyValue> items;                            // kTuple, kList
  std::vector<std::pair<std::string, PyValue>> entries;  // kDict (keys are strings)
};

std::string KindName(PyValue::Kind kind) {
  switch (kind) {
    case PyValue::Kind::kString: return "a string";
    case PyValue::Kind::kInt: return "an integer";
    case PyValue::Kind::kBool: return "a bool";
    case PyValue::Kind::kNone: return "None";
    case PyValue::Kind::kTuple: return "a tuple";
    case PyValue::Kind::kList: return "a list";
    case PyValue::Kind::kDict: return "a dict";
  }
  return "?";
}

// Recursive-descent parser over the header text. Every error is kDataLoss with the byte offset.
class LiteralParser {
 public:
  LiteralParser(std::string_view text, const std::string& context, size_t max_items)
      : text_(text), context_(context), max_items_(max_items) {}

  StatusOr<PyValue> ParseDocument() {
    SkipSpace();
    if (AtEnd()) return Error("header is empty, expected a dict");
    if (Peek() != '{') return Error("header does not start with '{'");
    POSEWATCH_ASSIGN_OR_RETURN(PyValue value, ParseValue(0));
    SkipSpace();
    if (!AtEnd()) return Error("unexpected text after the header dict");
    return value;
  }

 private:
  bool AtEnd() const { return pos_ >= text_.size(); }
  char Peek() const { return text_[pos_]; }
  void SkipSpace() {
    while (!AtEnd() && (Peek() == ' ' || Peek() == '\t' || Peek() == '\n' || Peek() == '\r')) ++pos_;
  }
  Status Error(const std::string& what) const {
    std::ostringstream msg;
    msg << context_ << ": malformed .npy header: " << what << " at offset " << pos_ << " in "
        << Excerpt();
    return DataLossError(msg.str());
  }
  // The header, shortened and with control characters escaped, for error messages.
  std::string Excerpt() const {
    constexpr size_t kMax = 120;
    std::string out = "\"";
    for (size_t i = 0; i < text_.size() && i < kMax; ++i) {
      const unsigned char c = static_cast<unsigned char>(text_[i]);
      if (c == '\n') {
        out += "\\n";
      } else if (c < 0x20 || c >= 0x7F) {
        char buf[8];
        std::snprintf(buf, sizeof(buf), "\\x%02x", c);
        out += buf;
      } else {
        out.push_back(static_cast<char>(c));
      }
    }
    if (text_.size() > kMax) out += "...";
    return out + "\"";
  }

  StatusOr<PyValue> ParseValue(int depth) {
    if (depth > kMaxNesting) return Error("nesting deeper than " + std::to_string(kMaxNesting));
    SkipSpace();
    if (AtEnd()) return Error("unexpected end of header, expected a value");
    const char c = Peek();
    if (c == '{') return ParseDict(depth);
    if (c == '(') return ParseSequence(depth, ')');
    if (c == '[') return ParseSequence(depth, ']');
    if (c == '\'' || c == '"') return ParseString();
    if (c == '-' || c == '+' || std::isdigit(static_cast<unsigned char>(c))) return ParseInt();
    if (std::isalpha(static_cast<unsigned char>(c))) return ParseName();
    return Error(std::string("unexpected character '") + c + "'");
  }

  StatusOr<PyValue> ParseString() {
    const char quote = Peek();
    ++pos_;
    PyValue v;
    v.kind = PyValue::Kind::kString;
    while (true) {
      if (AtEnd()) return Error("unterminated string");
      const char c = Peek();
      if (c == quote) {
        ++pos_;
        return v;
      }
      if (c == '\n') return Error("newline inside a string");
      if (c == '\\') {
        ++pos_;
        if (AtEnd()) return Error("unterminated string");
        const char e = Peek();
        if (e == '\\' || e == '\'' || e == '"') {
          v.text.push_back(e);
        } else {
          v.text.push_back('\\');
          v.text.push_back(e);
        }
        ++pos_;
        continue;
      }
      v.text.push_back(c);
      ++pos_;
    }
  }

  StatusOr<PyValue> ParseInt() {
    PyValue v;
    v.kind = PyValue::Kind::kInt;
    bool negative = false;
    if (Peek() == '-' || Peek() == '+') {
      negative = Peek() == '-';
      ++pos_;
      SkipSpace();
    }
    if (AtEnd() || !std::isdigit(static_cast<unsigned char>(Peek()))) return Error("expected digits");
    // Accumulate as a negative number so that INT64_MIN is representable.
    int64_t acc = 0;
    while (!AtEnd() && std::isdigit(static_cast<unsigned char>(Peek()))) {
      const int digit = Peek() - '0';
      if (acc < (std::numeric_limits<int64_t>::min() + digit) / 10) v.int_overflow = true;
      if (!v.int_overflow) acc = acc * 10 - digit;
      ++pos_;
    }
    if (!AtEnd() && (Peek() == 'L' || Peek() == 'l')) ++pos_;  // Python 2 long literal (old files)
    if (!AtEnd() && (std::isalnum(static_cast<unsigned char>(Peek())) || Peek() == '.' || Peek() == '_')) {
      return Error("expected an integer literal");
    }
    if (!v.int_overflow) {
      if (negative) {
        v.integer = acc;
      } else if (acc == std::numeric_limits<int64_t>::min()) {
        v.int_overflow = true;
      } else {
        v.integer = -acc;
      }
    }
    return v;
  }

  StatusOr<PyValue> ParseName() {
    const size_t start = pos_;
    while (!AtEnd() && (std::isalnum(static_cast<unsigned char>(Peek())) || Peek() == '_')) ++pos_;
    const std::string_view name = text_.substr(start, pos_ - start);
    PyValue v;
    if (name == "True" || name == "False") {
      v.kind = PyValue::Kind::kBool;
      v.boolean = name == "True";
      return v;
    }
    if (name == "None") return v;
    pos_ = start;
    return Error("unknown name '" + std::string(name) + "' (a header holds only literals)");
  }

  // Tuples and lists. "(x)" without a comma is x itself, as in Python.
  StatusOr<PyValue> ParseSequence(int depth, char close) {
    ++pos_;
    PyValue v;
    v.kind = close == ')' ? PyValue::Kind::kTuple : PyValue::Kind::kList;
    bool saw_comma = false;
    while (true) {
      SkipSpace();
      if (AtEnd()) return Error(std::string("unterminated ") + (close == ')' ? "tuple" : "list"));
      if (Peek() == close) {
        ++pos_;
        break;
      }
      if (v.items.size() >= max_items_) {
        return OutOfRangeError(context_ + ": a " + (close == ')' ? "tuple" : "list") +
                               " in the .npy header has more than " + std::to_string(max_items_) +
                               " items (the limit follows the dimension limit) at offset " + std::to_string(pos_));
      }
      POSEWATCH_ASSIGN_OR_RETURN(PyValue item, ParseValue(depth + 1));
      v.items.push_back(std::move(item));
      SkipSpace();
      if (AtEnd()) return Error(std::string("unterminated ") + (close == ')' ? "tuple" : "list"));
      if (Peek() == ',') {
        saw_comma = true;
        ++pos_;
      } else if (Peek() != close) {
        return Error(std::string("expected ',' or '") + close + "'");
      }
    }
    if (close == ')' && v.items.size() == 1 && !saw_comma) return std::move(v.items[0]);
    return v;
  }

  StatusOr<PyValue> ParseDict(int depth) {
    ++pos_;
    PyValue v;
    v.kind = PyValue::Kind::kDict;
    std::unordered_set<std::string> keys;
    while (true) {
      SkipSpace();
      if (AtEnd()) return Error("unterminated dict");
      if (Peek() == '}') {
        ++pos_;
        return v;
      }
      if (v.entries.size() >= max_items_) return Error("dict has more than " + std::to_string(max_items_) + " keys");
      if (Peek() != '\'' && Peek() != '"') return Error("dict keys must be strings");
      POSEWATCH_ASSIGN_OR_RETURN(PyValue key, ParseString());
      SkipSpace();
      if (AtEnd() || Peek() != ':') return Error("expected ':' after key '" + key.text + "'");
      ++pos_;
      POSEWATCH_ASSIGN_OR_RETURN(PyValue value, ParseValue(depth + 1));
      // A set, not a scan of the entries so far: a 1 MiB header can hold ~100 000 keys (kept linear).
      if (!keys.insert(key.text).second) return Error("duplicate key '" + key.text + "'");
      v.entries.emplace_back(key.text, std::move(value));
      SkipSpace();
      if (AtEnd()) return Error("unterminated dict");
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != '}') {
        return Error("expected ',' or '}'");
      }
    }
  }

  std::string_view text_;
  const std::string& context_;
  size_t max_items_;
  size_t pos_ = 0;
};

std::string ShapeRepr(const std::vector<int64_t>& shape) {
  // Python's repr of a tuple of ints: "()", "(3,)", "(2, 3)".
  std::string out = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) out += ", ";
    out += std::to_string(shape[i]);
  }
  if (shape.size() == 1) out += ",";
  return out + ")";
}

// The steps of ParseDescr after the byte order: the kind, the item size, the dtype they name.

// The kinds numpy has and posewatch does not read.
Status CheckSupportedKind(char kind, const std::string& context, const std::string& quoted) {
  switch (kind) {
    case 'O':
      return UnimplementedError(context + ": object arrays (descr " + quoted +
                                ", pickled Python objects) are not supported; store numeric or string arrays");
    case 'c':
      return UnimplementedError(context + ": complex dtype " + quoted + " is not supported");
    case 'M':
    case 'm':
      return UnimplementedError(context + ": datetime/timedelta dtype " + quoted + " is not supported");
    case 'V':
      return UnimplementedError(context + ": void/record dtype " + quoted + " is not supported");
    default:
      return Status::Ok();
  }
}

// The item size after the kind: decimal digits, guarded against overflow.
StatusOr<int64_t> ParseItemWidth(std::string_view rest, const std::string& context, const std::string& quoted) {
  if (rest.empty()) {
    return DataLossError(context + ": malformed .npy header: descr " + quoted + " has no item size");
  }
  int64_t width = 0;
  for (char c : rest) {
    if (!std::isdigit(static_cast<unsigned char>(c))) {
      return DataLossError(context + ": malformed .npy header: descr " + quoted + " is not a numpy type string");
    }
    if (width > (std::numeric_limits<int64_t>::max() - 9) / 10) {
      return OutOfRangeError(context + ": descr " + quoted + " declares an absurd item size");
    }
    width = width * 10 + (c - '0');
  }
  return width;
}

// The dtype and bytes per element of a kind and item size (byte order not yet applied).
StatusOr<Descr> DescrOf(char kind, int64_t width, const std::string& context, const std::string& quoted) {
  Descr out;
  const auto bad_size = [&]() {
    return DataLossError(context + ": malformed .npy header: descr " + quoted + " has an item size numpy does not use");
  };
  switch (kind) {
    case 'b':
      if (width != 1) return bad_size();
      out.dtype = DType::kBool;
      out.item_size = 1;
      break;
    case 'i':
    case 'u': {
      const bool is_signed = kind == 'i';
      if (width == 1) {
        out.dtype = is_signed ? DType::kInt8 : DType::kUInt8;
      } else if (width == 2) {
        out.dtype = is_signed ? DType::kInt16 : DType::kUInt16;
      } else if (width == 4) {
        out.dtype = is_signed ? DType::kInt32 : DType::kUInt32;
      } else if (width == 8) {
        out.dtype = is_signed ? DType::kInt64 : DType::kUInt64;
      } else {
        return bad_size();
      }
      out.item_size = width;
      break;
    }
    case 'f':
      if (width == 2) {
        out.dtype = DType::kFloat16;
      } else if (width == 4) {
        out.dtype = DType::kFloat32;
      } else if (width == 8) {
        out.dtype = DType::kFloat64;
      } else if (width == 12 || width == 16) {
        return UnimplementedError(context + ": extended-precision dtype " + quoted + " is not supported");
      } else {
        return bad_size();
      }
      out.item_size = width;
      break;
    case 'S':
    case 'a':
      if (width == 0) return DataLossError(context + ": malformed .npy header: zero-width string descr " + quoted);
      out.dtype = DType::kBytes;
      out.item_size = width;
      break;
    case 'U':
      if (width == 0) return DataLossError(context + ": malformed .npy header: zero-width string descr " + quoted);
      if (width > std::numeric_limits<int64_t>::max() / 4) {
        return OutOfRangeError(context + ": descr " + quoted + " declares an absurd item size");
      }
      out.dtype = DType::kUnicode;
      out.item_size = width * 4;
      break;
    default:
      return DataLossError(context + ": malformed .npy header: descr " + quoted + " is not a numpy type string");
  }
  return out;
}

}  // namespace

StatusOr<Descr> ParseDescr(std::string_view descr, const std::string& context, const NpyLimits& limits) {
  // Shortened: a 1 MiB descr must not become a 1 MiB error message (bench_io's long-descr row).
  constexpr size_t kShown = 40;
  std::string quoted = "'" + std::string(descr.substr(0, kShown));
  quoted += descr.size() > kShown ? "...' (" + std::to_string(descr.size()) + " characters)" : std::string("'");
  if (descr.empty()) return DataLossError(context + ": malformed .npy header: descr is an empty string");
  char order = '|';
  std::string_view rest = descr;
  if (rest[0] == '<' || rest[0] == '>' || rest[0] == '|' || rest[0] == '=') {
    order = rest[0];
    rest.remove_prefix(1);
  }
  if (rest.empty()) return DataLossError(context + ": malformed .npy header: descr " + quoted + " has no type");
  const char kind = rest[0];
  rest.remove_prefix(1);
  POSEWATCH_RETURN_IF_ERROR(CheckSupportedKind(kind, context, quoted));
  POSEWATCH_ASSIGN_OR_RETURN(const int64_t width, ParseItemWidth(rest, context, quoted));
  POSEWATCH_ASSIGN_OR_RETURN(Descr out, DescrOf(kind, width, context, quoted));
  if (out.item_size > limits.max_bytes) {
    return OutOfRangeError(context + ": descr " + quoted + " declares " + std::to_string(out.item_size) +
                           " bytes per element, above the limit of " + std::to_string(limits.max_bytes));
  }
  const bool multi_byte = out.dtype != DType::kBytes && out.item_size > 1;
  const bool stored_little = order == '<' || ((order == '=' || order == '|') && kHostLittleEndian);
  out.swap_bytes = multi_byte && stored_little != kHostLittleEndian;
  return out;
}

StatusOr<NpyHeader> ParseHeaderDict(std::string_view text, const std::string& context, const NpyLimits& limits) {
  LiteralParser parser(text, context,
                       std::max(kMinSequenceItems, static_cast<size_t>(std::max(limits.max_ndim, 0))));
  POSEWATCH_ASSIGN_OR_RETURN(PyValue dict, parser.ParseDocument());
  const std::string prefix = context + ": malformed .npy header: ";
  const PyValue* descr = nullptr;
  const PyValue* fortran = nullptr;
  const PyValue* shape = nullptr;
  for (const auto& [key, value] : dict.entries) {
    if (key == "descr") {
      descr = &value;
    } else if (key == "fortran_order") {
      fortran = &value;
    } else if (key == "shape") {
      shape = &value;
    } else {
      return DataLossError(prefix + "unexpected key '" + key + "' (expected exactly descr, fortran_order, shape)");
    }
  }
  for (const auto& [name, ptr] : {std::pair<const char*, const PyValue*>{"descr", descr},
                                  {"fortran_order", fortran}, {"shape", shape}}) {
    if (ptr == nullptr) return DataLossError(prefix + "missing key '" + name + "'");
  }
  NpyHeader header;
  if (descr->kind == PyValue::Kind::kList) {
    return UnimplementedError(context + ": structured dtype (descr is a list of fields) is not supported");
  }
  if (descr->kind != PyValue::Kind::kString) {
    return DataLossError(prefix + "descr must be a string, found " + KindName(descr->kind));
  }
  POSEWATCH_ASSIGN_OR_RETURN(header.descr, ParseDescr(descr->text, context, limits));
  if (fortran->kind != PyValue::Kind::kBool) {
    return DataLossError(prefix + "fortran_order must be True or False, found " + KindName(fortran->kind));
  }
  header.fortran_order = fortran->boolean;
  if (shape->kind != PyValue::Kind::kTuple) {
    return DataLossError(prefix + "shape must be a tuple of integers, found " + KindName(shape->kind));
  }
  if (static_cast<int64_t>(shape->items.size()) > limits.max_ndim) {
    return OutOfRangeError(context + ": shape has " + std::to_string(shape->items.size()) +
                           " dimensions, above the limit of " + std::to_string(limits.max_ndim));
  }
  for (size_t i = 0; i < shape->items.size(); ++i) {
    const PyValue& dim = shape->items[i];
    if (dim.kind != PyValue::Kind::kInt) {
      return DataLossError(prefix + "shape[" + std::to_string(i) + "] must be an integer, found " +
                           KindName(dim.kind));
    }
    if (dim.int_overflow) {
      return OutOfRangeError(context + ": shape[" + std::to_string(i) + "] does not fit in 64 bits");
    }
    if (dim.integer < 0) {
      return DataLossError(prefix + "shape[" + std::to_string(i) + "] is negative (" +
                           std::to_string(dim.integer) + ")");
    }
    header.shape.push_back(dim.integer);
  }
  return header;
}

StatusOr<int64_t> PayloadBytes(const std::vector<int64_t>& shape, int64_t item_size, const std::string& context,
                               const NpyLimits& limits) {
  // The nonzero extents are multiplied even when another extent is zero: numpy rejects such a shape
  // ("array is too big"), and the element count of (2^40, 2^40, 0) would overflow in every later product
  // over the shape (NpyArray's checks, the Fortran transpose's strides).
  bool has_zero = false;
  int64_t bytes = item_size;
  for (int64_t d : shape) {
    if (d == 0) {
      has_zero = true;
      continue;
    }
    if (bytes > std::numeric_limits<int64_t>::max() / d) {
      return OutOfRangeError(context + ": shape " + ShapeRepr(shape) + " with " + std::to_string(item_size) +
                             "-byte elements overflows 64-bit sizes");
    }
    bytes *= d;
  }
  if (has_zero) return int64_t{0};
  if (bytes > limits.max_bytes) {
    return OutOfRangeError(context + ": shape " + ShapeRepr(shape) + " with " + std::to_string(item_size) +
                           "-byte elements declares " + std::to_string(bytes) + " bytes, above the limit of " +
                           std::to_string(limits.max_bytes) + " (NpyLimits::max_bytes)");
  }
  return bytes;
}

std::string DescrString(DType dtype, int64_t item_size) {
  switch (dtype) {
    case DType::kBool: return "|b1";
    case DType::kInt8: return "|i1";
    case DType::kUInt8: return "|u1";
    case DType::kInt16: return "<i2";
    case DType::kUInt16: return "<u2";
    case DType::kInt32: return "<i4";
    case DType::kUInt32: return "<u4";
    case DType::kInt64: return "<i8";
    case DType::kUInt64: return "<u8";
    case DType::kFloat16: return "<f2";
    case DType::kFloat32: return "<f4";
    case DType::kFloat64: return "<f8";
    case DType::kBytes: return "|S" + std::to_string(item_size);
    case DType::kUnicode: return "<U" + std::to_string(item_size / 4);
  }
  throw std::logic_error("DescrString: unknown dtype");
}

std::string FormatNpyPrefix(DType dtype, int64_t item_size, const std::vector<int64_t>& shape) {
  // Mirrors numpy/lib/format.py (_write_array_header, _wrap_header) so that the bytes are identical.
  constexpr int kArrayAlign = 64;
  constexpr int kGrowthAxisMaxDigits = 21;
  std::string dict = "{'descr': '" + DescrString(dtype, item_size) + "', 'fortran_order': False, 'shape': " +
                     ShapeRepr(shape) + ", }";
  if (!shape.empty()) {
    const int digits = static_cast<int>(std::to_string(shape[0]).size());
    if (digits < kGrowthAxisMaxDigits) dict.append(static_cast<size_t>(kGrowthAxisMaxDigits - digits), ' ');
  }
  const int64_t hlen = static_cast<int64_t>(dict.size()) + 1;  // + '\n'
  const auto padding = [&](int length_field) {
    return kArrayAlign - ((kNpyMagicLength + 2 + length_field + hlen) % kArrayAlign);
  };
  // Version 1.0 stores the header length in 16 bits; numpy moves to 2.0 only when it does not fit.
  int length_field = 2;
  int major = 1;
  if (hlen + padding(2) > 65535) {
    length_field = 4;
    major = 2;
  }
  const int64_t padlen = padding(length_field);
  const uint32_t total = static_cast<uint32_t>(hlen + padlen);
  std::string out(kNpyMagic, kNpyMagicLength);
  out.push_back(static_cast<char>(major));
  out.push_back('\0');
  for (int i = 0; i < length_field; ++i) out.push_back(static_cast<char>((total >> (8 * i)) & 0xFF));
  out += dict;
  out.append(static_cast<size_t>(padlen), ' ');
  out.push_back('\n');
  return out;
}

}  // namespace posewatch::io::internal
