#include <gtest/gtest.h>

#include <cmath>

#include "posewatch/synth/generate.h"
#include "posewatch/synth/statistics.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {

TEST(SplitStatistics, QuantileIsNearestRankAndIgnoresNaN) {
  const std::vector<double> v = {5, 1, std::nan(""), 3, 2, 4};
  EXPECT_EQ(SplitStatistics::Quantile(v, 0.0), 1.0);
  EXPECT_EQ(SplitStatistics::Quantile(v, 0.5), 3.0);
  EXPECT_EQ(SplitStatistics::Quantile(v, 1.0), 5.0);
  EXPECT_TRUE(std::isnan(SplitStatistics::Quantile({}, 0.5)));
  SplitStatistics s;
  s.failure = {"none", "flip_yaw", "none", "misalign"};
  EXPECT_DOUBLE_EQ(s.FailureRate(), 0.5);
}

TEST(SplitStatistics, PerfectEstimatorHasZeroJointErrorAndHighIoU) {
  SynthOptions o = testing::SmallSplit(Domain::kStudio, 2, 2, 31);
  o.estimator = testing::PerfectEstimator();
  const std::string dir = testing::FreshTempDir("stats_perfect");
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  auto st = ComputeSplitStatistics(dir);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  ASSERT_EQ(st->size(), 4);
  EXPECT_EQ(st->domain, "studio");
  for (int64_t i = 0; i < 4; ++i) {
    EXPECT_LT(st->mpjpe_mm[static_cast<size_t>(i)], 1e-3);
    EXPECT_LT(st->rec_mm[static_cast<size_t>(i)], 1e-3);
    EXPECT_GT(st->mask_iou[static_cast<size_t>(i)], 0.7);
  }
  EXPECT_EQ(st->failure_counts.at("none"), 4);
  const std::string table = StatisticsTableMarkdown({*st});
  EXPECT_NE(table.find("| studio | 4 | 0 / 0 / 0 |"), std::string::npos) << table;
  EXPECT_NE(table.find("flip_yaw"), std::string::npos);
  auto png = DrawErrorHistograms({*st, *st}, 640, 240);
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->size(), cv::Size(640, 240));
  EXPECT_EQ(DrawErrorHistograms({}).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(DrawErrorHistograms({*st}, 10, 10).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(ComputeSplitStatistics(testing::FreshTempDir("stats_none")).status().code(), base::StatusCode::kNotFound);
}

}  // namespace
}  // namespace posewatch::synth
