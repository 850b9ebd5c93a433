// Fuzzes ReadImageSize (io/image_header.h), which reads image files named by datasets: the input is the file.
// Properties: it never crashes; a size it returns has both sides in [1, 2^20]; an error is kNotFound (never, the
// file exists), kDataLoss or kUnimplemented and its message starts with the path; kUnimplemented only for files
// that start neither like a PNG nor like a JPEG.
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "posewatch/io/image_header.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const std::string path = fuzz::WriteScratch("image.bin", bytes);
  base::StatusOr<io::ImageSize> s = io::ReadImageSize(path);
  if (s.ok()) {
    FUZZ_CHECK(s->width >= 1 && s->width <= (1 << 20) && s->height >= 1 && s->height <= (1 << 20),
               std::to_string(s->width) + "x" + std::to_string(s->height));
    return 0;
  }
  const base::StatusCode code = s.status().code();
  FUZZ_CHECK(code == base::StatusCode::kDataLoss || code == base::StatusCode::kUnimplemented, s.status().ToString());
  FUZZ_CHECK(s.status().message().rfind(path, 0) == 0, "message does not start with the path: " + s.status().message());
  const bool png = bytes.size() >= 8 && bytes.substr(0, 8) == std::string_view("\x89PNG\r\n\x1a\n", 8);
  const bool jpeg = bytes.size() >= 3 && bytes.substr(0, 3) == std::string_view("\xFF\xD8\xFF", 3);
  FUZZ_CHECK((code == base::StatusCode::kUnimplemented) == !(png || jpeg), s.status().ToString());
  return 0;
}
