// io/npy_reader.h (private) — decoding a .npy stream from any byte source with checked sizes.
//
// The reader never trusts the header: it checks the declared payload against the limits and against the bytes
// the source holds before it allocates, then reads the payload straight into the array's buffer.
#pragma once

#include <cstdint>
#include <string>

#include "posewatch/base/status.h"
#include "posewatch/io/npy.h"

namespace posewatch::io::internal {

/// A forward-only stream of a known total size (a file, a zip member, a memory buffer).
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  /// Total number of bytes in the stream, known before reading (file size, zip directory size).
  virtual int64_t size() const = 0;
  /// Reads exactly `n` bytes into `dst`. Errors: kDataLoss (short read, CRC mismatch, corrupt data).
  virtual base::Status Read(void* dst, int64_t n) = 0;
  /// Called after the payload: verifies that nothing remains and lets the source run its integrity checks
  /// (a zip member's CRC is checked at its end). Errors: kDataLoss.
  virtual base::Status Finish() = 0;
};

/// Reads one .npy stream. Errors as documented in npy.h; every message starts with `context`.
base::StatusOr<NpyArray> ReadNpyFromSource(ByteSource& source, const std::string& context,
                                           const NpyLimits& limits);

}  // namespace posewatch::io::internal
