// src/io/image_header.cc — PNG / JPEG sizes from their headers (see image_header.h).
#include "posewatch/io/image_header.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <vector>

namespace posewatch::io {
namespace {

constexpr size_t kFirstRead = size_t{64} << 10;     // a PNG's IHDR and most JPEG SOFs lie here
constexpr size_t kMaxHeaderBytes = size_t{1} << 20;  // a JPEG with large EXIF / ICC segments before its SOF
constexpr uint32_t kMaxSide = uint32_t{1} << 20;

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
uint32_t BigEndian16(const unsigned char* p) { return (uint32_t{p[0]} << 8) | uint32_t{p[1]}; }

base::StatusOr<ImageSize> Checked(const std::string& path, const char* format, uint32_t w, uint32_t h) {
  if (w == 0 || h == 0 || w > kMaxSide || h > kMaxSide) {
    return base::DataLossError(path + ": " + format + " header gives a size of " + std::to_string(w) + "x" +
                               std::to_string(h) + ", expected sides in [1, " + std::to_string(kMaxSide) + "]");
  }
  return ImageSize{static_cast<int>(w), static_cast<int>(h)};
}

base::StatusOr<ImageSize> PngSize(const std::string& path, const std::vector<unsigned char>& b) {
  // Signature (8), then the IHDR chunk: length (4), "IHDR" (4), width (4), height (4).
  if (b.size() < 24) return base::DataLossError(path + ": PNG header truncated (" + std::to_string(b.size()) + " bytes)");
  if (b[12] != 'I' || b[13] != 'H' || b[14] != 'D' || b[15] != 'R') {
    return base::DataLossError(path + ": PNG's first chunk is not IHDR");
  }
  return Checked(path, "PNG", BigEndian32(&b[16]), BigEndian32(&b[20]));
}

base::StatusOr<ImageSize> JpegSize(const std::string& path, const std::vector<unsigned char>& b) {
  size_t i = 2;  // after SOI
  while (true) {
    while (i < b.size() && b[i] != 0xFF) ++i;      // to the next marker (skips entropy-coded bytes of a bad file)
    while (i < b.size() && b[i] == 0xFF) ++i;      // fill bytes
    if (i >= b.size()) break;
    const unsigned char m = b[i++];
    if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;  // markers without a length
    if (m == 0xD9 || m == 0xDA) break;                                   // EOI / SOS before any SOF
    if (i + 2 > b.size()) break;
    const uint32_t len = BigEndian16(&b[i]);
    if (len < 2) {
      char name[8];
      std::snprintf(name, sizeof name, "FF%02X", m);
      return base::DataLossError(path + ": JPEG marker " + name + " has length " + std::to_string(len) +
                                 ", expected >= 2");
    }
    const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (sof) {
      // length (2), precision (1), height (2), width (2)
      if (i + 7 > b.size()) break;
      return Checked(path, "JPEG", BigEndian16(&b[i + 5]), BigEndian16(&b[i + 3]));
    }
    i += len;
  }
  return base::DataLossError(path + ": JPEG has no frame header (SOF) in its first " + std::to_string(b.size()) +
                             " bytes");
}

}  // namespace

base::StatusOr<ImageSize> ReadImageSize(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return base::NotFoundError(path + ": no such file (or not readable)");
  std::vector<unsigned char> b(kFirstRead);
  f.read(reinterpret_cast<char*>(b.data()), static_cast<std::streamsize>(b.size()));
  b.resize(static_cast<size_t>(f.gcount()));
  static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (b.size() >= 8 && std::equal(kPng, kPng + 8, b.begin())) return PngSize(path, b);
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) {
    base::StatusOr<ImageSize> size = JpegSize(path, b);
    if (size.ok() || b.size() < kFirstRead) return size;
    // The SOF lies beyond the first read: read on, up to the limit.
    const size_t have = b.size();
    b.resize(kMaxHeaderBytes);
    f.read(reinterpret_cast<char*>(b.data() + have), static_cast<std::streamsize>(b.size() - have));
    b.resize(have + static_cast<size_t>(f.gcount()));
    return JpegSize(path, b);
  }
  return base::UnimplementedError(path + ": neither PNG nor JPEG; its size cannot be read from the header");
}

}  // namespace posewatch::io
