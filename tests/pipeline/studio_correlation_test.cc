// On a generated studio split, each classical monitor's badness must rank the estimator's outputs the right way
// round: a positive Spearman correlation with the true MPJPE or the true mask error (1 - IoU). The paper finds
// these monitors weak, so the bar is "not inverted", not "good".
//
// The split has many short sequences (80 x 3 frames): frames of one sequence are alike, so the number of
// sequences, not of frames, sets how noisy a correlation is; 3 frames still give TimeM a history.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <optional>

#include "posewatch/data/dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/synth/generate.h"

namespace posewatch::pipeline {
namespace {

using namespace posewatch::monitors;  // the suite, frames and outputs under test

namespace fs = std::filesystem;

std::vector<double> Ranks(const std::vector<double>& x) {
  std::vector<size_t> order(x.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return x[a] < x[b]; });
  std::vector<double> r(x.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && x[order[j + 1]] == x[order[i]]) ++j;
    for (size_t k = i; k <= j; ++k) r[order[k]] = 0.5 * static_cast<double>(i + j);  // ties share the mean rank
    i = j + 1;
  }
  return r;
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / n, mb = std::accumulate(b.begin(), b.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

double Spearman(const std::vector<double>& a, const std::vector<double>& b) { return Pearson(Ranks(a), Ranks(b)); }

TEST(SpearmanHelper, MatchesHandComputedValues) {
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {10, 20, 30, 40}), 1.0, 1e-12);
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0, 1e-12);
  // Ranks (0,1,2,3) vs (1,0,3,2): d^2 sum = 4 -> 1 - 6*4/(4*15) = 0.6.
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {2, 1, 4, 3}), 0.6, 1e-12);
}

fs::path SplitDir() { return fs::temp_directory_path() / ("posewatch_monitors_studio_" + std::to_string(::getpid())); }

/// Removes the split when the test program ends.
class SplitCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(SplitDir(), ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new SplitCleanup);

/// The studio split (generated once per test program) and its true losses.
struct StudioSplit {
  std::optional<data::Dataset> dataset;
  data::DatasetLosses losses;
  std::string error;
  StudioSplit() {
    fs::remove_all(SplitDir());
    synth::SynthOptions gen;
    gen.domain = synth::Domain::kStudio;
    gen.sequences = 80;
    gen.frames = 3;
    gen.seed = 1;
    auto summary = synth::GenerateSplit(gen, SplitDir().string());
    if (!summary.ok()) {
      error = summary.status().ToString();
      return;
    }
    auto ds = data::Dataset::Open(SplitDir().string());
    if (!ds.ok()) {
      error = ds.status().ToString();
      return;
    }
    auto l = data::ComputeDatasetLosses(*ds);
    if (!l.ok()) {
      error = l.status().ToString();
      return;
    }
    dataset.emplace(std::move(ds).value());
    losses = std::move(l).value();
  }
};
const StudioSplit& Studio() {
  static const StudioSplit split;
  return split;
}

TEST(ClassicalMonitors, BadnessIsNotInvertedOnAStudioSplit) {
  ASSERT_TRUE(Studio().dataset.has_value()) << Studio().error;
  const data::Dataset* ds = &*Studio().dataset;
  const data::DatasetLosses* losses = &Studio().losses;

  MonitorSuite::Options o;
  o.body_model = ds->body_model_ptr();
  o.monitors = {"feature", "canny", "time"};
  auto suite = MonitorSuite::Create(o);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  auto table = ScoreDataset(*ds, *suite);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  for (size_t k = 0; k < table->monitors.size(); ++k) {
    std::vector<double> badness, mpjpe, mask_error;
    for (const ScoreRow& row : table->rows) {
      const MonitorOutput& out = row.outputs[k];
      const data::TrueLosses& truth = losses->per_sample[static_cast<size_t>(row.index)];
      if (!out.valid || !std::isfinite(truth.mpjpe_mm) || !std::isfinite(truth.mask_iou)) continue;
      badness.push_back(out.badness);
      mpjpe.push_back(truth.mpjpe_mm);
      mask_error.push_back(1.0 - truth.mask_iou);
    }
    const std::string& name = table->monitors[k];
    ASSERT_GT(badness.size(), 200u) << name << ": too few valid outputs";
    const double rho_mpjpe = Spearman(badness, mpjpe), rho_mask = Spearman(badness, mask_error);
    std::printf("%-8s n=%zu  Spearman vs MPJPE %.3f, vs mask error %.3f\n", name.c_str(), badness.size(), rho_mpjpe,
                rho_mask);
    EXPECT_GT(std::max(rho_mpjpe, rho_mask), 0.05) << name;
    EXPECT_GT(rho_mpjpe, -0.1) << name << ": badness ranks MPJPE the wrong way round";
    EXPECT_GT(rho_mask, -0.1) << name << ": badness ranks the mask error the wrong way round";
  }
}

// With the ground-truth silhouettes standing in for the segmenter, SegIoU's Dice-derived IoU, computed in the
// crop, must reproduce the true mask IoU, computed by data::LossComputer at the original resolution: this ties
// the crop mapping, the padding rule and the out-of-crop area term to GraphCMR's evaluation.
TEST(SegIouMonitor, PredictsTheTrueMaskIouFromGroundTruthMasks) {
  ASSERT_TRUE(Studio().dataset.has_value()) << Studio().error;
  const data::Dataset& ds = *Studio().dataset;
  auto masks = OpenPrecomputedMasks((SplitDir() / "masks").string());
  ASSERT_TRUE(masks.ok()) << masks.status().ToString();
  MonitorSuite::Options o;
  o.body_model = ds.body_model_ptr();
  o.monitors = {"seg"};
  o.segmentation = *masks;
  auto suite = MonitorSuite::Create(o);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  auto table = ScoreDataset(ds, *suite);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  double sum_error = 0.0, max_error = 0.0;
  int64_t n = 0;
  for (const ScoreRow& row : table->rows) {
    const double truth = Studio().losses.per_sample[static_cast<size_t>(row.index)].mask_iou;
    const MonitorOutput& out = row.outputs[0];
    if (!out.valid) {
      EXPECT_NE(out.reason.find("silhouette"), std::string::npos) << row.index << ": " << out.reason;
      EXPECT_EQ(truth, 0.0) << row.index;  // an empty silhouette has IoU 0
      continue;
    }
    const double error = std::abs(out.predicted.mask_iou - truth);
    sum_error += error;
    max_error = std::max(max_error, error);
    ++n;
  }
  ASSERT_GT(n, 200);
  std::printf("seg vs true mask IoU over %lld samples: mean |error| %.4f, max %.4f\n", static_cast<long long>(n),
              sum_error / static_cast<double>(n), max_error);
  EXPECT_LT(sum_error / static_cast<double>(n), 0.01);
  EXPECT_LT(max_error, 0.05);
}

}  // namespace
}  // namespace posewatch::pipeline
