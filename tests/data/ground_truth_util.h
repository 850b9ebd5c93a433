// tests/data/ground_truth_util.h — blanking every ground-truth array of a split, for the "the estimator never
// reads ground truth" tests.
#pragma once

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cstring>
#include <set>
#include <string>

#include "posewatch/io/npy.h"

namespace posewatch::data::testing {

/// Rewrites DIR/dataset.npz with S, part, pose and shape set to zero, and every mask PNG listed in `maskname`
/// with an all-black image of the same size. Returns the number of arrays zeroed (4 for a synthetic split).
inline int ZeroGroundTruth(const std::string& dir) {
  const std::set<std::string> gt_keys = {"S", "part", "pose", "shape"};
  auto npz = io::NpzReader::Open(dir + "/dataset.npz");
  EXPECT_TRUE(npz.ok()) << npz.status().ToString();
  if (!npz.ok()) return 0;
  io::NpzWriter out;
  int zeroed = 0;
  for (const std::string& key : npz->keys()) {
    auto a = npz->Read(key);
    EXPECT_TRUE(a.ok()) << a.status().ToString();
    if (!a.ok()) return 0;
    io::NpyArray array = std::move(*a);
    if (gt_keys.count(key)) {
      std::memset(array.mutable_data(), 0, static_cast<size_t>(array.num_bytes()));
      ++zeroed;
    }
    out.Add(key, std::move(array));
  }
  auto masks = npz->GetStrings("maskname", {-1});
  EXPECT_TRUE(masks.ok());
  for (const std::string& m : *masks) {
    const std::string path = dir + "/" + m;
    cv::Mat mask = cv::imread(path, cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(mask.empty()) << path;
    cv::Mat black = cv::Mat::zeros(mask.rows, mask.cols, CV_8UC1);
    EXPECT_TRUE(cv::imwrite(path, black)) << path;
  }
  EXPECT_TRUE(out.Write(dir + "/dataset.npz").ok());
  return zeroed;
}

}  // namespace posewatch::data::testing
