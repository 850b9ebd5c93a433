#include "synth/fast_png.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>
#include <vector>

namespace posewatch::synth::internal {
namespace {

// ---------------------------------------------------------------------------------------------------------
// A literal-only deflate encoder (RFC 1951 dynamic-Huffman blocks without LZ77 matches). It produces what zlib
// produces with Z_HUFFMAN_ONLY, with a tighter inner loop: one table lookup and a 64-bit bit buffer per byte.

// Writes bits least-significant first into a caller-provided buffer that is large enough (no bounds checks in
// the inner loop; EncodePngFast sizes it for the worst case of 15 bits per byte).
class BitWriter {
 public:
  explicit BitWriter(uint8_t* out) : begin_(out), out_(out) {}
  // Appends the low `n` bits of `bits` (n <= 32).
  void Put(uint64_t bits, int n) {
    acc_ |= bits << fill_;
    fill_ += n;
    if (fill_ >= 32) {
      const uint32_t w = static_cast<uint32_t>(acc_);
      out_[0] = static_cast<uint8_t>(w);
      out_[1] = static_cast<uint8_t>(w >> 8);
      out_[2] = static_cast<uint8_t>(w >> 16);
      out_[3] = static_cast<uint8_t>(w >> 24);
      out_ += 4;
      acc_ >>= 32;
      fill_ -= 32;
    }
  }
  // Pads to a byte boundary and flushes; returns the number of bytes written.
  size_t Finish() {
    while (fill_ > 0) {
      *out_++ = static_cast<uint8_t>(acc_ & 0xFF);
      acc_ >>= 8;
      fill_ = fill_ > 8 ? fill_ - 8 : 0;
    }
    return static_cast<size_t>(out_ - begin_);
  }

 private:
  uint8_t* begin_;
  uint8_t* out_;
  uint64_t acc_ = 0;
  int fill_ = 0;
};

// Huffman code lengths for `freq` (symbols with freq 0 get length 0), limited to `max_len` bits. The optimal
// unrestricted lengths come from the usual two-queue construction; over-long codes are then shortened with the
// counting method of JPEG's Annex K.3 (move pairs of the deepest leaves up, a shorter leaf down), and the
// lengths are handed back to the symbols in order of frequency. At least two symbols must be used.
std::vector<uint8_t> CodeLengths(const std::vector<uint64_t>& freq, int max_len) {
  const int n = static_cast<int>(freq.size());
  std::vector<int> used;
  for (int s = 0; s < n; ++s) {
    if (freq[static_cast<size_t>(s)] > 0) used.push_back(s);
  }
  // Most frequent first; ties by symbol for determinism.
  std::sort(used.begin(), used.end(), [&](int a, int b) {
    return freq[static_cast<size_t>(a)] != freq[static_cast<size_t>(b)] ? freq[static_cast<size_t>(a)] > freq[static_cast<size_t>(b)]
                                                                        : a < b;
  });
  const int m = static_cast<int>(used.size());
  std::vector<uint8_t> len(static_cast<size_t>(n), 0);
  if (m == 0) return len;
  if (m == 1) {
    len[static_cast<size_t>(used[0])] = 1;
    return len;
  }
  // Two-queue Huffman over the leaves in increasing weight (reverse of `used`).
  std::vector<uint64_t> weight(static_cast<size_t>(2 * m));
  std::vector<int> parent(static_cast<size_t>(2 * m), -1);
  for (int i = 0; i < m; ++i) weight[static_cast<size_t>(i)] = freq[static_cast<size_t>(used[static_cast<size_t>(m - 1 - i)])];
  int leaf = 0, inner = m, next = m;
  auto take = [&]() {
    if (leaf < m && (inner >= next || weight[static_cast<size_t>(leaf)] <= weight[static_cast<size_t>(inner)])) return leaf++;
    return inner++;
  };
  while (next < 2 * m - 1) {
    const int a = take(), b = take();
    weight[static_cast<size_t>(next)] = weight[static_cast<size_t>(a)] + weight[static_cast<size_t>(b)];
    parent[static_cast<size_t>(a)] = parent[static_cast<size_t>(b)] = next++;
  }
  std::vector<int> depth(static_cast<size_t>(2 * m - 1), 0);
  for (int v = 2 * m - 3; v >= 0; --v) depth[static_cast<size_t>(v)] = depth[static_cast<size_t>(parent[static_cast<size_t>(v)])] + 1;
  std::vector<int> count(64, 0);
  for (int i = 0; i < m; ++i) ++count[static_cast<size_t>(std::min(63, depth[static_cast<size_t>(i)]))];
  for (int i = 63; i > max_len; --i) {
    while (count[static_cast<size_t>(i)] > 0) {
      int j = i - 2;
      while (j > 0 && count[static_cast<size_t>(j)] == 0) --j;
      count[static_cast<size_t>(i)] -= 2;      // two leaves of depth i ...
      count[static_cast<size_t>(i - 1)] += 1;  // ... one moves up to replace their parent,
      count[static_cast<size_t>(j + 1)] += 2;  // the other hangs with a former leaf of depth j below it
      count[static_cast<size_t>(j)] -= 1;
    }
  }
  // Shortest lengths to the most frequent symbols.
  int k = 0;
  for (int l = 1; l <= max_len; ++l) {
    for (int c = 0; c < count[static_cast<size_t>(l)]; ++c) len[static_cast<size_t>(used[static_cast<size_t>(k++)])] = static_cast<uint8_t>(l);
  }
  return len;
}

// Canonical codes (RFC 1951 §3.2.2), bit-reversed for the LSB-first stream.
std::vector<uint32_t> CanonicalCodes(const std::vector<uint8_t>& len) {
  std::array<int, 16> count{};
  for (uint8_t l : len) ++count[l];
  count[0] = 0;
  std::array<uint32_t, 16> next{};
  uint32_t code = 0;
  for (int bits = 1; bits < 16; ++bits) {
    code = (code + static_cast<uint32_t>(count[static_cast<size_t>(bits - 1)])) << 1;
    next[static_cast<size_t>(bits)] = code;
  }
  std::vector<uint32_t> out(len.size(), 0);
  for (size_t s = 0; s < len.size(); ++s) {
    const int l = len[s];
    if (l == 0) continue;
    uint32_t c = next[static_cast<size_t>(l)]++, r = 0;
    for (int i = 0; i < l; ++i) {
      r = (r << 1) | (c & 1);
      c >>= 1;
    }
    out[s] = r;
  }
  return out;
}

// One dynamic-Huffman block of literals followed by end-of-block.
void WriteBlock(const uint8_t* data, size_t size, bool final_block, BitWriter* bw) {
  std::vector<uint64_t> freq(257, 0);
  for (size_t i = 0; i < size; ++i) ++freq[data[i]];
  freq[256] = 1;  // end of block
  if (size == 0 || std::count_if(freq.begin(), freq.begin() + 256, [](uint64_t f) { return f > 0; }) == 0) {
    freq[0] = std::max<uint64_t>(freq[0], 1);  // a code needs two symbols
  }
  const std::vector<uint8_t> lit_len = CodeLengths(freq, 15);
  const std::vector<uint32_t> lit_code = CanonicalCodes(lit_len);

  // Code lengths of the 257 literal/length codes and of one (unused) distance code, sent as symbols 0..15 of the
  // code-length alphabet.
  std::vector<uint8_t> lengths(lit_len.begin(), lit_len.end());
  lengths.push_back(0);  // the distance code: unused
  std::vector<uint64_t> cl_freq(19, 0);
  for (uint8_t l : lengths) ++cl_freq[l];
  if (std::count_if(cl_freq.begin(), cl_freq.end(), [](uint64_t f) { return f > 0; }) < 2) {
    cl_freq[cl_freq[0] > 0 ? 1 : 0] += 1;  // keep the code-length code a valid (two-symbol) code
  }
  const std::vector<uint8_t> cl_len = CodeLengths(cl_freq, 7);
  const std::vector<uint32_t> cl_code = CanonicalCodes(cl_len);
  static const int kOrder[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};

  bw->Put(final_block ? 1 : 0, 1);
  bw->Put(2, 2);   // BTYPE = dynamic Huffman
  bw->Put(0, 5);   // HLIT: 257 literal/length codes
  bw->Put(0, 5);   // HDIST: 1 distance code
  bw->Put(15, 4);  // HCLEN: all 19 code-length codes
  for (int k : kOrder) bw->Put(cl_len[static_cast<size_t>(k)], 3);
  for (uint8_t l : lengths) bw->Put(cl_code[l], cl_len[l]);

  // The data: batch four symbols per Put when they fit (each code is at most 15 bits).
  size_t i = 0;
  for (; i + 2 <= size; i += 2) {
    const uint8_t a = data[i], b = data[i + 1];
    bw->Put(lit_code[a] | (static_cast<uint64_t>(lit_code[b]) << lit_len[a]), lit_len[a] + lit_len[b]);
  }
  for (; i < size; ++i) bw->Put(lit_code[data[i]], lit_len[data[i]]);
  bw->Put(lit_code[256], lit_len[256]);
}

void PutU32(std::string* out, uint32_t v) {
  out->push_back(static_cast<char>(v >> 24));
  out->push_back(static_cast<char>(v >> 16));
  out->push_back(static_cast<char>(v >> 8));
  out->push_back(static_cast<char>(v));
}

// Appends a PNG chunk whose data already sits at the end of `out` (from `data_start`).
void CloseChunk(std::string* out, size_t length_pos) {
  const size_t type_pos = length_pos + 4;
  const uint32_t length = static_cast<uint32_t>(out->size() - type_pos - 4);
  for (int k = 0; k < 4; ++k) (*out)[length_pos + static_cast<size_t>(k)] = static_cast<char>(length >> (24 - 8 * k));
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(out->data() + type_pos), static_cast<uInt>(length + 4));
  PutU32(out, static_cast<uint32_t>(crc));
}

size_t OpenChunk(std::string* out, const char type[4]) {
  const size_t pos = out->size();
  PutU32(out, 0);  // length, patched by CloseChunk
  out->append(type, 4);
  return pos;
}

}  // namespace

base::StatusOr<std::string> EncodePngFast(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return base::InvalidArgumentError("EncodePngFast: expected a non-empty CV_8UC3 image");
  }
  const int w = bgr.cols, h = bgr.rows;
  const size_t row_bytes = static_cast<size_t>(w) * 3;
  const size_t stride = row_bytes + 1;
  const size_t raw_size = stride * static_cast<size_t>(h);
  std::unique_ptr<uint8_t[]> raw(new uint8_t[raw_size]);  // fully overwritten: no zero fill
  std::vector<uint8_t> prev(row_bytes, 0), cur(row_bytes);
  for (int r = 0; r < h; ++r) {
    const uint8_t* src = bgr.ptr<uint8_t>(r);
    for (int c = 0; c < w; ++c) {  // BGR -> RGB
      cur[3 * static_cast<size_t>(c)] = src[3 * c + 2];
      cur[3 * static_cast<size_t>(c) + 1] = src[3 * c + 1];
      cur[3 * static_cast<size_t>(c) + 2] = src[3 * c];
    }
    uint8_t* dst = raw.get() + stride * static_cast<size_t>(r);
    dst[0] = 2;  // filter type Up
    for (size_t i = 0; i < row_bytes; ++i) dst[1 + i] = static_cast<uint8_t>(cur[i] - prev[i]);
    prev.swap(cur);
  }

  std::string out;
  out.reserve(raw_size / 2 + 1024);
  static const char kSignature[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  out.append(kSignature, 8);
  {
    const size_t pos = OpenChunk(&out, "IHDR");
    PutU32(&out, static_cast<uint32_t>(w));
    PutU32(&out, static_cast<uint32_t>(h));
    const char rest[5] = {8, 2, 0, 0, 0};  // bit depth 8, colour type RGB, deflate, filter 0, no interlace
    out.append(rest, 5);
    CloseChunk(&out, pos);
  }
  {
    const size_t pos = OpenChunk(&out, "IDAT");
    out.push_back(static_cast<char>(0x78));  // zlib header: deflate, 32 KiB window, no dictionary
    out.push_back(static_cast<char>(0x01));
    // Worst case: 15 bits per byte, plus a header of < 200 bytes per block.
    constexpr size_t kBlock = size_t{128} << 10;  // statistics are re-fitted every 128 KiB
    const size_t capacity = raw_size * 2 + (raw_size / kBlock + 1) * 256 + 64;
    std::unique_ptr<uint8_t[]> z(new uint8_t[capacity]);
    BitWriter bw(z.get());
    for (size_t off = 0; off < raw_size; off += kBlock) {
      const size_t n = std::min(kBlock, raw_size - off);
      WriteBlock(raw.get() + off, n, off + n == raw_size, &bw);
    }
    const size_t zsize = bw.Finish();
    out.append(reinterpret_cast<const char*>(z.get()), zsize);
    const uLong adler = adler32(adler32(0L, Z_NULL, 0), raw.get(), static_cast<uInt>(raw_size));
    PutU32(&out, static_cast<uint32_t>(adler));
    CloseChunk(&out, pos);
  }
  {
    const size_t pos = OpenChunk(&out, "IEND");
    CloseChunk(&out, pos);
  }
  return out;
}

}  // namespace posewatch::synth::internal
