// src/synth/fast_png.h — private: a fast, deterministic PNG encoder for 8-bit colour images.
//
// Generating a split is dominated by PNG encoding when it goes through libpng's adaptive filter search and
// zlib's LZ77 (about 20 ms per 640x480 image on the development machine, more than the rest of a sample).
// This encoder uses the "Up" filter on every row and its own literal-only deflate (dynamic-Huffman blocks of
// 128 KiB, no LZ77 matches: what zlib's Z_HUFFMAN_ONLY strategy produces, with a tighter inner loop), with
// zlib's adler32/crc32. About 6x faster than cv::imencode at level 1 for the same file size on rendered images
// with sensor noise (flat images compress worse: at least 1 bit per byte). The output is a standard PNG (8-bit
// RGB, no interlace) that every decoder reads; the same pixels always give the same bytes.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

#include "posewatch/base/status.h"

namespace posewatch::synth::internal {

/// Encodes a CV_8UC3 BGR image as an 8-bit RGB PNG. Errors: kInvalidArgument (empty or wrong type),
/// kInternal (zlib failure).
base::StatusOr<std::string> EncodePngFast(const cv::Mat& bgr);

}  // namespace posewatch::synth::internal
