// Tests of ATOM on a dataset: the sample cache, mesh augmentation and its labels (learn/atom_dataset_source.h, atom_train_dataset.h), the monitor
// (learn/atom_monitor.h) and the factory registration (learn/registry.h).
#include "posewatch/learn/atom_dataset_source.h"
#include "posewatch/learn/atom_train_dataset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <utility>
#include <vector>

#include "learn/tiny_split.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/learn/atom_monitor.h"
#include "posewatch/learn/registry.h"
#include "posewatch/monitors/frame_prep.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;
using base::StatusCode;
using testing::TinySplit;

AtomArchitecture SmallArch() {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  a.head_hidden = {32};
  return a;
}

std::vector<int64_t> AllIndices(const data::Dataset& ds) {
  std::vector<int64_t> v;
  for (int64_t i = 0; i < ds.size(); ++i) v.push_back(i);
  return v;
}

std::unique_ptr<DatasetExampleSource> MakeSource(const MeshAugmentOptions& aug, AtomArchitecture arch = SmallArch()) {
  auto src = DatasetExampleSource::Create(TinySplit(), AllIndices(TinySplit()), arch, aug);
  EXPECT_TRUE(src.ok()) << src.status().ToString();
  return src.ok() ? std::move(src).value() : nullptr;
}

TEST(DatasetExampleSource, CachesEverySampleOfTheTinySplit) {
  auto src = MakeSource({});
  ASSERT_NE(src, nullptr);
  EXPECT_EQ(src->size() + src->skipped(), TinySplit().size());
  EXPECT_GT(src->size(), TinySplit().size() / 2);
  for (int64_t i = 0; i < src->size(); ++i) {
    const CachedSample& c = src->cached(i);
    EXPECT_EQ(c.input.size, 32);
    EXPECT_EQ(c.input.channels, 2);
    EXPECT_TRUE(c.can_augment) << "sim-graphcmr writes pred_rotmat";
    EXPECT_EQ(c.gt_mask_crop.rows, 224);
    EXPECT_EQ(c.gt_vertices.rows(), TinySplit().body_model().num_vertices());
    for (double t : c.targets) EXPECT_TRUE(std::isfinite(t));
  }
}

// The training labels go through the crop-space path; MPJPE, REC and shape must equal the evaluation truth exactly
// and the IoU must agree with the full-image IoU up to the uncrop resampling.
TEST(DatasetExampleSource, LabelsAgreeWithTheLossComputer) {
  auto src = MakeSource({});
  ASSERT_NE(src, nullptr);
  const data::Dataset& ds = TinySplit();
  auto lc = data::LossComputer::ForDataset(ds);
  ASSERT_TRUE(lc.ok());
  double max_iou_diff = 0.0;
  for (int64_t i = 0; i < src->size(); ++i) {
    const CachedSample& c = src->cached(i);
    auto pred = ds.prediction(c.index);
    auto mask = ds.LoadMask(c.index);
    ASSERT_TRUE(pred.ok() && mask.ok());
    auto truth = lc->Compute(ds.sample(c.index), pred->vertices, pred->camera, *mask);
    ASSERT_TRUE(truth.ok()) << truth.status().ToString();
    EXPECT_NEAR(c.targets[static_cast<int>(Target::kMpjpe)], truth->mpjpe_mm, 1e-6);
    EXPECT_NEAR(c.targets[static_cast<int>(Target::kRec)], truth->rec_mm, 1e-6);
    EXPECT_NEAR(c.targets[static_cast<int>(Target::kShape)], truth->shape_mm, 1e-6);
    max_iou_diff = std::max(max_iou_diff, std::abs(c.targets[static_cast<int>(Target::kMaskIou)] - truth->mask_iou));
  }
  EXPECT_LT(max_iou_diff, 0.03);
}

TEST(DatasetExampleSource, ZeroNoisePerturbationReproducesTheOriginalLabels) {
  MeshAugmentOptions zero;
  zero.pose_sigma_rad = 0.0;
  zero.global_sigma_rad = 0.0;
  zero.betas_sigma = 0.0;
  zero.camera_scale_sigma = 0.0;
  zero.camera_translation_sigma = 0.0;
  auto src = MakeSource(zero);
  ASSERT_NE(src, nullptr);
  for (int64_t i = 0; i < src->size(); ++i) {
    base::Rng rng = ExampleRng(3, 1, i);
    AtomExample ex;
    ASSERT_TRUE(src->Get(i, /*augment=*/true, rng, &ex).ok());
    EXPECT_TRUE(ex.augmented);
    const CachedSample& c = src->cached(i);
    for (int t = 0; t < kNumTargets; ++t) {
      EXPECT_NEAR(ex.targets[t], c.targets[t], t == 0 ? 1e-9 : 1e-3) << "sample " << i << " target " << t;
    }
    // The re-rendered silhouette is the original one, so the packed pixels are identical.
    EXPECT_EQ(ex.input.pixels, c.input.pixels) << "sample " << i;
    for (int k = 0; k < kNumVectorInputs; ++k) EXPECT_NEAR(ex.input.vector[k], c.input.vector[k], 1e-5);
  }
}

TEST(DatasetExampleSource, PerturbationChangesTheMeshAndUsuallyWorsensIt) {
  auto src = MakeSource({});
  ASSERT_NE(src, nullptr);
  double mpjpe_before = 0.0, mpjpe_after = 0.0;
  int changed_iou = 0;
  for (int64_t i = 0; i < src->size(); ++i) {
    base::Rng rng(100 + i);
    auto v = src->PerturbMesh(i, /*strength=*/1.0, rng);
    ASSERT_TRUE(v.ok());
    auto labels = src->LabelMesh(i, *v);
    ASSERT_TRUE(labels.ok());
    mpjpe_before += src->cached(i).targets[1];
    mpjpe_after += labels->targets[1];
    changed_iou += labels->targets[0] != src->cached(i).targets[0];
  }
  EXPECT_GT(mpjpe_after, mpjpe_before);
  EXPECT_GT(changed_iou, src->size() / 2);
}

TEST(DatasetExampleSource, CameraOnlyPerturbationChangesTheIoUButNotThe3dErrors) {
  MeshAugmentOptions cam;
  cam.pose_sigma_rad = 0.0;
  cam.global_sigma_rad = 0.0;
  cam.betas_sigma = 0.0;
  cam.random_strength = false;
  cam.camera_scale_sigma = 0.2;
  cam.camera_translation_sigma = 0.2;
  auto src = MakeSource(cam);
  ASSERT_NE(src, nullptr);
  int iou_changed = 0;
  for (int64_t i = 0; i < src->size(); ++i) {
    base::Rng rng(50 + i);
    AtomExample ex;
    ASSERT_TRUE(src->Get(i, true, rng, &ex).ok());
    const CachedSample& c = src->cached(i);
    for (int t = 1; t < kNumTargets; ++t) EXPECT_NEAR(ex.targets[t], c.targets[t], 1e-3) << i << " " << t;
    iou_changed += std::abs(ex.targets[0] - c.targets[0]) > 1e-3;
    EXPECT_NE(ex.input.vector[kNumJointValues], c.input.vector[kNumJointValues]) << "the camera input moves too";
  }
  EXPECT_GT(iou_changed, src->size() / 2);
}

TEST(DatasetExampleSource, TurnAugmentationRaisesMpjpeWhileTheSilhouetteStaysAlike) {
  MeshAugmentOptions turn;
  turn.pose_sigma_rad = 0.0;
  turn.global_sigma_rad = 0.0;
  turn.betas_sigma = 0.0;
  turn.camera_scale_sigma = 0.0;
  turn.camera_translation_sigma = 0.0;
  turn.turn_probability = 1.0;
  turn.turn_jitter_rad = 0.0;
  auto src = MakeSource(turn);
  ASSERT_NE(src, nullptr);
  double mpjpe_gain = 0.0, iou_change = 0.0;
  for (int64_t i = 0; i < src->size(); ++i) {
    base::Rng rng = ExampleRng(5, 1, i);
    AtomExample ex;
    ASSERT_TRUE(src->Get(i, /*augment=*/true, rng, &ex).ok());
    const CachedSample& c = src->cached(i);
    mpjpe_gain += ex.targets[static_cast<int>(Target::kMpjpe)] - c.targets[static_cast<int>(Target::kMpjpe)];
    iou_change += std::abs(ex.targets[static_cast<int>(Target::kMaskIou)] - c.targets[static_cast<int>(Target::kMaskIou)]);
  }
  const double n = static_cast<double>(src->size());
  // A body facing the other way: its joints move by a body width or more, its outline hardly at all.
  EXPECT_GT(mpjpe_gain / n, 100.0);
  EXPECT_LT(iou_change / n, 0.2);
}

TEST(DatasetExampleSource, PerturbationIsAFunctionOfTheStream) {
  auto src = MakeSource({});
  ASSERT_NE(src, nullptr);
  base::Rng a = ExampleRng(1, 2, 3), b = ExampleRng(1, 2, 3), c = ExampleRng(1, 2, 4);
  AtomExample ea, eb, ec;
  ASSERT_TRUE(src->Get(0, true, a, &ea).ok());
  ASSERT_TRUE(src->Get(0, true, b, &eb).ok());
  ASSERT_TRUE(src->Get(0, true, c, &ec).ok());
  EXPECT_EQ(ea.targets, eb.targets);
  EXPECT_EQ(ea.input.vector, eb.input.vector);
  EXPECT_NE(ea.targets, ec.targets);
  EXPECT_GT(src->MeanAugmentMs(), 0.0);
}

TEST(DatasetExampleSource, UnaugmentedGetIgnoresTheStream) {
  auto src = MakeSource({});
  ASSERT_NE(src, nullptr);
  base::Rng a(1), b(2);
  AtomExample ea, eb;
  ASSERT_TRUE(src->Get(1, false, a, &ea).ok());
  ASSERT_TRUE(src->Get(1, false, b, &eb).ok());
  EXPECT_FALSE(ea.augmented);
  EXPECT_EQ(ea.targets, eb.targets);
  EXPECT_EQ(ea.input.pixels, eb.input.pixels);
}

TEST(AtomDatasetTrainOptions, DefaultsAndPresetAreValid) {
  EXPECT_TRUE(AtomDatasetTrainOptions{}.Validate().ok());
  AtomDatasetTrainOptions full = AtomDatasetTrainOptions::PaperPreset();
  EXPECT_TRUE(full.Validate().ok());
  EXPECT_EQ(full.train.architecture.backbone, Backbone::kResNet50);
  EXPECT_EQ(full.train.architecture.input_size, 224);
  AtomDatasetTrainOptions bad;
  bad.max_train_samples = -1;
  EXPECT_EQ(bad.Validate().code(), StatusCode::kInvalidArgument);
  bad = AtomDatasetTrainOptions{};
  bad.device = "tpu";
  EXPECT_EQ(bad.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(SplitIndices, ListsTheSamplesOfOneSplitInOrder) {
  const std::vector<data::Split> s = {data::Split::kTrain, data::Split::kTest, data::Split::kTrain,
                                      data::Split::kValidation};
  EXPECT_EQ(SplitIndices(s, data::Split::kTrain), (std::vector<int64_t>{0, 2}));
  EXPECT_EQ(SplitIndices(s, data::Split::kValidation), (std::vector<int64_t>{3}));
  EXPECT_EQ(SplitIndices(s, data::Split::kTest), (std::vector<int64_t>{1}));
}

// One short end-to-end run shared by the tests below (training is the slow part).
struct TrainedTiny {
  std::unique_ptr<AtomModel> model;
  std::string path;
};

const TrainedTiny& Trained() {
  static TrainedTiny t = [] {
    TrainedTiny r;
    AtomDatasetTrainOptions o;
    o.train.architecture = SmallArch();
    o.train.epochs = 2;
    o.train.batch_size = 4;
    o.train.early_stopping_patience = 0;
    // Validation needs >= 3 samples: the tiny split's 4 sequences give 2 train / 0-1 validation by default.
    o.split.train_fraction = 0.5;
    o.split.validation_fraction = 0.25;
    auto result = TrainAtom(TinySplit(), o);
    if (!result.ok()) throw std::runtime_error(result.status().ToString());
    r.path = (fs::temp_directory_path() / ("posewatch_atom_tiny_" + std::to_string(::getpid()) + ".pt")).string();
    if (!result->model.Save(r.path).ok()) throw std::runtime_error("save failed");
    r.model = std::make_unique<AtomModel>(std::move(result->model));
    return r;
  }();
  return t;
}

TEST(TrainAtom, ModelCarriesSplitDatasetAndBodyModel) {
  const AtomModel& m = *Trained().model;
  const data::Dataset& ds = TinySplit();
  ASSERT_EQ(static_cast<int64_t>(m.info().split.size()), ds.size());
  data::SplitOptions so;
  so.train_fraction = 0.5;
  so.validation_fraction = 0.25;
  const std::vector<data::Split> expected = data::SplitBySequence(ds, so);
  for (int64_t i = 0; i < ds.size(); ++i) EXPECT_EQ(m.info().split[i], static_cast<uint8_t>(expected[i]));
  EXPECT_EQ(m.info().dataset_size, ds.size());
  EXPECT_EQ(m.info().body_model_vertices, ds.body_model().num_vertices());
  EXPECT_EQ(m.info().regressor, "h36m");
  EXPECT_EQ(m.info().crop_size, 224);
  EXPECT_EQ(m.info().ablation, "none");
  EXPECT_FALSE(m.info().training_summary_json.empty());
  auto summary = AtomTrainSummary::FromJson(m.info().training_summary_json);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->epochs.size(), 2u);
}

TEST(AtomMonitor, PredictsWhatTheModelPredictsOnAPreparedFrame) {
  const data::Dataset& ds = TinySplit();
  auto monitor = AtomMonitor::Load(Trained().path, {});
  ASSERT_TRUE(monitor.ok()) << monitor.status().ToString();
  auto prep = monitors::FramePreparer::Create(ds.body_model(), {});
  ASSERT_TRUE(prep.ok());
  auto pred = ds.prediction(0);
  auto image = ds.LoadImage(0);
  ASSERT_TRUE(pred.ok() && image.ok());
  monitors::Frame frame;
  frame.image = *image;
  frame.crop = ds.sample(0).crop;
  frame.pred_vertices = pred->vertices;
  frame.pred_camera = pred->camera;
  const monitors::PreparedFrame pf = prep->Prepare(frame);
  const monitors::MonitorOutput out = (*monitor)->Evaluate(pf, nullptr);
  ASSERT_TRUE(out.valid) << out.reason;
  EXPECT_EQ(out.monitor, "atom");
  AtomInput in{pf.crop_grey, pf.silhouette, pf.joints_h36m,
               {static_cast<float>(pred->camera.s), static_cast<float>(pred->camera.tx),
                static_cast<float>(pred->camera.ty)}};
  auto direct = (*monitor)->model().Predict({in});
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ(out.predicted.mpjpe_mm, (*direct)[0][1]);
  EXPECT_EQ(out.predicted.mask_iou, (*direct)[0][0]);
  EXPECT_EQ(out.badness, (*direct)[0][1]);
  EXPECT_EQ(out.score, (*direct)[0][1]);
  EXPECT_GT(out.time_ms, 0.0);
}

TEST(AtomMonitor, FrameWithoutImageIsInvalidWithAReason) {
  auto monitor = AtomMonitor::Load(Trained().path, {});
  ASSERT_TRUE(monitor.ok());
  auto prep = monitors::FramePreparer::Create(TinySplit().body_model(), {});
  ASSERT_TRUE(prep.ok());
  auto pred = TinySplit().prediction(0);
  ASSERT_TRUE(pred.ok());
  monitors::Frame frame;
  frame.crop = TinySplit().sample(0).crop;
  frame.pred_vertices = pred->vertices;
  frame.pred_camera = pred->camera;
  const monitors::MonitorOutput out = (*monitor)->Evaluate(prep->Prepare(frame), nullptr);
  EXPECT_FALSE(out.valid);
  EXPECT_TRUE(std::isnan(out.badness));
  EXPECT_NE(out.reason.find("no image"), std::string::npos) << out.reason;
}

/// Frames of the tiny split's samples (their predictions, crops and images), plus two that ATOM cannot judge.
std::vector<monitors::Frame> TinyFrames(int n) {
  const data::Dataset& ds = TinySplit();
  std::vector<monitors::Frame> frames;
  for (int i = 0; i < n; ++i) {
    const int64_t k = i % ds.size();
    auto pred = ds.prediction(k);
    auto image = ds.LoadImage(k);
    EXPECT_TRUE(pred.ok() && image.ok());
    monitors::Frame f;
    f.image = *image;
    f.crop = ds.sample(k).crop;
    f.pred_vertices = pred->vertices;
    f.pred_camera = pred->camera;
    f.pred_camera.tx += 0.01 * i;  // distinct inputs even where the split repeats
    f.person_id = i;
    frames.push_back(f);
  }
  frames.push_back(frames[0]);
  frames.back().image = cv::Mat();  // no image
  frames.push_back(frames[1]);
  frames.back().pred_camera.s = std::nan("");  // not finite
  return frames;
}

bool CloseTo(double batched, double single) {
  return std::abs(batched - single) <= AtomMonitor::kBatchTolerance * std::max(1.0, std::abs(single));
}

TEST(AtomMonitor, EvaluateBatchMatchesEvaluateOneByOne) {
  auto monitor = AtomMonitor::Load(Trained().path, {});
  ASSERT_TRUE(monitor.ok()) << monitor.status().ToString();
  EXPECT_TRUE((*monitor)->batches());
  auto prep = monitors::FramePreparer::Create(TinySplit().body_model(), {});
  ASSERT_TRUE(prep.ok());
  const std::vector<monitors::Frame> frames = TinyFrames(6);
  std::vector<monitors::PreparedFrame> prepared(frames.size());
  std::vector<const monitors::PreparedFrame*> ptrs;
  for (size_t i = 0; i < frames.size(); ++i) {
    prep->Prepare(frames[i], &prepared[i]);
    ptrs.push_back(&prepared[i]);
  }
  const std::vector<monitors::MonitorOutput> batched =
      (*monitor)->EvaluateBatch(ptrs, std::vector<monitors::StreamState*>(frames.size(), nullptr));
  ASSERT_EQ(batched.size(), frames.size());
  double largest = 0.0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const monitors::MonitorOutput single = (*monitor)->Evaluate(prepared[i], nullptr);
    const monitors::MonitorOutput& b = batched[i];
    EXPECT_EQ(b.monitor, "atom");
    ASSERT_EQ(b.valid, single.valid) << i;
    EXPECT_EQ(b.reason, single.reason) << i;
    if (!single.valid) {
      EXPECT_TRUE(std::isnan(b.badness));
      continue;
    }
    const std::vector<std::pair<double, double>> pairs = {{b.predicted.mask_iou, single.predicted.mask_iou},
                                                          {b.predicted.mpjpe_mm, single.predicted.mpjpe_mm},
                                                          {b.predicted.rec_mm, single.predicted.rec_mm},
                                                          {b.predicted.shape_mm, single.predicted.shape_mm},
                                                          {b.badness, single.badness}};
    for (const auto& [x, y] : pairs) {
      EXPECT_TRUE(CloseTo(x, y)) << "frame " << i << ": batched " << x << " vs one by one " << y;
      largest = std::max(largest, std::abs(x - y) / std::max(1.0, std::abs(y)));
    }
    EXPECT_GT(b.time_ms, 0.0);
  }
  std::cout << "largest batched vs one-by-one difference (relative): " << largest << "\n";
  EXPECT_FALSE(batched[frames.size() - 2].valid);
  EXPECT_NE(batched[frames.size() - 2].reason.find("no image"), std::string::npos);
  EXPECT_FALSE(batched[frames.size() - 1].valid);
  // States of another length: every output invalid with a reason, nothing thrown.
  const auto mismatched = (*monitor)->EvaluateBatch(ptrs, {nullptr});
  ASSERT_EQ(mismatched.size(), frames.size());
  EXPECT_FALSE(mismatched[0].valid);
  EXPECT_NE(mismatched[0].reason.find("states"), std::string::npos) << mismatched[0].reason;
  EXPECT_TRUE((*monitor)->EvaluateBatch({}, {}).empty());
}

TEST(AtomMonitor, SuiteEvaluateBatchMatchesEvaluatePerPersonWithAtom) {
  auto monitor = AtomMonitor::Load(Trained().path, {});
  ASSERT_TRUE(monitor.ok());
  monitors::MonitorSuite::Options o;
  o.body_model = TinySplit().body_model_ptr();
  o.monitors = {"feature", "canny", "time"};
  o.extra_monitors = {std::shared_ptr<const monitors::Monitor>(std::move(*monitor))};
  o.reject = {{"atom", 60.0, true}};
  auto suite = monitors::MonitorSuite::Create(o);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  const std::vector<monitors::Frame> frames = TinyFrames(5);
  std::vector<monitors::StreamState> a(frames.size()), b(frames.size());
  std::vector<monitors::StreamState*> states;
  for (auto& s : b) states.push_back(&s);
  const std::vector<monitors::FrameVerdict> vs = suite->EvaluateBatch(frames, states);
  ASSERT_EQ(vs.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const monitors::FrameVerdict want = suite->Evaluate(frames[i], &a[i]);
    ASSERT_EQ(vs[i].outputs.size(), want.outputs.size());
    for (size_t m = 0; m < want.outputs.size(); ++m) {
      const auto& x = vs[i].outputs[m];
      const auto& y = want.outputs[m];
      EXPECT_EQ(x.monitor, y.monitor);
      ASSERT_EQ(x.valid, y.valid) << i << " " << y.monitor;
      EXPECT_EQ(x.reason, y.reason);
      if (!y.valid) continue;
      if (y.monitor == "atom") {
        EXPECT_TRUE(CloseTo(x.badness, y.badness)) << i;
      } else {
        EXPECT_EQ(x.badness, y.badness) << i << " " << y.monitor;
      }
    }
    // Decisions agree unless a batched badness sits within the tolerance of the threshold.
    const monitors::MonitorOutput* atom = want.Find("atom");
    if (!atom->valid || !CloseTo(atom->badness, 60.0)) EXPECT_EQ(vs[i].decision, want.decision) << i;
  }
}

TEST(AtomMonitor, BadnessOfIouIsOneMinusIouAndWeightsUseStandardisedPredictions) {
  auto model = std::make_shared<AtomModel>(std::move(Trained().model->Clone()).value());
  model->mutable_info().target_stats.mean = {0.5, 100.0, 50.0, 40.0};
  model->mutable_info().target_stats.stddev = {0.1, 20.0, 10.0, 5.0};
  AtomMonitor::Options iou;
  iou.badness_target = Target::kMaskIou;
  auto m1 = AtomMonitor::Create(model, iou);
  ASSERT_TRUE(m1.ok());
  EXPECT_DOUBLE_EQ((*m1)->Badness({0.7, 120.0, 60.0, 45.0}), 1.0 - 0.7);
  AtomMonitor::Options weighted;
  weighted.weights = {1.0, 1.0, 0.0, 0.0};
  auto m2 = AtomMonitor::Create(model, weighted);
  ASSERT_TRUE(m2.ok());
  // z_iou = (0.7 - 0.5) / 0.1 = 2 -> -2 (higher IoU is better); z_mpjpe = (120 - 100) / 20 = 1.
  EXPECT_NEAR((*m2)->Badness({0.7, 120.0, 60.0, 45.0}), -1.0, 1e-12);
  AtomMonitor::Options bad;
  bad.weights[2] = std::nan("");
  EXPECT_EQ(AtomMonitor::Create(model, bad).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(AtomMonitor::Create(nullptr, {}).status().code(), StatusCode::kInvalidArgument);
}

TEST(RegisterLearnFactories, AtomFactoryNamesTheMonitorAfterItsAblation) {
  ASSERT_TRUE(RegisterLearnFactories());
  monitors::FactoryArgs args;
  args.model_path = Trained().path;
  args.body_model = TinySplit().body_model_ptr();
  auto m = monitors::MakeRegisteredMonitor("atom", args);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ((*m)->name(), "atom");
  EXPECT_EQ(AtomMonitorName("noAug"), "atom_noaug");
  EXPECT_EQ(AtomMonitorName("noMask"), "atom_nomask");
  EXPECT_EQ(AtomMonitorName("noJoint"), "atom_nojoint");
  args.model_path = "/nonexistent/atom.pt";
  EXPECT_EQ(monitors::MakeRegisteredMonitor("atom", args).status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace posewatch::learn
