#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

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

TEST(MedianOverSequences, FramesThatAgreeWithinASequenceWidenTheInterval) {
  // Ten sequences of eight frames, every frame of sequence k at 10 k: the frames add no independent evidence,
  // so the interval over sequences must be as wide as if each sequence were one sample, and wider than the one
  // that treats the 80 frames as 80 sequences.
  std::vector<double> values;
  std::vector<int64_t> by_sequence, by_frame;
  for (int k = 0; k < 10; ++k) {
    for (int f = 0; f < 8; ++f) {
      values.push_back(10.0 * k);
      by_sequence.push_back(k);
      by_frame.push_back(8 * k + f);
    }
  }
  const MedianInterval seq = MedianOverSequences(values, by_sequence);
  const MedianInterval frames = MedianOverSequences(values, by_frame);
  EXPECT_EQ(seq.sequences, 10);
  EXPECT_EQ(frames.sequences, 80);
  EXPECT_DOUBLE_EQ(seq.median, SplitStatistics::Quantile(values, 0.5));
  EXPECT_LE(seq.lo, seq.median);
  EXPECT_GE(seq.hi, seq.median);
  EXPECT_GT(seq.hi - seq.lo, 1.5 * (frames.hi - frames.lo)) << seq.lo << ".." << seq.hi << " against "
                                                            << frames.lo << ".." << frames.hi;
  // Deterministic for a seed; another seed draws other resamples.
  const MedianInterval again = MedianOverSequences(values, by_sequence);
  EXPECT_EQ(again.lo, seq.lo);
  EXPECT_EQ(again.hi, seq.hi);
}

TEST(MedianOverSequences, NoIntervalWithoutTwoSequencesAndNaNsAreIgnored) {
  const std::vector<double> v = {1, 2, std::nan(""), 4};
  const MedianInterval none = MedianOverSequences(v, {});
  EXPECT_DOUBLE_EQ(none.median, 2.0);
  EXPECT_TRUE(std::isnan(none.lo));
  EXPECT_TRUE(std::isnan(none.hi));
  const MedianInterval one = MedianOverSequences(v, {3, 3, 3, 3});
  EXPECT_EQ(one.sequences, 1);
  EXPECT_TRUE(std::isnan(one.lo));
  // Sequence 9 holds only the NaN: it is not a sequence of the interval.
  const MedianInterval two = MedianOverSequences(v, {0, 0, 9, 1});
  EXPECT_EQ(two.sequences, 2);
  EXPECT_FALSE(std::isnan(two.lo));
  EXPECT_GE(two.lo, 1.0);
  EXPECT_LE(two.hi, 4.0);
  EXPECT_THROW(MedianOverSequences(v, {0, 1}), std::invalid_argument);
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
  // Two sequences of two frames: the medians carry their interval over the two sequences, and the table says so.
  EXPECT_EQ(st->sequence, (std::vector<int64_t>{0, 0, 1, 1}));
  EXPECT_NE(table.find("| studio | 4 | 0 [0, 0] / 0 / 0 |"), std::string::npos) << table;
  EXPECT_NE(table.find("bootstrap of the median over each split's sequences"), std::string::npos) << table;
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
