#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <vector>

#include "posewatch/body/rotation.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/synth/estimator.h"
#include "posewatch/synth/scene.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {

using body::kPi;
const body::BodyModel& Model() { return body::BodyModel::Builtin(); }

// A few rendered frames of one sequence, shared by the tests (rendering is the slow part).
const std::vector<RenderedFrame>& Frames() {
  static const std::vector<RenderedFrame> frames = [] {
    const BackgroundLibrary bg = testing::ProceduralBackgrounds();
    std::vector<RenderedFrame> out;
    auto scene = SequenceScene::Create(Model(), bg, SceneOptions::Studio(), 6, base::Rng(77));
    for (int f = 0; f < 6; ++f) out.push_back(scene->Render(f).value());
    return out;
  }();
  return frames;
}

double Mpjpe(const EstimatorOutput& out, const FrameTruth& t) {
  const geometry::Points3f j17 = Model().Regress("h36m", out.vertices).value();
  metrics::GtJoints24 s = t.S;
  return metrics::ComputeJointLosses(j17, s).mpjpe_mm;
}

// Geodesic angle between two rotations (via the axis-angle of a * b^T, accurate also near 0).
double AngleBetween(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  const Eigen::Matrix3d d = body::ProjectToSO3(Eigen::Matrix3d(a.cast<double>() * b.cast<double>().transpose()));
  return body::MatrixToAxisAngle(d).norm();
}

TEST(FailureMode, NamesRoundTripAndUnknownIsInvalidArgument) {
  for (int i = 0; i < kNumFailureModes; ++i) {
    const auto m = static_cast<FailureMode>(i);
    EXPECT_EQ(*FailureModeFromString(ToString(m)), m);
  }
  EXPECT_EQ(FailureModeFromString("oops").status().code(), base::StatusCode::kInvalidArgument);
}

TEST(SimGraphCmrOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(SimGraphCmrOptions{}.Validate().ok());
  auto code = [](auto mutate) {
    SimGraphCmrOptions o;
    mutate(o);
    return o.Validate().code();
  };
  const auto kInvalid = base::StatusCode::kInvalidArgument;
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.reference_height_px = 0; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.weight_occlusion = -1; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.reference_contrast = 0; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.joint_rotation_sigma_rad = 4; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.temporal_correlation = 1.0; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.correlated_fraction = 1.5; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.failure_base_rate = -0.1; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.mean_burst_frames = 0.5; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.mode_persistence = 1.5; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.camera_fit_stride = 0; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.vertex_noise_m = std::nan(""); }), kInvalid);
  // Failure-mode weights and burst shape.
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.flip_yaw_weight = -1; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.misalign_weight_clutter = -0.5; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) {
              o.flip_yaw_weight = o.limb_swap_weight = o.depth_flip_weight = 0;
              o.mean_pose_weight = o.misalign_weight = o.wrong_shape_weight = 0;
            }),
            kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.max_burst_frames = 0; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.flip_yaw_sigma_rad = 4; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.limb_swap_legs_probability = 1.5; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.mean_pose_max_blend = 0.5; }), kInvalid) << "below the min";
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.misalign_max_log_scale = 0.1; }), kInvalid) << "below the min";
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.misalign_min_shift_m = -0.1; }), kInvalid);
  EXPECT_EQ(code([](SimGraphCmrOptions& o) { o.wrong_shape_max_beta_offset = 1.0; }), kInvalid) << "below the min";
  // One base weight alone is enough.
  SimGraphCmrOptions only_flip;
  only_flip.limb_swap_weight = only_flip.depth_flip_weight = 0;
  only_flip.mean_pose_weight = only_flip.misalign_weight = only_flip.wrong_shape_weight = 0;
  EXPECT_TRUE(only_flip.Validate().ok());
}

TEST(SimGraphCmrOptions, FailureWeightsAndBurstShapeDefaultToTheNumbersTheModelWasCalibratedWith) {
  // These were inline numbers before they became options; README "Calibration" was measured with them.
  const SimGraphCmrOptions o;
  const std::vector<std::pair<double, double>> expected = {
      {o.flip_yaw_weight, 1.0}, {o.flip_yaw_weight_small, 2.0}, {o.flip_yaw_weight_contrast, 1.0},
      {o.limb_swap_weight, 1.0}, {o.limb_swap_weight_atypicality, 2.0}, {o.limb_swap_weight_small, 1.0},
      {o.depth_flip_weight, 0.8}, {o.depth_flip_weight_atypicality, 2.0},
      {o.mean_pose_weight, 0.5}, {o.mean_pose_weight_occlusion, 4.0}, {o.mean_pose_weight_truncation, 4.0},
      {o.mean_pose_weight_blur, 0.5},
      {o.misalign_weight, 0.6}, {o.misalign_weight_truncation, 4.0}, {o.misalign_weight_clutter, 2.0},
      {o.misalign_weight_occlusion, 2.0},
      {o.wrong_shape_weight, 0.5}, {o.wrong_shape_weight_occlusion, 2.0}, {o.wrong_shape_weight_small, 1.0},
      {o.flip_yaw_sigma_rad, 0.2}, {o.flip_yaw_jitter_rad, 0.05},
      {o.limb_swap_legs_probability, 0.6}, {o.limb_swap_arms_probability, 0.6},
      {o.mean_pose_min_blend, 0.7}, {o.mean_pose_max_blend, 1.0},
      {o.misalign_scale_probability, 0.6}, {o.misalign_min_log_scale, 0.2}, {o.misalign_max_log_scale, 0.45},
      {o.misalign_shift_probability, 0.5}, {o.misalign_min_shift_m, 0.15}, {o.misalign_max_shift_m, 0.45},
      {o.wrong_shape_min_beta_offset, 1.8}, {o.wrong_shape_max_beta_offset, 3.2}};
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_EQ(expected[i].first, expected[i].second) << "entry " << i;
  EXPECT_EQ(o.max_burst_frames, 50);
}

TEST(SimGraphCmrOptions, SetByNameChangesExactlyThatFieldAndNamesBadInput) {
  SimGraphCmrOptions o;
  ASSERT_TRUE(o.Set("correlated_fraction=0.9").ok());
  EXPECT_DOUBLE_EQ(o.correlated_fraction, 0.9);
  EXPECT_DOUBLE_EQ(o.temporal_correlation, SimGraphCmrOptions{}.temporal_correlation);
  ASSERT_TRUE(o.Set("camera_fit_stride=2").ok());
  EXPECT_EQ(o.camera_fit_stride, 2);
  ASSERT_TRUE(o.Set("forced_failure=limb_swap").ok());
  ASSERT_TRUE(o.forced_failure.has_value());
  EXPECT_EQ(*o.forced_failure, FailureMode::kLimbSwap);
  ASSERT_TRUE(o.Set("forced_failure=unset").ok());
  EXPECT_FALSE(o.forced_failure.has_value());
  // Every advertised name is settable.
  for (const std::string& name : SimGraphCmrOptions::FieldNames()) {
    SimGraphCmrOptions p;
    const std::string value = name == "forced_failure" ? "none" : "1";
    EXPECT_TRUE(p.Set(name + "=" + value).ok()) << name;
  }

  const base::Status unknown = o.Set("correlation=0.5");
  EXPECT_EQ(unknown.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.message().find("correlation"), std::string::npos);
  EXPECT_NE(unknown.message().find("temporal_correlation"), std::string::npos) << "lists the known names";
  for (const char* bad : {"betas_sigma=abc", "betas_sigma=", "=1", "betas_sigma", "betas_sigma=1x",
                          "betas_sigma=nan", "camera_fit_stride=1.5", "forced_failure=sideways"}) {
    const base::Status s = o.Set(bad);
    EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(s.message().find(bad), std::string::npos) << s.message();
  }
  // Out-of-range values are accepted by Set and refused by Validate.
  ASSERT_TRUE(o.Set("correlated_fraction=1.5").ok());
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
}

TEST(SimGraphCmr, DifficultyFollowsTheDocumentedFormula) {
  SimGraphCmrOptions o;
  auto est = SimGraphCmr::Create(Model(), o).value();
  HiddenFactors f;
  f.height_px = o.reference_height_px;  // no size term
  f.contrast = 1.0;                     // no contrast term
  EXPECT_DOUBLE_EQ(est->Difficulty(f), 0.0);
  f.height_px = 100.0;
  f.occlusion = 0.2;
  f.truncation = 0.1;
  f.contrast = 0.05;
  f.clutter = 0.3;
  f.blur_px = 1.5;
  f.atypicality = 0.4;
  const double expected = o.weight_small * std::log(o.reference_height_px / 100.0) + o.weight_occlusion * 0.2 +
                          o.weight_truncation * 0.1 + o.weight_contrast * (1.0 - 0.05 / o.reference_contrast) +
                          o.weight_clutter * 0.3 + o.weight_blur * 1.5 + o.weight_atypicality * 0.4;
  EXPECT_NEAR(est->Difficulty(f), expected, 1e-12);
}

TEST(SimGraphCmr, ZeroErrorReproducesTheGroundTruth) {
  auto est = SimGraphCmr::Create(Model(), testing::PerfectEstimator()).value();
  base::Rng rng(1);
  auto state = est->NewSequence(rng);
  for (const RenderedFrame& fr : Frames()) {
    auto out = est->Predict(fr.truth, fr.factors, state.get(), rng);
    ASSERT_TRUE(out.ok());
    EXPECT_EQ(out->failure, FailureMode::kNone);
    EXPECT_TRUE(out->vertices.isApprox(fr.truth.vertices_m, 1e-5f));
    EXPECT_LT(Mpjpe(*out, fr.truth), 1e-3);
    for (size_t j = 0; j < 24; ++j) EXPECT_LT(AngleBetween(out->rotmat[j], fr.truth.rotations[j]), 1e-4);
    EXPECT_TRUE(out->camera.IsUsable());
    // pred_pose is the axis-angle of pred_rotmat.
    const body::RotationSet back = body::PoseToRotations(out->pose.data());
    for (size_t j = 0; j < 24; ++j) EXPECT_TRUE(back[j].isApprox(out->rotmat[j], 1e-6f));
  }
}

TEST(SimGraphCmr, RejectsAForeignState) {
  class OtherState : public EstimatorState {};
  auto est = SimGraphCmr::Create(Model(), {}).value();
  OtherState other;
  base::Rng rng(0);
  EXPECT_EQ(est->Predict(Frames()[0].truth, Frames()[0].factors, &other, rng).status().code(),
            base::StatusCode::kInvalidArgument);
}

TEST(SimGraphCmr, ErrorsGrowWithDifficulty) {
  SimGraphCmrOptions o;
  o.forced_failure = FailureMode::kNone;
  o.sequence_sigma = 0.0;
  auto est = SimGraphCmr::Create(Model(), o).value();
  HiddenFactors easy;
  easy.height_px = 300;
  easy.contrast = 0.5;
  HiddenFactors hard = easy;
  hard.height_px = 60;
  hard.occlusion = 0.4;
  hard.contrast = 0.03;
  EXPECT_GT(est->Difficulty(hard), est->Difficulty(easy) + 1.0);
  double sum_easy = 0, sum_hard = 0;
  int n = 0;
  for (uint64_t seed = 0; seed < 40; ++seed) {
    const RenderedFrame& fr = Frames()[seed % Frames().size()];
    base::Rng r1(seed), r2(seed);
    auto s1 = est->NewSequence(r1);
    auto s2 = est->NewSequence(r2);
    sum_easy += Mpjpe(est->Predict(fr.truth, easy, s1.get(), r1).value(), fr.truth);
    sum_hard += Mpjpe(est->Predict(fr.truth, hard, s2.get(), r2).value(), fr.truth);
    ++n;
  }
  EXPECT_GT(sum_hard / n, 1.5 * sum_easy / n);
}

TEST(SimGraphCmr, EachFailureModeDoesWhatItsNameSays) {
  const RenderedFrame& fr = Frames()[2];
  const FrameTruth& t = fr.truth;
  auto run = [&](FailureMode mode) {
    SimGraphCmrOptions o = testing::PerfectEstimator();
    o.forced_failure = mode;
    auto est = SimGraphCmr::Create(Model(), o).value();
    base::Rng rng(5);
    auto state = est->NewSequence(rng);
    EstimatorOutput out = est->Predict(t, fr.factors, state.get(), rng).value();
    EXPECT_EQ(out.failure, mode);
    return out;
  };
  const Eigen::Matrix3f mirror = Eigen::Vector3f(-1, 1, 1).asDiagonal();
  {  // flip_yaw: the body is turned by about 180 degrees about its own vertical axis.
    const EstimatorOutput out = run(FailureMode::kFlipYaw);
    EXPECT_GT(AngleBetween(out.rotmat[0], t.rotations[0]), kPi - 0.7);
    const Eigen::Vector3f up_pred = out.rotmat[0].col(1), up_gt = t.rotations[0].col(1);
    EXPECT_GT(up_pred.dot(up_gt), 0.98f);
    EXPECT_GT(Mpjpe(out, t), 100.0);
  }
  {  // limb_swap: (legs or arms) exchanged and mirrored.
    const EstimatorOutput out = run(FailureMode::kLimbSwap);
    const bool legs = (out.rotmat[1] - mirror * t.rotations[2] * mirror).norm() < 1e-4f;
    const bool arms = (out.rotmat[16] - mirror * t.rotations[17] * mirror).norm() < 1e-4f;
    EXPECT_TRUE(legs || arms);
  }
  {  // depth_flip: exactly one limb root rotated, the rest untouched.
    const EstimatorOutput out = run(FailureMode::kDepthFlip);
    int changed = 0;
    for (int j : {1, 2, 16, 17}) changed += AngleBetween(out.rotmat[static_cast<size_t>(j)], t.rotations[static_cast<size_t>(j)]) > 0.05;
    EXPECT_EQ(changed, 1);
    EXPECT_LT(AngleBetween(out.rotmat[0], t.rotations[0]), 1e-4);
  }
  {  // mean_pose: the body joints move towards the mean pose; the betas shrink towards 0.
    const EstimatorOutput out = run(FailureMode::kMeanPose);
    double norm_pred = 0, norm_gt = 0;
    for (size_t k = 0; k < t.betas.size(); ++k) {
      norm_pred += out.betas[k] * out.betas[k];
      norm_gt += t.betas[k] * t.betas[k];
    }
    EXPECT_LT(norm_pred, 0.1 * norm_gt + 1e-6);
  }
  {  // misalign: the camera moves far from the perfect fit; the mesh does not.
    const EstimatorOutput perfect = run(FailureMode::kNone);
    const EstimatorOutput out = run(FailureMode::kMisalign);
    EXPECT_TRUE(out.vertices.isApprox(perfect.vertices, 1e-5f));
    const double ds = std::abs(std::log(out.camera.s / perfect.camera.s));
    const double dt = std::hypot(out.camera.tx - perfect.camera.tx, out.camera.ty - perfect.camera.ty);
    EXPECT_TRUE(ds > 0.19 || dt > 0.14) << "ds " << ds << " dt " << dt;
  }
  {  // wrong_shape: betas at least 1.8 away in some component.
    const EstimatorOutput out = run(FailureMode::kWrongShape);
    double max_diff = 0;
    for (size_t k = 0; k < t.betas.size(); ++k) max_diff = std::max(max_diff, double(std::abs(out.betas[k] - t.betas[k])));
    EXPECT_GT(max_diff, 1.7);
  }
}

TEST(SimGraphCmr, FailuresComeInBurstsAndErrorsAreCorrelatedInTime) {
  SimGraphCmrOptions o;
  o.failure_base_rate = 0.1;
  auto est = SimGraphCmr::Create(Model(), o).value();
  base::Rng rng(42);
  auto state = est->NewSequence(rng);
  const RenderedFrame& fr = Frames()[0];
  int bursts = 0, failed = 0;
  std::vector<FailureMode> burst_modes;
  FailureMode prev = FailureMode::kNone;
  std::vector<double> err;  // global orientation error about one axis, in failure-free frames
  for (int i = 0; i < 3000; ++i) {
    const EstimatorOutput out = est->Predict(fr.truth, fr.factors, state.get(), rng).value();
    if (out.failure != FailureMode::kNone) {
      ++failed;
      if (prev != out.failure) {
        ++bursts;
        burst_modes.push_back(out.failure);
      }
    }
    prev = out.failure;
    const Eigen::Matrix3d d = out.rotmat[0].cast<double>() * fr.truth.rotations[0].cast<double>().transpose();
    err.push_back(out.failure == FailureMode::kFlipYaw ? std::nan("") : body::MatrixToAxisAngle(d).x());
  }
  ASSERT_GT(bursts, 20);
  EXPECT_GT(static_cast<double>(failed) / bursts, 1.8) << "mean burst length (default 2.5)";
  int repeats = 0;
  for (size_t i = 1; i < burst_modes.size(); ++i) repeats += burst_modes[i] == burst_modes[i - 1];
  EXPECT_GT(static_cast<double>(repeats) / static_cast<double>(burst_modes.size() - 1), o.mode_persistence - 0.15)
      << "a sequence's bursts tend to repeat its mode";
  double num = 0, den = 0, mean = 0;
  int n = 0;
  for (double e : err) if (!std::isnan(e)) { mean += e; ++n; }
  mean /= n;
  for (size_t i = 1; i < err.size(); ++i) {
    if (std::isnan(err[i]) || std::isnan(err[i - 1])) continue;
    num += (err[i] - mean) * (err[i - 1] - mean);
    den += (err[i] - mean) * (err[i] - mean);
  }
  // Lag-1 autocorrelation = correlated_fraction * temporal_correlation = 0.48 for the defaults.
  EXPECT_NEAR(num / den, o.correlated_fraction * o.temporal_correlation, 0.12);
}

// Failures at every frame (hazard 1, no persistence), so that every burst draws a mode and a shape.
SimGraphCmrOptions AlwaysFailing() {
  SimGraphCmrOptions o;
  o.failure_base_rate = 1.0;
  o.max_hazard = 1.0;
  o.mode_persistence = 0.0;
  return o;
}

std::vector<EstimatorOutput> RunSequence(const SimGraphCmrOptions& o, uint64_t seed, int repeats) {
  auto est = SimGraphCmr::Create(Model(), o).value();
  base::Rng rng(seed);
  auto state = est->NewSequence(rng);
  std::vector<EstimatorOutput> outs;
  for (int r = 0; r < repeats; ++r) {
    for (const RenderedFrame& fr : Frames()) outs.push_back(est->Predict(fr.truth, fr.factors, state.get(), rng).value());
  }
  return outs;
}

TEST(SimGraphCmr, DefaultFailureModelReproducesThePredictionsRecordedBeforeItBecameOptions) {
  // Recorded with the inline numbers the options replaced (the generated splits were compared byte for byte);
  // a change here means seeded splits change.
  const std::vector<EstimatorOutput> outs = RunSequence(AlwaysFailing(), 2024, 1);
  ASSERT_EQ(outs.size(), 6u);
  const std::vector<FailureMode> modes = {FailureMode::kDepthFlip, FailureMode::kLimbSwap, FailureMode::kLimbSwap,
                                          FailureMode::kLimbSwap,  FailureMode::kLimbSwap, FailureMode::kWrongShape};
  const std::vector<double> scales = {1.073210097660066,  1.0675358817998888, 1.065943425539529,
                                      1.0707526150631401, 1.0163625119287629, 1.0362037020804391};
  for (size_t i = 0; i < outs.size(); ++i) {
    EXPECT_EQ(outs[i].failure, modes[i]) << "frame " << i;
    EXPECT_NEAR(outs[i].camera.s, scales[i], 1e-9 * scales[i]) << "frame " << i;
  }
}

TEST(SimGraphCmr, FailureModeWeightsSetByNameSteerWhichFailureIsDrawn) {
  const std::vector<EstimatorOutput> base = RunSequence(AlwaysFailing(), 7, 4);
  SimGraphCmrOptions o = AlwaysFailing();
  ASSERT_TRUE(o.Set("depth_flip_weight=1e6").ok());  // as synth --sim-option depth_flip_weight=1e6
  const std::vector<EstimatorOutput> steered = RunSequence(o, 7, 4);
  int base_depth = 0, steered_depth = 0;
  for (const EstimatorOutput& out : base) base_depth += out.failure == FailureMode::kDepthFlip;
  for (const EstimatorOutput& out : steered) {
    EXPECT_NE(out.failure, FailureMode::kNone);
    steered_depth += out.failure == FailureMode::kDepthFlip;
  }
  EXPECT_LT(base_depth, static_cast<int>(base.size()) / 2) << "the defaults mix the modes";
  EXPECT_EQ(steered_depth, static_cast<int>(steered.size()));
}

TEST(SimGraphCmr, MisalignBurstShapeSetsTheCameraScaleError) {
  // Same seed, same draws: only the size of the scale error differs, so the scales differ by exactly
  // exp(+-(0.3 - 0.1)).
  SimGraphCmrOptions a = AlwaysFailing();
  a.forced_failure = FailureMode::kMisalign;
  a.misalign_scale_probability = 1.0;
  SimGraphCmrOptions b = a;
  a.misalign_min_log_scale = a.misalign_max_log_scale = 0.3;
  b.misalign_min_log_scale = b.misalign_max_log_scale = 0.1;
  const std::vector<EstimatorOutput> oa = RunSequence(a, 11, 1), ob = RunSequence(b, 11, 1);
  for (size_t i = 0; i < oa.size(); ++i) {
    EXPECT_NEAR(std::abs(std::log(oa[i].camera.s / ob[i].camera.s)), 0.2, 1e-9) << "frame " << i;
    EXPECT_DOUBLE_EQ(oa[i].camera.tx, ob[i].camera.tx);
  }
}

}  // namespace
}  // namespace posewatch::synth
