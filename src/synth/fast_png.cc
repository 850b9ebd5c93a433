#include "synth/fast_png.h"

#include <zlib.h>

#include <memory>
#include <vector>

namespace posewatch::synth::internal {
namespace {

void PutU32(std::string* out, uint32_t v) {
  out->push_back(static_cast<char>(v >> 24));
  out->push_back(static_cast<char>(v >> 16));
  out->push_back(static_cast<char>(v >> 8));
  out->push_back(static_cast<char>(v));
}

void PutChunk(std::string* out, const char type[4], const uint8_t* data, size_t size) {
  PutU32(out, static_cast<uint32_t>(size));
  const size_t start = out->size();
  out->append(type, 4);
  if (size > 0) out->append(reinterpret_cast<const char*>(data), size);
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(out->data() + start), static_cast<uInt>(size + 4));
  PutU32(out, static_cast<uint32_t>(crc));
}

}  // namespace

base::StatusOr<std::string> EncodePngFast(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return base::InvalidArgumentError("EncodePngFast: expected a non-empty CV_8UC3 image");
  }
  const int w = bgr.cols, h = bgr.rows;
  const size_t stride = static_cast<size_t>(w) * 3 + 1;
  const size_t raw_size = stride * static_cast<size_t>(h);
  std::unique_ptr<uint8_t[]> raw(new uint8_t[raw_size]);  // fully overwritten: no zero fill
  std::vector<uint8_t> prev(static_cast<size_t>(w) * 3, 0), cur(static_cast<size_t>(w) * 3);
  for (int r = 0; r < h; ++r) {
    const uint8_t* src = bgr.ptr<uint8_t>(r);
    for (int c = 0; c < w; ++c) {  // BGR -> RGB
      cur[3 * c] = src[3 * c + 2];
      cur[3 * c + 1] = src[3 * c + 1];
      cur[3 * c + 2] = src[3 * c];
    }
    uint8_t* dst = raw.get() + stride * static_cast<size_t>(r);
    dst[0] = 2;  // filter type Up
    for (size_t i = 0; i < cur.size(); ++i) dst[1 + i] = static_cast<uint8_t>(cur[i] - prev[i]);
    prev.swap(cur);
  }
  z_stream zs{};
  if (deflateInit2(&zs, 1, Z_DEFLATED, 15, 8, Z_HUFFMAN_ONLY) != Z_OK) {
    return base::InternalError("EncodePngFast: deflateInit2 failed");
  }
  const size_t z_capacity = deflateBound(&zs, static_cast<uLong>(raw_size));
  std::unique_ptr<uint8_t[]> z(new uint8_t[z_capacity]);
  zs.next_in = raw.get();
  zs.avail_in = static_cast<uInt>(raw_size);
  zs.next_out = z.get();
  zs.avail_out = static_cast<uInt>(z_capacity);
  const int rc = deflate(&zs, Z_FINISH);
  const size_t zsize = zs.total_out;
  deflateEnd(&zs);
  if (rc != Z_STREAM_END) return base::InternalError("EncodePngFast: deflate failed (" + std::to_string(rc) + ")");

  std::string out;
  out.reserve(zsize + 64);
  static const char kSignature[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  out.append(kSignature, 8);
  uint8_t ihdr[13] = {static_cast<uint8_t>(w >> 24), static_cast<uint8_t>(w >> 16), static_cast<uint8_t>(w >> 8),
                      static_cast<uint8_t>(w),       static_cast<uint8_t>(h >> 24), static_cast<uint8_t>(h >> 16),
                      static_cast<uint8_t>(h >> 8),  static_cast<uint8_t>(h),       8,  // bit depth
                      2,                                                                // colour type RGB
                      0, 0, 0};                                                         // deflate, filter 0, no interlace
  PutChunk(&out, "IHDR", ihdr, sizeof(ihdr));
  PutChunk(&out, "IDAT", z.get(), zsize);
  PutChunk(&out, "IEND", nullptr, 0);
  return out;
}

}  // namespace posewatch::synth::internal
