#include "synth/fast_png.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>
#include <queue>
#include <vector>

namespace posewatch::synth::internal {
namespace {

// ---------------------------------------------------------------------------------------------------------
// A literal-only deflate encoder (RFC 1951 dynamic-Huffman blocks without LZ77 matches). It produces what zlib
// produces with Z_HUFFMAN_ONLY, with a tighter inner loop: one table lookup and a 64-bit bit buffer per byte.

class BitWriter {
 public:
  explicit BitWriter(std::string* out) : out_(out) {}
  // Appends the low `n` bits of `bits` (n <= 32), least significant first.
  void Put(uint64_t bits, int n) {
    acc_ |= bits << fill_;
    fill_ += n;
    if (fill_ >= 32) {
      const uint32_t w = static_cast<uint32_t>(acc_);
      char b[4] = {static_cast<char>(w), static_cast<char>(w >> 8), static_cast<char>(w >> 16), static_cast<char>(w >> 24)};
      out_->append(b, 4);
      acc_ >>= 32;
      fill_ -= 32;
    }
  }
  // Pads to a byte boundary and flushes.
  void Finish() {
    while (fill_ > 0) {
      out_->push_back(static_cast<char>(acc_ & 0xFF));
      acc_ >>= 8;
      fill_ = fill_ > 8 ? fill_ - 8 : 0;
    }
  }

 private:
  std::string* out_;
  uint64_t acc_ = 0;
  int fill_ = 0;
};

// Huffman code lengths for `freq` (symbols with freq 0 get length 0), limited to `max_len` bits by repeatedly
// flattening the distribution (halving counts, keeping used symbols at >= 1) until the tree fits. At least two
// symbols must be used (callers guarantee it).
std::vector<uint8_t> CodeLengths(std::vector<uint64_t> freq, int max_len) {
  const int n = static_cast<int>(freq.size());
  std::vector<uint8_t> len(static_cast<size_t>(n), 0);
  for (;;) {
    // Standard Huffman construction with a min-heap over (weight, node).
    struct Node {
      uint64_t w;
      int id;
    };
    auto cmp = [](const Node& a, const Node& b) { return a.w != b.w ? a.w > b.w : a.id > b.id; };
    std::priority_queue<Node, std::vector<Node>, decltype(cmp)> heap(cmp);
    std::vector<int> parent(static_cast<size_t>(2 * n), -1);
    int next = n;
    for (int s = 0; s < n; ++s) {
      if (freq[static_cast<size_t>(s)] > 0) heap.push({freq[static_cast<size_t>(s)], s});
    }
    while (heap.size() > 1) {
      const Node a = heap.top();
      heap.pop();
      const Node b = heap.top();
      heap.pop();
      parent[static_cast<size_t>(a.id)] = next;
      parent[static_cast<size_t>(b.id)] = next;
      heap.push({a.w + b.w, next++});
    }
    int longest = 0;
    for (int s = 0; s < n; ++s) {
      if (freq[static_cast<size_t>(s)] == 0) {
        len[static_cast<size_t>(s)] = 0;
        continue;
      }
      int d = 0;
      for (int p = parent[static_cast<size_t>(s)]; p >= 0; p = parent[static_cast<size_t>(p)]) ++d;
      len[static_cast<size_t>(s)] = static_cast<uint8_t>(d);
      longest = std::max(longest, d);
    }
    if (longest <= max_len) return len;
    for (auto& f : freq) {
      if (f > 0) f = std::max<uint64_t>(1, f >> 1);
    }
  }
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
    BitWriter bw(&out);
    constexpr size_t kBlock = size_t{128} << 10;  // statistics are re-fitted every 128 KiB
    for (size_t off = 0; off < raw_size; off += kBlock) {
      const size_t n = std::min(kBlock, raw_size - off);
      WriteBlock(raw.get() + off, n, off + n == raw_size, &bw);
    }
    bw.Finish();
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
