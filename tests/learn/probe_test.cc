// The probe: the estimator's features in the outputs, the model file, the trainer's refusals and determinism, and
// the monitor's behaviour on frames it cannot judge.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <unistd.h>

#include "learn/probe/probe_net.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/builtin_model.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/predictions_file.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/learn/probe_monitor.h"
#include "posewatch/learn/probe_training.h"
#include "posewatch/learn/registry.h"
#include "posewatch/monitors/frame_prep.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/synth/generate.h"
#include "scoped_dir.h"
#include "tiny_split.h"

namespace posewatch::learn {
namespace {

using testing::ScopedDir;
namespace fs = std::filesystem;

std::unique_ptr<HmrEstimator> TinyHmr(uint64_t seed) {
  HmrModelInfo info;
  info.architecture.base_width = 8;
  info.architecture.input_size = 32;
  info.architecture.regressor_hidden = 32;
  auto builtin = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto est = HmrEstimator::Create(info, builtin, seed);
  if (!est.ok()) throw std::runtime_error(est.status().ToString());
  return std::move(est).value();
}

// A tiny split whose predictions come from `est` (so they carry pred_features unless it has them off).
void LabelledSplit(const fs::path& dir, const HmrEstimator& est, int sequences, uint64_t seed) {
  fs::remove_all(dir);
  synth::SynthOptions o;
  o.domain = synth::Domain::kStudio;
  o.sequences = sequences;
  o.frames = 4;
  o.seed = seed;
  o.threads = 2;
  synth::SceneOptions scene = synth::SceneOptions::ForDomain(o.domain);
  scene.image_width = 256;
  scene.image_height = 192;
  scene.min_person_height_px = 100;
  scene.max_person_height_px = 170;
  o.scene = scene;
  o.image_width = 256;
  o.image_height = 192;
  o.backgrounds.force_procedural = true;
  o.image_estimator = &est;
  auto summary = synth::GenerateSplit(o, dir.string());
  if (!summary.ok()) throw std::runtime_error(summary.status().ToString());
}

ProbeTrainOptions TinyOptions() {
  ProbeTrainOptions o;
  o.epochs = 6;
  o.batch_size = 16;
  o.architecture.hidden = {16};
  o.min_validation_sequences = 0;
  return o;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(HmrFeatures, EveryValidEstimateCarriesTheDocumentedLayout) {
  auto est = TinyHmr(4);
  const data::Dataset& ds = testing::TinySplit();
  auto image = ds.LoadImage(0);
  ASSERT_TRUE(image.ok());
  std::vector<estimator::Estimate> out = est->EstimateBatch({{*image, ds.sample(0).crop}, {*image, ds.sample(0).crop}});
  ASSERT_EQ(out.size(), 2u);
  ASSERT_TRUE(out[0].valid) << out[0].reason;
  EXPECT_EQ(static_cast<int>(out[0].features.size()), est->num_features());
  // pooled 8 * 8 (ResNet-18 of base width 8) + 3 iterations x 157 + the flip block.
  EXPECT_EQ(est->num_features(), 64 + 3 * 157 + HmrEstimator::kFlipFeatures);
  EXPECT_EQ(est->features_layout(), "posewatch-hmr/1 pooled:64 ief:3x157 flip:13");
  for (float v : out[0].features) ASSERT_TRUE(std::isfinite(v));
  // The same request twice in one batch gives the same features (the result does not depend on the batch).
  for (size_t k = 0; k < out[0].features.size(); ++k) EXPECT_NEAR(out[0].features[k], out[1].features[k], 1e-4);
  // Angles in degrees.
  const float global_flip_deg = out[0].features[static_cast<size_t>(est->num_features() - HmrEstimator::kFlipFeatures)];
  EXPECT_GE(global_flip_deg, 0.f);
  EXPECT_LE(global_flip_deg, 180.f);
}

TEST(HmrFeatures, OffGivesTheSameOutputsAndNoFeatures) {
  auto est = TinyHmr(4);
  const data::Dataset& ds = testing::TinySplit();
  auto image = ds.LoadImage(1);
  ASSERT_TRUE(image.ok());
  const estimator::Estimate with = est->EstimateOne({*image, ds.sample(1).crop});
  est->set_features(false);
  const estimator::Estimate without = est->EstimateOne({*image, ds.sample(1).crop});
  ASSERT_TRUE(with.valid && without.valid);
  EXPECT_TRUE(without.features.empty());
  EXPECT_EQ(est->features_layout(), "");
  EXPECT_NEAR(with.camera.s, without.camera.s, 1e-4);
  EXPECT_NEAR((with.vertices - without.vertices).cwiseAbs().maxCoeff(), 0.f, 1e-4);
}

TEST(HmrFeatures, FingerprintNamesTheWeights) {
  auto a = TinyHmr(4), b = TinyHmr(4), c = TinyHmr(5);
  EXPECT_EQ(a->fingerprint().size(), 16u);
  EXPECT_EQ(a->fingerprint(), b->fingerprint());
  EXPECT_NE(a->fingerprint(), c->fingerprint());
}

TEST(ProbeTraining, FeaturesProbeRefusesPredictionsWithoutFeaturesNamingTheArray) {
  // TinySplit's predictions are sim-graphcmr's: no pred_features.
  ProbeTrainOptions o = TinyOptions();
  auto r = TrainProbe(testing::TinySplit(), {}, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("pred_features"), std::string::npos) << r.status().message();
  // The black-box probe needs only the outputs.
  o.architecture.inputs = ProbeInputs::kOutputs;
  auto ok = TrainProbe(testing::TinySplit(), {}, o);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->model.info().architecture.num_features, 0);
}

// The suite's folder (ScopedDir names its folder after the running test, which SetUpTestSuite does not have).
class SuiteDir {
 public:
  SuiteDir() : path_(fs::temp_directory_path() / ("posewatch_probe_suite_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~SuiteDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

class LabelledSplits : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new SuiteDir();
    est_ = TinyHmr(4).release();
    other_ = TinyHmr(9).release();
    LabelledSplit(dir_->file("main"), *est_, 6, 21);
    LabelledSplit(dir_->file("extra"), *est_, 3, 22);
    LabelledSplit(dir_->file("other"), *other_, 3, 23);
  }
  static void TearDownTestSuite() {
    delete est_;
    delete other_;
    delete dir_;
  }
  static data::Dataset Open(const std::string& name) {
    auto ds = data::Dataset::Open(dir_->file(name));
    if (!ds.ok()) throw std::runtime_error(ds.status().ToString());
    return std::move(ds).value();
  }
  static SuiteDir* dir_;
  static HmrEstimator* est_;
  static HmrEstimator* other_;
};
SuiteDir* LabelledSplits::dir_ = nullptr;
HmrEstimator* LabelledSplits::est_ = nullptr;
HmrEstimator* LabelledSplits::other_ = nullptr;

TEST_F(LabelledSplits, PredictionsCarryFeaturesAndMetaNamesTheNetwork) {
  const data::Dataset ds = Open("main");
  auto f = ds.NumPredictionFeatures();
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, est_->num_features());
  auto p = ds.prediction(0);
  ASSERT_TRUE(p.ok());
  ASSERT_TRUE(p->features.has_value());
  EXPECT_EQ(static_cast<int>(p->features->size()), est_->num_features());
  const std::string meta = ReadBytes(dir_->file("main") + "/meta.json");
  EXPECT_NE(meta.find(est_->fingerprint()), std::string::npos);
  EXPECT_NE(meta.find("posewatch-hmr/1 pooled:64"), std::string::npos);
}

TEST_F(LabelledSplits, ExtraSplitsOfAnotherEstimatorAreRefused) {
  const data::Dataset main = Open("main"), other = Open("other"), extra = Open("extra");
  auto r = TrainProbe(main, {&extra, &other}, TinyOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("estimator_fingerprint"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find(dir_->file("other")), std::string::npos) << r.status().message();
  EXPECT_TRUE(TrainProbe(main, {&extra}, TinyOptions()).ok());
}

TEST_F(LabelledSplits, ExtraSplitsWithAnotherBodyModelAreRefused) {
  // The built-in body under another name, and the extra split read with it: same vertex count, another model.
  body::BodyModelData other = body::BodyModel::Builtin().data();
  other.name = "other-body";
  auto model = body::BodyModel::FromData(std::move(other));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const std::string npz = dir_->file("other_body.npz");
  ASSERT_TRUE(model->SaveNpz(npz).ok());
  data::DatasetOverrides overrides;
  overrides.body_model = npz;
  auto extra = data::Dataset::Open(dir_->file("extra"), overrides);
  ASSERT_TRUE(extra.ok()) << extra.status().ToString();
  const data::Dataset main = Open("main");
  auto r = TrainProbe(main, {&*extra}, TinyOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("body model is 'other-body'"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find(dir_->file("extra")), std::string::npos) << r.status().message();
}

TEST_F(LabelledSplits, TrainingIsReproducibleForTheSameSeedAndData) {
  const data::Dataset main = Open("main"), extra = Open("extra");
  ProbeTrainOptions o = TinyOptions();
  auto a = TrainProbe(main, {&extra}, o);
  auto b = TrainProbe(main, {&extra}, o);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok());
  // Timings differ between runs; the weights and everything else must not. (The archive's bytes also hold the
  // temporary file's name, so the files are compared by what they load as.)
  a->model.mutable_info().training_summary_json.clear();
  b->model.mutable_info().training_summary_json.clear();
  EXPECT_TRUE(a->model.info().ToJson() == b->model.info().ToJson());
  ASSERT_TRUE(a->model.Save(dir_->file("a.pt")).ok());
  ASSERT_TRUE(b->model.Save(dir_->file("b.pt")).ok());
  auto la = ProbeModel::Load(dir_->file("a.pt")), lb = ProbeModel::Load(dir_->file("b.pt"));
  ASSERT_TRUE(la.ok() && lb.ok());
  const int64_t D = la->info().architecture.input_size();
  std::vector<float> x(static_cast<size_t>(8 * D));
  for (size_t k = 0; k < x.size(); ++k) x[k] = std::sin(0.37f * static_cast<float>(k)) * la->info().input_std[k % D];
  auto pa = la->PredictVectors(x, 8), pb = lb->PredictVectors(x, 8);
  ASSERT_TRUE(pa.ok() && pb.ok());
  for (size_t i = 0; i < 8; ++i) {
    for (int t = 0; t < kNumTargets; ++t) EXPECT_EQ((*pa)[i][t], (*pb)[i][t]) << i << " " << t;
  }
  EXPECT_EQ(a->summary.train_samples + a->summary.validation_samples + a->summary.skipped_samples,
            // main: train 50 % + validation 10 % of 24 samples; extra: all 12
            [&] {
              int64_t n = 12;
              for (data::Split s : data::SplitBySequence(main)) n += s != data::Split::kTest;
              return n;
            }());
  o.seed = 1;
  auto c = TrainProbe(main, {&extra}, o);
  ASSERT_TRUE(c.ok());
  auto pc = c->model.PredictVectors(x, 8);
  ASSERT_TRUE(pc.ok());
  EXPECT_NE((*pa)[0][1], (*pc)[0][1]);  // another seed, another model
}

TEST_F(LabelledSplits, ModelFileRoundTripsAndScoresThroughTheAtomFactory) {
  const data::Dataset main = Open("main");
  auto r = TrainProbe(main, {}, TinyOptions());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const std::string path = dir_->file("probe.pt");
  ASSERT_TRUE(r->model.Save(path).ok());
  EXPECT_TRUE(ProbeModel::IsProbeFile(path));
  auto loaded = ProbeModel::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->info().architecture.inputs, ProbeInputs::kFeatures);
  EXPECT_EQ(loaded->info().estimator_fingerprint, est_->fingerprint());
  // `score --atom FILE` goes through the atom factory, which must dispatch on the file's kind.
  RegisterLearnFactories();
  monitors::FactoryArgs args;
  args.model_path = path;
  args.body_model = main.body_model_ptr();
  auto m = monitors::MakeRegisteredMonitor("atom", args);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_NE(dynamic_cast<const ProbeMonitor*>(m->get()), nullptr);

  // A frame with features is judged, with the same numbers as the model's own Predict.
  auto prep = monitors::FramePreparer::Create(main.body_model_ptr(), monitors::FramePreparer::Options{});
  ASSERT_TRUE(prep.ok()) << prep.status().ToString();
  auto p = main.prediction(0);
  ASSERT_TRUE(p.ok());
  monitors::Frame f;
  f.pred_vertices = p->vertices;
  f.pred_camera = p->camera;
  f.pred_rotmat = p->rotmat;
  f.pred_betas = p->betas;
  f.pred_features = p->features;
  f.crop = main.sample(0).crop;
  monitors::PreparedFrame pf = prep->Prepare(f);
  monitors::MonitorOutput out = (*m)->Evaluate(pf, nullptr);
  ASSERT_TRUE(out.valid) << out.reason;
  EXPECT_GT(out.predicted.mpjpe_mm, 0.0);
  EXPECT_EQ(out.badness, out.predicted.mpjpe_mm);
  // Without features: invalid, naming what is missing — never a guess.
  f.pred_features.reset();
  monitors::PreparedFrame pf2 = prep->Prepare(f);
  monitors::MonitorOutput none = (*m)->Evaluate(pf2, nullptr);
  EXPECT_FALSE(none.valid);
  EXPECT_NE(none.reason.find("pred_features"), std::string::npos) << none.reason;
  EXPECT_TRUE(std::isnan(none.badness));
}

TEST_F(LabelledSplits, AMotionProbeFollowsTheTrackAndStillJudgesAFrameWithoutOne) {
  const data::Dataset main = Open("main");
  ProbeTrainOptions o = TinyOptions();
  EXPECT_TRUE(o.architecture.motion);  // the default
  auto r = TrainProbe(main, {}, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->model.info().architecture.motion);
  EXPECT_EQ(r->model.info().architecture.input_size(), 144 + 10 + 3 + 51 + est_->num_features() + 3);
  ASSERT_TRUE(r->model.Save(dir_->file("motion.pt")).ok());
  auto m = ProbeMonitor::Load(dir_->file("motion.pt"), {});
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  auto prep = monitors::FramePreparer::Create(main.body_model_ptr(), monitors::FramePreparer::Options{});
  ASSERT_TRUE(prep.ok());
  monitors::StreamState stream;
  for (int64_t i : main.SequenceOrder()) {
    auto p = main.prediction(i);
    ASSERT_TRUE(p.ok());
    monitors::Frame f;
    f.pred_vertices = p->vertices;
    f.pred_camera = p->camera;
    f.pred_rotmat = p->rotmat;
    f.pred_betas = p->betas;
    f.pred_features = p->features;
    f.crop = main.sample(i).crop;
    f.person_id = main.sample(i).seq_id;
    monitors::PreparedFrame pf = prep->Prepare(f);
    EXPECT_TRUE((*m)->Evaluate(pf, &stream).valid) << i;
    EXPECT_TRUE((*m)->Evaluate(pf, nullptr).valid) << i;  // no track: the cue is "not judged", not an error
  }
}

TEST(ProbeModelFile, AnAtomFileIsNotAProbe) {
  ScopedDir dir("probe_kind");
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 8;
  auto atom = AtomModel::Create(a, 1);
  ASSERT_TRUE(atom.ok());
  ASSERT_TRUE(atom->Save(dir.file("atom.pt")).ok());
  EXPECT_FALSE(ProbeModel::IsProbeFile(dir.file("atom.pt")));
  auto r = ProbeModel::Load(dir.file("atom.pt"));
  EXPECT_EQ(r.status().code(), base::StatusCode::kDataLoss);
  EXPECT_FALSE(ProbeModel::IsProbeFile(dir.file("missing.pt")));
}

TEST(ProbeArchitecture, OptionsValidate) {
  ProbeArchitecture a;
  a.num_features = 10;
  EXPECT_TRUE(a.Validate().ok());
  a.dropout = 0.95;
  EXPECT_FALSE(a.Validate().ok());
  a.dropout = 0.1;
  a.hidden = {0};
  EXPECT_FALSE(a.Validate().ok());
  a.hidden = {};
  EXPECT_TRUE(a.Validate().ok());
  a.num_features = 0;  // a features probe needs features
  EXPECT_FALSE(a.Validate().ok());
  a.inputs = ProbeInputs::kOutputs;
  EXPECT_TRUE(a.Validate().ok());
  EXPECT_EQ(a.input_size(), 144 + 10 + 3 + 51 + 3);  // the motion cue is read by default
  a.motion = false;
  EXPECT_EQ(a.input_size(), 144 + 10 + 3 + 51);
  ProbeTrainOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.epochs = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = ProbeTrainOptions{};
  o.extra_validation_fraction = 1.0;
  EXPECT_FALSE(o.Validate().ok());
  EXPECT_FALSE(ProbeInputsFromString("pixels").ok());
}

TEST(ProbeModel, EigenInferenceEqualsTheLibTorchForward) {
  ProbeModelInfo info;
  info.architecture.inputs = ProbeInputs::kOutputs;
  info.architecture.hidden = {32, 16};
  auto model = ProbeModel::Create(info, 7);
  ASSERT_TRUE(model.ok());
  const int64_t D = info.architecture.input_size(), n = 5;
  std::vector<float> x(static_cast<size_t>(n * D));
  for (size_t k = 0; k < x.size(); ++k) x[k] = std::cos(0.11f * static_cast<float>(k));
  auto fast = model->PredictVectors(x, n);
  ASSERT_TRUE(fast.ok());
  internal::ProbeNet& net = internal::ProbeAccess::impl(*model).net;
  torch::NoGradGuard no_grad;
  const torch::Tensor y = net->forward(torch::from_blob(x.data(), {n, D}, torch::kFloat32)).contiguous();
  for (int64_t i = 0; i < n; ++i) {
    for (int t = 0; t < kNumTargets; ++t) {
      const double v = y[i][t].item<double>();  // standardised, untransformed (unit statistics): raw = inverse(v)
      EXPECT_NEAR((*fast)[static_cast<size_t>(i)][static_cast<size_t>(t)],
                  ProbeTargetInverse(static_cast<Target>(t), v), 1e-5 * std::max(1.0, std::abs(v)))
          << i << " " << t;
    }
  }
}

TEST(ProbeTargets, TransformRoundTrips) {
  EXPECT_DOUBLE_EQ(ProbeTargetInverse(Target::kMpjpe, ProbeTargetTransform(Target::kMpjpe, 123.0)), 123.0);
  EXPECT_DOUBLE_EQ(ProbeTargetTransform(Target::kMaskIou, 0.4), 0.4);
  EXPECT_DOUBLE_EQ(ProbeTargetTransform(Target::kRec, 0.0), 0.0);  // clamped at 1 mm
}

}  // namespace
}  // namespace posewatch::learn
