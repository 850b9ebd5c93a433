// Fuzzes the MOT-challenge box reader of `watch --boxes` (video::MotBoxesDetector::Open, then Detect).
//
//   make fuzz FUZZERS=mot_boxes             # seeds: fuzz/corpus/mot_boxes (fuzz/make_seeds.py)
//
// Properties: no crash, no exception, no undefined float -> integer cast (UBSan); an error is kDataLoss naming the
// file and under 4 KiB (fields are quoted, NUL bytes escaped); every box read is finite, has a positive size and
// coordinates within kMaxMotCoordinatePx; Detect over the first frames answers, and InputBeyondVideo too.
#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "posewatch/video/person_detector.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      fuzz::WriteScratch("boxes.txt", std::string_view(reinterpret_cast<const char*>(data), size));
  auto d = video::MotBoxesDetector::Open(path, {});
  if (!d.ok()) {
    FUZZ_CHECK(d.status().code() == base::StatusCode::kDataLoss, "unexpected code: " + d.status().ToString().substr(0, 300));
    FUZZ_CHECK(d.status().message().find(path) != std::string::npos,
               "error does not name the file: " + d.status().ToString().substr(0, 300));
    FUZZ_CHECK(d.status().message().size() < fuzz::kMaxMessageBytes,
               "message of " + std::to_string(d.status().message().size()) + " bytes");
    return 0;
  }
  const cv::Mat frame(4, 4, CV_8UC3, cv::Scalar(0, 0, 0));
  constexpr double kMax = video::MotBoxesDetector::kMaxMotCoordinatePx;
  for (int64_t f = 0; f < 8; ++f) {
    auto boxes = (*d)->Detect(frame, f);
    FUZZ_CHECK(boxes.ok(), boxes.status().ToString());
    for (const video::Box& b : *boxes) {
      FUZZ_CHECK(std::isfinite(b.x) && std::isfinite(b.y) && std::isfinite(b.score), "a box that is not finite");
      FUZZ_CHECK(b.width > 0 && b.height > 0, "a box without area");
      FUZZ_CHECK(std::abs(b.x) <= kMax && std::abs(b.y) <= kMax && b.width <= kMax && b.height <= kMax,
                 "a box beyond the coordinate cap");
    }
  }
  const std::string note = (*d)->InputBeyondVideo(3);
  FUZZ_CHECK(note.size() < fuzz::kMaxMessageBytes, "warning of " + std::to_string(note.size()) + " bytes");
  return 0;
}
