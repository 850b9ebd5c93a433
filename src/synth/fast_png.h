// src/synth/fast_png.h — private: a fast, deterministic PNG encoder for 8-bit colour images.
//
// Generating a split is dominated by PNG encoding when it goes through libpng's adaptive filter search and
// zlib's LZ77 (about 20 ms per 640x480 image on the development machine, more than the rest of a sample).
// This encoder uses the "Up" filter on every row and zlib's Huffman-only deflate strategy: about 3x faster,
// and smaller files than OpenCV's level-1 output for rendered images with sensor noise. Output is a standard
// PNG (8-bit RGB, no interlace) that every decoder reads; the same pixels always give the same bytes.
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
