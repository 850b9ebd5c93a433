// Error statistics of generated splits: the calibration targets of sim-graphcmr, within loose bounds (the
// tests use the procedural backgrounds and small splits; README "Synthetic benchmark" has the full numbers).
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>
#include <vector>

#include "posewatch/io/npy.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/synth/generate.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {

struct SplitStats {
  std::vector<double> mpjpe_mm;
  std::vector<std::string> mode;
  std::map<std::string, int> failures;
  double Quantile(double q) const {
    std::vector<double> v = mpjpe_mm;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
  }
  double FailureRate() const {
    int failed = 0;
    for (const auto& [name, n] : failures) failed += name == "none" ? 0 : n;
    return static_cast<double>(failed) / static_cast<double>(mpjpe_mm.size());
  }
};

SplitStats Generate(const SynthOptions& o, const std::string& tag) {
  const std::string dir = testing::FreshTempDir(tag);
  auto summary = GenerateSplit(o, dir);
  if (!summary.ok()) throw std::runtime_error(summary.status().ToString());
  const body::BodyModel& model = body::BodyModel::Builtin();
  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  auto pr = io::NpzReader::Open(dir + "/predictions.npz").value();
  const int64_t n = summary->samples, V = model.num_vertices();
  const auto S = ds.GetFloat32("S", {n, 24, 4}).value();
  const auto verts = pr.GetFloat32("pred_vertices", {n, V, 3}).value();
  const auto modes = ds.GetStrings("failure_mode", {n}).value();
  SplitStats st;
  for (int64_t i = 0; i < n; ++i) {
    const geometry::Points3f v = Eigen::Map<const geometry::Points3f>(verts.data.data() + i * V * 3, V, 3);
    metrics::GtJoints24 s;
    std::copy_n(S.data.data() + i * 96, 96, s.data());
    st.mpjpe_mm.push_back(metrics::ComputeJointLosses(model.Regress("h36m", v).value(), s).mpjpe_mm);
    ++st.failures[modes[static_cast<size_t>(i)]];
    st.mode.push_back(modes[static_cast<size_t>(i)]);
  }
  return st;
}

const SplitStats& Studio() {
  static const SplitStats s = Generate(testing::SmallSplit(Domain::kStudio, 20, 5, 2024), "stats_studio");
  return s;
}
const SplitStats& Street() {
  static const SplitStats s = Generate(testing::SmallSplit(Domain::kStreet, 20, 5, 2024), "stats_street");
  return s;
}

TEST(SynthStatistics, StudioMedianMpjpeIsGraphCmrLikeWithAHeavyTail) {
  const SplitStats& s = Studio();
  EXPECT_GT(s.Quantile(0.5), 50.0);
  EXPECT_LT(s.Quantile(0.5), 100.0);
  EXPECT_GT(s.Quantile(0.95), 1.6 * s.Quantile(0.5)) << "heavy tail";
}

TEST(SynthStatistics, StreetErrorQuantilesExceedStudios) {
  const SplitStats &a = Studio(), &b = Street();
  for (double q : {0.25, 0.5, 0.75, 0.9}) {
    EXPECT_GT(b.Quantile(q), a.Quantile(q)) << "quantile " << q;
  }
  EXPECT_GT(b.Quantile(0.5), 1.2 * a.Quantile(0.5));
  EXPECT_GT(b.FailureRate(), a.FailureRate());
}

TEST(SynthStatistics, FailedSamplesHaveMuchLargerErrors) {
  const SplitStats& s = Street();
  std::vector<double> failed, fine;
  for (size_t i = 0; i < s.mpjpe_mm.size(); ++i) (s.mode[i] == "none" ? fine : failed).push_back(s.mpjpe_mm[i]);
  std::sort(failed.begin(), failed.end());
  std::sort(fine.begin(), fine.end());
  ASSERT_GE(failed.size(), 5u);
  ASSERT_GE(fine.size(), 20u);
  EXPECT_GT(failed[failed.size() / 2], 1.3 * fine[fine.size() / 2]);
}

TEST(SynthStatistics, EveryFailureModeOccurs) {
  SynthOptions o = testing::SmallSplit(Domain::kStreet, 16, 5, 99);
  o.estimator.failure_base_rate = 0.3;   // more and shorter failures, so that a small split shows every mode
  o.estimator.mean_burst_frames = 1.0;
  const SplitStats s = Generate(o, "stats_modes");
  for (int m = 0; m < kNumFailureModes; ++m) {
    const std::string name(ToString(static_cast<FailureMode>(m)));
    EXPECT_GT(s.failures.count(name) ? s.failures.at(name) : 0, 0) << name << " (samples: " << s.mpjpe_mm.size() << ")";
  }
}

}  // namespace
}  // namespace posewatch::synth
