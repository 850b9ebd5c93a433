// posewatch/io/image_header.h — an image's width and height from its file header, without decoding the pixels.
//
// `posewatch losses` and the trainers compare a ground-truth mask with its image; they need the image's size,
// not its pixels (decoding a PNG costs milliseconds per sample, its header microseconds). PNG (the IHDR chunk)
// and baseline/progressive JPEG (the first SOFn marker) are read from their headers; any other format gives
// kUnimplemented so that the caller can decode instead.
//
//   POSEWATCH_ASSIGN_OR_RETURN(io::ImageSize size, io::ReadImageSize("images/000001.png"));
//   if (mask.cols != size.width || mask.rows != size.height) { ... }
//
// Contract: reads at most the first 1 MiB of the file (a JPEG whose SOF lies further is kDataLoss). Errors:
// kNotFound (no such file), kDataLoss (a PNG or JPEG header that is truncated or malformed, or a zero or
// absurd (> 2^20) side, naming the file and what was wrong), kUnimplemented (another format, naming the file).
// Every message starts with the path. Thread-safety: a pure function.
#pragma once

#include <string>

#include "posewatch/base/status.h"

namespace posewatch::io {

struct ImageSize {
  int width = 0;   ///< pixels
  int height = 0;  ///< pixels
};

/// The width and height recorded in the header of the PNG or JPEG file at `path`; errors as in the file comment.
base::StatusOr<ImageSize> ReadImageSize(const std::string& path);

}  // namespace posewatch::io
