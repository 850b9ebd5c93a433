// src/learn/hmr/hmr_data.cc — the estimator's training samples, augmentation and batches (see hmr_data.h).
#include "learn/hmr/hmr_data.h"

#include <opencv2/imgproc.hpp>

#include <atomic>
#include <cmath>
#include <mutex>

#include "learn/hmr/hmr_net.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/synth/background.h"
#include "posewatch/synth/scene.h"

namespace posewatch::learn::internal {
namespace {

constexpr uint64_t kRenderSalt = 0x686d722d64617461ULL;  // "hmr-data"

int ContextPixels(int input_size, double context) {
  return static_cast<int>(std::lround(input_size * context));
}

// The crop of the context window (same centre, `context` box sides) at `px` pixels.
cv::Mat ContextCrop(const cv::Mat& image, const geometry::CropWindow& box, double context, int px) {
  geometry::CropWindow w = box;
  w.scale = box.scale * context;
  return render::CropImage(image, w, px);
}

void StoreCrop(const cv::Mat& crop, HmrSample* s) {
  const cv::Mat c = crop.isContinuous() ? crop : crop.clone();
  s->crop.assign(c.data, c.data + c.total() * c.elemSize());
}

void StoreRotations(const body::RotationSet& R, HmrSample* s) {
  for (int j = 0; j < 24; ++j) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) s->rotmat[static_cast<size_t>(9 * j + 3 * r + c)] = R[static_cast<size_t>(j)](r, c);
    }
  }
}

void StoreJoints(const Eigen::Matrix<float, 24, 4, Eigen::RowMajor>& S,
                 const Eigen::Matrix<float, 24, 3, Eigen::RowMajor>& part, const geometry::CropWindow& box,
                 HmrSample* s) {
  const double h = box.size_px();
  for (int j = 0; j < 17; ++j) {
    const int g = body::kH36mToGt24[static_cast<size_t>(j)];
    for (int c = 0; c < 3; ++c) s->joints3d[static_cast<size_t>(3 * j + c)] = S(g, c);
    s->joints2d[static_cast<size_t>(3 * j + 0)] = static_cast<float>(2.0 * (part(g, 0) - box.center_px.x()) / h);
    s->joints2d[static_cast<size_t>(3 * j + 1)] = static_cast<float>(2.0 * (part(g, 1) - box.center_px.y()) / h);
    s->joints2d[static_cast<size_t>(3 * j + 2)] = part(g, 2) > 0.f ? 1.f : 0.f;
  }
}

void StoreCamera(const geometry::WeakPerspectiveCamera& cam, HmrSample* s) {
  s->camera = {static_cast<float>(cam.s), static_cast<float>(cam.tx), static_cast<float>(cam.ty)};
}

}  // namespace

base::StatusOr<HmrSampleSet> RenderHmrSamples(const body::BodyModel& model, int64_t count, int frames,
                                              uint64_t seed, int input_size, double context, int num_betas,
                                              bool procedural_backgrounds, const base::ProgressCallback& progress) {
  HmrSampleSet set;
  set.context_px = ContextPixels(input_size, context);
  set.context = static_cast<double>(set.context_px) / input_size;
  set.num_betas = num_betas;
  if (count <= 0) return set;
  synth::BackgroundOptions bo;
  bo.force_procedural = procedural_backgrounds;
  POSEWATCH_ASSIGN_OR_RETURN(synth::BackgroundLibrary backgrounds,
                             synth::BackgroundLibrary::Create(bo, synth::BackgroundPool::kTrain));
  const synth::SceneOptions scene_options = synth::SceneOptions::Studio();
  const int64_t sequences = (count + frames - 1) / frames;
  set.samples.resize(static_cast<size_t>(count));
  const base::Rng root(seed ^ kRenderSalt);
  std::mutex mu;
  base::Status first_error;
  std::atomic<bool> stop{false};
  std::atomic<int64_t> done{0};
  base::ParallelFor(sequences, [&](int64_t q) {
    if (stop.load()) return;
    const int nf = static_cast<int>(std::min<int64_t>(frames, count - q * frames));
    auto fail = [&](const base::Status& s) {
      std::lock_guard<std::mutex> lock(mu);
      if (first_error.ok()) first_error = s;
      stop = true;
    };
    base::StatusOr<synth::SequenceScene> scene =
        synth::SequenceScene::Create(model, backgrounds, scene_options, nf, root.Fork(static_cast<uint64_t>(q)));
    if (!scene.ok()) return fail(scene.status());
    for (int f = 0; f < nf; ++f) {
      base::StatusOr<synth::RenderedFrame> fr = scene->Render(f);
      if (!fr.ok()) return fail(fr.status());
      HmrSample& s = set.samples[static_cast<size_t>(q * frames + f)];
      const synth::FrameTruth& t = fr->truth;
      const cv::Mat crop = ContextCrop(fr->image, t.crop, set.context, set.context_px);
      if (crop.empty()) return fail(base::InternalError("RenderHmrSamples: empty crop"));
      StoreCrop(crop, &s);
      StoreRotations(t.rotations, &s);
      s.betas.assign(static_cast<size_t>(num_betas), 0.f);
      for (int b = 0; b < num_betas && b < static_cast<int>(t.betas.size()); ++b) s.betas[static_cast<size_t>(b)] = t.betas[static_cast<size_t>(b)];
      StoreJoints(t.S, t.part, t.crop, &s);
      // The true camera: the weak-perspective fit to the GT mesh as the scene camera sees it in the crop.
      const int stride = 4;
      const int n_fit = (static_cast<int>(t.vertices_m.rows()) + stride - 1) / stride;
      geometry::Points3f X(n_fit, 3);
      for (int i = 0; i < n_fit; ++i) X.row(i) = t.vertices_m.row(i * stride);
      const geometry::Points2f uv = t.camera.Project(X);
      geometry::Points2f uv_crop(n_fit, 2);
      for (int i = 0; i < n_fit; ++i) {
        const Eigen::Vector2d p = t.crop.ToCrop(Eigen::Vector2d(uv(i, 0), uv(i, 1)));
        uv_crop(i, 0) = static_cast<float>(p.x());
        uv_crop(i, 1) = static_cast<float>(p.y());
      }
      base::StatusOr<geometry::WeakPerspectiveCamera> cam = geometry::FitWeakPerspective(X, uv_crop);
      if (!cam.ok()) return fail(cam.status().WithContext("RenderHmrSamples: camera fit"));
      StoreCamera(*cam, &s);
      for (int c = 0; c < 3; ++c) s.root[static_cast<size_t>(c)] = t.joints_m(0, c);
      s.sequence = q;
      const int64_t d = ++done;
      {
        std::lock_guard<std::mutex> lock(mu);
        if (!base::ReportProgress(progress, {"estimator data", d, count, ""}) || base::CancellationRequested()) stop = true;
      }
    }
  });
  if (!first_error.ok()) return first_error;
  if (stop.load()) return base::CancelledError("rendering the estimator's training samples was cancelled");
  return set;
}

base::StatusOr<HmrSampleSet> LoadHmrSamples(const data::Dataset& dataset, const std::vector<int64_t>& rows,
                                            int input_size, double context, int num_betas,
                                            const base::ProgressCallback& progress) {
  HmrSampleSet set;
  set.context_px = ContextPixels(input_size, context);
  set.context = static_cast<double>(set.context_px) / input_size;
  set.num_betas = num_betas;
  const body::BodyModel& model = dataset.body_model();
  if (!model.HasRegressor("h36m")) {
    return base::InvalidArgumentError(dataset.spec().name + ": the body model has no 'h36m' regressor");
  }
  set.samples.resize(rows.size());
  std::mutex mu;
  base::Status first_error;
  std::atomic<bool> stop{false};
  std::atomic<int64_t> done{0};
  const int64_t n = static_cast<int64_t>(rows.size());
  base::ParallelFor(n, [&](int64_t k) {
    if (stop.load()) return;
    auto fail = [&](const base::Status& s) {
      std::lock_guard<std::mutex> lock(mu);
      if (first_error.ok()) first_error = s;
      stop = true;
    };
    const int64_t i = rows[static_cast<size_t>(k)];
    const data::Sample& smp = dataset.sample(i);
    const std::string where = dataset.spec().name + " sample " + std::to_string(i);
    if (!smp.has_joints3d || !smp.has_joints2d || !smp.has_smpl) {
      return fail(base::InvalidArgumentError(where + ": training the estimator needs S, part, pose and shape (found" +
                                             std::string(smp.has_joints3d ? "" : " no S") +
                                             (smp.has_joints2d ? "" : " no part") +
                                             (smp.has_smpl ? "" : " no pose/shape") + ")"));
    }
    base::StatusOr<cv::Mat> image = dataset.LoadImage(i);
    if (!image.ok()) return fail(image.status());
    HmrSample& s = set.samples[static_cast<size_t>(k)];
    const cv::Mat crop = ContextCrop(*image, smp.crop, set.context, set.context_px);
    if (crop.empty()) return fail(base::InvalidArgumentError(where + ": empty crop window"));
    StoreCrop(crop.channels() == 3 ? crop : cv::Mat(), &s);
    const body::RotationSet R = body::PoseToRotations(smp.pose.data());
    StoreRotations(R, &s);
    s.betas.assign(static_cast<size_t>(num_betas), 0.f);
    for (int b = 0; b < num_betas && b < static_cast<int>(smp.betas.size()); ++b) s.betas[static_cast<size_t>(b)] = smp.betas[static_cast<size_t>(b)];
    StoreJoints(smp.joints3d, smp.joints2d, smp.crop, &s);
    // The true camera: the weak-perspective fit of the GT mesh's H36M joints to their 2D positions.
    body::BodyOutput out;
    base::Status fs = model.Forward(R, s.betas.data(), std::min(num_betas, model.num_betas()), &out);
    if (!fs.ok()) return fail(fs.WithContext(where));
    base::StatusOr<geometry::Points3f> j17 = model.Regress("h36m", out.vertices);
    if (!j17.ok()) return fail(j17.status().WithContext(where));
    geometry::Points2f uv(17, 2);
    std::vector<float> w(17);
    for (int j = 0; j < 17; ++j) {
      const int g = body::kH36mToGt24[static_cast<size_t>(j)];
      const Eigen::Vector2d q = smp.crop.ToCrop(Eigen::Vector2d(smp.joints2d(g, 0), smp.joints2d(g, 1)));
      uv(j, 0) = static_cast<float>(q.x());
      uv(j, 1) = static_cast<float>(q.y());
      w[static_cast<size_t>(j)] = smp.joints2d(g, 2) > 0.f ? 1.f : 0.f;
    }
    base::StatusOr<geometry::WeakPerspectiveCamera> cam = geometry::FitWeakPerspective(*j17, uv, &w);
    if (!cam.ok()) return fail(cam.status().WithContext(where + ": camera fit"));
    StoreCamera(*cam, &s);
    for (int c = 0; c < 3; ++c) s.root[static_cast<size_t>(c)] = out.joints(0, c);
    s.sequence = smp.seq_id >= 0 ? smp.seq_id : -1 - i;
    const int64_t d = ++done;
    {
      std::lock_guard<std::mutex> lock(mu);
      if (!base::ReportProgress(progress, {"estimator data", d, n, ""}) || base::CancellationRequested()) stop = true;
    }
  });
  if (!first_error.ok()) return first_error;
  if (stop.load()) return base::CancelledError("loading the estimator's training samples was cancelled");
  for (const HmrSample& s : set.samples) {
    if (s.crop.empty()) return base::InvalidArgumentError(dataset.spec().name + ": images must be 3-channel");
  }
  return set;
}

HmrMeanParameters ComputeMeanParameters(const HmrSampleSet& set, int num_betas) {
  HmrMeanParameters mean;
  mean.betas.assign(static_cast<size_t>(num_betas), 0.f);
  const double n = static_cast<double>(set.samples.size());
  if (set.samples.empty()) {
    for (int j = 0; j < 24; ++j) {
      const Eigen::Matrix<float, 6, 1> six = body::MatrixToSixD(Eigen::Matrix3f::Identity().eval());
      for (int q = 0; q < 6; ++q) mean.rot6d[static_cast<size_t>(6 * j + q)] = six(q);
    }
    return mean;
  }
  for (int j = 0; j < 24; ++j) {
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (const HmrSample& s : set.samples) {
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) sum(r, c) += s.rotmat[static_cast<size_t>(9 * j + 3 * r + c)];
      }
    }
    const Eigen::Matrix3d R = body::ProjectToSO3(sum / n);
    const Eigen::Matrix<double, 6, 1> six = body::MatrixToSixD(R);
    for (int q = 0; q < 6; ++q) mean.rot6d[static_cast<size_t>(6 * j + q)] = static_cast<float>(six(q));
  }
  std::array<double, 3> cam{0, 0, 0};
  std::vector<double> betas(static_cast<size_t>(num_betas), 0.0);
  for (const HmrSample& s : set.samples) {
    for (int c = 0; c < 3; ++c) cam[static_cast<size_t>(c)] += s.camera[static_cast<size_t>(c)];
    for (int b = 0; b < num_betas && b < static_cast<int>(s.betas.size()); ++b) betas[static_cast<size_t>(b)] += s.betas[static_cast<size_t>(b)];
  }
  for (int c = 0; c < 3; ++c) mean.camera[static_cast<size_t>(c)] = static_cast<float>(cam[static_cast<size_t>(c)] / n);
  for (int b = 0; b < num_betas; ++b) mean.betas[static_cast<size_t>(b)] = static_cast<float>(betas[static_cast<size_t>(b)] / n);
  return mean;
}

namespace {

// A sample's random similarity (hmr_data.h): scale sigma, shift (dx, dy) in crop units, rotation theta in
// radians. The default is the identity (no augmentation).
struct Similarity {
  double sigma = 1.0, dx = 0.0, dy = 0.0, theta = 0.0;
};

Similarity DrawSimilarity(const HmrAugmentOptions& augment, base::Rng& rng) {
  Similarity g;
  g.sigma = 1.0 + rng.Uniform(-augment.scale_jitter, augment.scale_jitter);
  g.dx = 2.0 * rng.Uniform(-augment.translation_jitter, augment.translation_jitter);
  g.dy = 2.0 * rng.Uniform(-augment.translation_jitter, augment.translation_jitter);
  if (rng.Uniform() < augment.rotation_probability) {
    g.theta = rng.Uniform(-augment.rotation_deg, augment.rotation_deg) * M_PI / 180.0;
  }
  return g;
}

// The sample's context crop seen through the similarity g, at S x S pixels (black outside the crop).
cv::Mat WarpCrop(const HmrSampleSet& set, const HmrSample& s, const Similarity& g, int S) {
  const double R = set.context_px;
  const double ctx = set.context;
  const double c = std::cos(g.theta), sn = std::sin(g.theta);
  // Output pixel (x, y) -> source pixel: src = k1 (sigma R^T ((2/S)(x + 0.5) - 1) + d) + k0 (hmr_data.h).
  const double k1 = R / (2.0 * ctx), k0 = R / 2.0 - 0.5;
  const double a = 2.0 / S, v = 1.0 / S - 1.0;
  const double sigma = g.sigma, dx = g.dx, dy = g.dy;
  // R^T = [[c, s], [-s, c]]
  cv::Matx23d M(k1 * sigma * c * a, k1 * sigma * sn * a, k1 * (sigma * (c * v + sn * v) + dx) + k0,
                k1 * sigma * -sn * a, k1 * sigma * c * a, k1 * (sigma * (-sn * v + c * v) + dy) + k0);
  const cv::Mat src(set.context_px, set.context_px, CV_8UC3, const_cast<uint8_t*>(s.crop.data()));
  cv::Mat dst;
  cv::warpAffine(src, dst, M, cv::Size(S, S), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                 cv::Scalar(0, 0, 0));
  return dst;
}

// The pixel augmentations, drawn from rng in this order: colour gains, then maybe a down-and-up sampling, a
// blur, Gaussian noise.
void JitterPixels(const HmrAugmentOptions& augment, int S, base::Rng& rng, cv::Mat& dst) {
  const double cj = augment.colour_jitter;
  const cv::Scalar gains(rng.Uniform(1 - cj, 1 + cj), rng.Uniform(1 - cj, 1 + cj), rng.Uniform(1 - cj, 1 + cj));
  cv::multiply(dst, gains, dst);
  if (rng.Uniform() < augment.downsample_probability) {
    const double f = rng.Uniform(augment.min_downsample, 1.0);
    const int small = std::max(8, static_cast<int>(std::lround(S * f)));
    cv::Mat tiny;
    cv::resize(dst, tiny, cv::Size(small, small), 0, 0, cv::INTER_AREA);
    cv::resize(tiny, dst, cv::Size(S, S), 0, 0, cv::INTER_LINEAR);
  }
  if (rng.Uniform() < augment.blur_probability) {
    const double bs = rng.Uniform(0.3, std::max(0.31, augment.max_blur_px));
    cv::GaussianBlur(dst, dst, cv::Size(0, 0), bs);
  }
  const double ns = rng.Uniform(0.0, augment.max_noise);
  if (ns > 0.05) {
    cv::Mat noise(dst.size(), CV_16SC3);
    cv::RNG cvrng(rng.NextU64());
    cvrng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(ns));
    cv::Mat d16;
    dst.convertTo(d16, CV_16SC3);
    d16 += noise;
    d16.convertTo(dst, CV_8UC3);
  }
}

// The label tensors' data of a batch with nb betas.
struct LabelData {
  float* rot;
  float* bet;
  float* j3;
  float* j2;
  float* cam;
  int nb;
};

// Sample s's labels under the similarity g, into row k of the label tensors. Under u' = (1/sigma) R2 (u - d):
// R0' = Rz R0 turns the mesh about the root joint J0, X' = Rz X + (I - Rz) J0, so s' = s / sigma and
// t' = R2 (t - d/s) - ((I - Rz) J0)_xy; pelvis-centred 3D joints are simply turned.
void WriteLabels(const HmrSample& s, const Similarity& g, int64_t k, const LabelData& out) {
  const double c = std::cos(g.theta), sn = std::sin(g.theta);
  const double sigma = g.sigma, dx = g.dx, dy = g.dy;
  Eigen::Matrix3f Rz = Eigen::Matrix3f::Identity();
  Rz << static_cast<float>(c), static_cast<float>(-sn), 0.f, static_cast<float>(sn), static_cast<float>(c), 0.f,
      0.f, 0.f, 1.f;
  for (int j = 0; j < 24; ++j) {
    Eigen::Matrix3f Rj;
    for (int r = 0; r < 3; ++r)
      for (int q = 0; q < 3; ++q) Rj(r, q) = s.rotmat[static_cast<size_t>(9 * j + 3 * r + q)];
    if (j == 0) Rj = (Rz * Rj).eval();
    for (int r = 0; r < 3; ++r)
      for (int q = 0; q < 3; ++q) out.rot[k * 216 + 9 * j + 3 * r + q] = Rj(r, q);
  }
  for (int q = 0; q < out.nb; ++q) out.bet[k * out.nb + q] = s.betas[static_cast<size_t>(q)];
  for (int j = 0; j < 17; ++j) {
    const Eigen::Vector3f X(s.joints3d[3 * j], s.joints3d[3 * j + 1], s.joints3d[3 * j + 2]);
    const Eigen::Vector3f Xr = Rz * X;
    for (int q = 0; q < 3; ++q) out.j3[k * 51 + 3 * j + q] = Xr(q);
    const double ux = s.joints2d[3 * j] - dx, uy = s.joints2d[3 * j + 1] - dy;
    out.j2[k * 51 + 3 * j + 0] = static_cast<float>((c * ux - sn * uy) / sigma);
    out.j2[k * 51 + 3 * j + 1] = static_cast<float>((sn * ux + c * uy) / sigma);
    out.j2[k * 51 + 3 * j + 2] = s.joints2d[3 * j + 2];
  }
  const double s0 = s.camera[0];
  const double tx = s.camera[1] - dx / s0, ty = s.camera[2] - dy / s0;
  out.cam[k * 3 + 0] = static_cast<float>(s0 / sigma);
  const double jx = s.root[0], jy = s.root[1];
  const double shift_x = jx - (c * jx - sn * jy), shift_y = jy - (sn * jx + c * jy);
  out.cam[k * 3 + 1] = static_cast<float>(c * tx - sn * ty - shift_x);
  out.cam[k * 3 + 2] = static_cast<float>(sn * tx + c * ty - shift_y);
}

HmrBatch EmptyBatch(int64_t B, int S, int nb, bool channels_last) {
  HmrBatch b;
  b.images = channels_last ? torch::empty({B, S, S, 3}, torch::kUInt8).permute({0, 3, 1, 2})
                           : torch::empty({B, 3, S, S}, torch::kUInt8);
  b.rotmat = torch::empty({B, 24, 3, 3}, torch::kFloat32);
  b.betas = torch::empty({B, nb}, torch::kFloat32);
  b.joints3d = torch::empty({B, 17, 3}, torch::kFloat32);
  b.joints2d = torch::empty({B, 17, 3}, torch::kFloat32);
  b.camera = torch::empty({B, 3}, torch::kFloat32);
  return b;
}

}  // namespace

HmrBatch MakeBatch(const HmrSampleSet& set, const std::vector<int64_t>& idx, int input_size,
                   const HmrAugmentOptions* augment, uint64_t seed, int epoch, torch::MemoryFormat layout) {
  const int64_t B = static_cast<int64_t>(idx.size());
  const int S = input_size;
  const bool channels_last = layout == torch::MemoryFormat::ChannelsLast;
  HmrBatch b = EmptyBatch(B, S, set.num_betas, channels_last);
  uint8_t* img = b.images.data_ptr<uint8_t>();
  const LabelData labels{b.rotmat.data_ptr<float>(), b.betas.data_ptr<float>(), b.joints3d.data_ptr<float>(),
                         b.joints2d.data_ptr<float>(), b.camera.data_ptr<float>(), set.num_betas};
  const bool aug = augment != nullptr && augment->enabled;
  const base::Rng epoch_rng = base::Rng(seed).Fork(static_cast<uint64_t>(epoch));
  base::ParallelFor(B, [&](int64_t k) {
    const HmrSample& s = set.samples[static_cast<size_t>(idx[static_cast<size_t>(k)])];
    base::Rng rng = epoch_rng.Fork(static_cast<uint64_t>(idx[static_cast<size_t>(k)]));
    const Similarity g = aug ? DrawSimilarity(*augment, rng) : Similarity{};
    cv::Mat dst = WarpCrop(set, s, g, S);
    if (aug) JitterPixels(*augment, S, rng, dst);
    PackRgb(dst, S, img + k * 3 * S * S, channels_last);
    WriteLabels(s, g, k, labels);
  });
  return b;
}

}  // namespace posewatch::learn::internal
