// src/video/watch_report.h (private) — the HTML page of `posewatch watch` from what the loop kept.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/monitors/suite.h"
#include "posewatch/video/watch.h"

namespace posewatch::video {

/// One person-frame as the page needs it.
struct PersonRow {
  int64_t frame = 0;
  int64_t track_id = 0;
  double real_iou = NAN;
  monitors::Decision decision = monitors::Decision::kNoThreshold;
  std::vector<double> badness;        // per monitor, NaN when invalid
  std::vector<double> predicted_iou;  // per monitor, NaN when not predicted
};

/// A crop (BGR, silhouette blended) with its caption.
struct GalleryCrop {
  cv::Mat image;
  std::string caption;
};

/// Writes out_dir/crops/*.png and out_dir/index.html. Errors: kInternal (PNG encoding), the report's.
base::Status WriteWatchReport(const WatchOptions& options, const WatchSummary& summary,
                              const std::vector<PersonRow>& rows, const std::vector<GalleryCrop>& accepted,
                              const std::vector<GalleryCrop>& rejected);

}  // namespace posewatch::video
