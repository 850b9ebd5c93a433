#include "posewatch/synth/generate.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <iomanip>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/base/version.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/io/npy.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"
#include "posewatch/synth/statistics.h"
#include "synth/fast_png.h"

namespace posewatch::synth {
namespace fs = std::filesystem;
namespace {

constexpr const char* kOutputs[] = {"dataset.npz", "predictions.npz", "meta.json"};

std::string SampleName(int seq, int frame) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "s%05d_f%03d.png", seq, frame);
  return buf;
}

// Temporary file + rename (atomic against interruption) but without fsync: thousands of small images per
// split would otherwise be bound by the disk's flush latency, not by generation.
base::Status WriteBytes(const std::string& path, const char* data, size_t size) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  {
    std::ofstream out(file.temp_path(), std::ios::binary | std::ios::trunc);
    out.write(data, static_cast<std::streamsize>(size));
    out.close();
    if (!out) return base::InternalError(path + ": cannot write file");
  }
  return file.Commit();
}

// Scene images: the fast deterministic encoder (fast_png.h).
base::Status WriteImagePng(const std::string& path, const cv::Mat& bgr) {
  POSEWATCH_ASSIGN_OR_RETURN(std::string bytes, internal::EncodePngFast(bgr));
  return WriteBytes(path, bytes.data(), bytes.size());
}

// Masks and sheets through OpenCV: `bilevel` writes a 1-bit PNG (0/255 masks read back exactly as 0/255).
base::Status WriteOpenCvPng(const std::string& path, const cv::Mat& image, bool bilevel) {
  std::vector<uchar> bytes;
  try {
    std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, bilevel ? 1 : 9};
    if (bilevel) params.insert(params.end(), {cv::IMWRITE_PNG_BILEVEL, 1});
    if (!cv::imencode(".png", image, bytes, params)) return base::InternalError(path + ": PNG encoding failed");
  } catch (const cv::Exception& e) {
    return base::InternalError(path + ": PNG encoding failed: " + e.what());
  }
  return WriteBytes(path, reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

bool DirectoryHasEntries(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return false;
  return fs::directory_iterator(dir, ec) != fs::directory_iterator();
}

nlohmann::json SceneJson(const SceneOptions& s) {
  return {{"domain", std::string(ToString(s.domain))},
          {"image_width", s.image_width},
          {"image_height", s.image_height},
          {"person_height_px", {s.min_person_height_px, s.max_person_height_px}},
          {"focal_fraction", {s.min_focal_fraction, s.max_focal_fraction}},
          {"pitch_deg", {s.min_pitch_deg, s.max_pitch_deg}},
          {"camera_height_m", {s.min_camera_height_m, s.max_camera_height_m}},
          {"occluder_probability", s.occluder_probability},
          {"max_occluder_height_fraction", s.max_occluder_height_fraction},
          {"other_person_probability", s.other_person_probability},
          {"truncation_probability", s.truncation_probability},
          {"blur_px", {s.min_blur_px, s.max_blur_px}},
          {"haze", {s.min_haze, s.max_haze}},
          {"noise_sigma", {s.min_noise_sigma, s.max_noise_sigma}},
          {"ambient", {s.min_ambient, s.max_ambient}},
          {"diffuse", {s.min_diffuse, s.max_diffuse}},
          {"betas_stddev", s.betas_stddev},
          {"atypical_pose_probability", s.atypical_pose_probability}};
}

nlohmann::json EstimatorJson(const SimGraphCmrOptions& o) {
  return {{"reference_height_px", o.reference_height_px},
          {"weight_small", o.weight_small},
          {"weight_occlusion", o.weight_occlusion},
          {"weight_truncation", o.weight_truncation},
          {"reference_contrast", o.reference_contrast},
          {"weight_contrast", o.weight_contrast},
          {"weight_clutter", o.weight_clutter},
          {"weight_blur", o.weight_blur},
          {"weight_atypicality", o.weight_atypicality},
          {"error_growth", o.error_growth},
          {"sequence_sigma", o.sequence_sigma},
          {"joint_rotation_sigma_rad", o.joint_rotation_sigma_rad},
          {"global_rotation_sigma_rad", o.global_rotation_sigma_rad},
          {"betas_sigma", o.betas_sigma},
          {"camera_scale_sigma", o.camera_scale_sigma},
          {"camera_translation_sigma_m", o.camera_translation_sigma_m},
          {"vertex_noise_m", o.vertex_noise_m},
          {"temporal_correlation", o.temporal_correlation},
          {"correlated_fraction", o.correlated_fraction},
          {"failure_base_rate", o.failure_base_rate},
          {"failure_growth", o.failure_growth},
          {"max_hazard", o.max_hazard},
          {"mean_burst_frames", o.mean_burst_frames},
          {"mode_persistence", o.mode_persistence},
          {"flip_yaw_weight", o.flip_yaw_weight},
          {"flip_yaw_weight_small", o.flip_yaw_weight_small},
          {"flip_yaw_weight_contrast", o.flip_yaw_weight_contrast},
          {"limb_swap_weight", o.limb_swap_weight},
          {"limb_swap_weight_atypicality", o.limb_swap_weight_atypicality},
          {"limb_swap_weight_small", o.limb_swap_weight_small},
          {"depth_flip_weight", o.depth_flip_weight},
          {"depth_flip_weight_atypicality", o.depth_flip_weight_atypicality},
          {"mean_pose_weight", o.mean_pose_weight},
          {"mean_pose_weight_occlusion", o.mean_pose_weight_occlusion},
          {"mean_pose_weight_truncation", o.mean_pose_weight_truncation},
          {"mean_pose_weight_blur", o.mean_pose_weight_blur},
          {"misalign_weight", o.misalign_weight},
          {"misalign_weight_truncation", o.misalign_weight_truncation},
          {"misalign_weight_clutter", o.misalign_weight_clutter},
          {"misalign_weight_occlusion", o.misalign_weight_occlusion},
          {"wrong_shape_weight", o.wrong_shape_weight},
          {"wrong_shape_weight_occlusion", o.wrong_shape_weight_occlusion},
          {"wrong_shape_weight_small", o.wrong_shape_weight_small},
          {"max_burst_frames", o.max_burst_frames},
          {"flip_yaw_sigma_rad", o.flip_yaw_sigma_rad},
          {"flip_yaw_jitter_rad", o.flip_yaw_jitter_rad},
          {"limb_swap_legs_probability", o.limb_swap_legs_probability},
          {"limb_swap_arms_probability", o.limb_swap_arms_probability},
          {"mean_pose_min_blend", o.mean_pose_min_blend},
          {"mean_pose_max_blend", o.mean_pose_max_blend},
          {"misalign_scale_probability", o.misalign_scale_probability},
          {"misalign_min_log_scale", o.misalign_min_log_scale},
          {"misalign_max_log_scale", o.misalign_max_log_scale},
          {"misalign_shift_probability", o.misalign_shift_probability},
          {"misalign_min_shift_m", o.misalign_min_shift_m},
          {"misalign_max_shift_m", o.misalign_max_shift_m},
          {"wrong_shape_min_beta_offset", o.wrong_shape_min_beta_offset},
          {"wrong_shape_max_beta_offset", o.wrong_shape_max_beta_offset},
          {"camera_fit_stride", o.camera_fit_stride},
          {"forced_failure", o.forced_failure.has_value() ? nlohmann::json(std::string(ToString(*o.forced_failure)))
                                                         : nlohmann::json(nullptr)}};
}

// Everything one sample contributes to the two npz files.
struct SampleRecord {
  std::array<float, 72> pose{};
  std::vector<float> betas;
  Eigen::Matrix<float, 24, 4, Eigen::RowMajor> S;
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> part;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double scale = 0.0;
  std::array<double, 7> factors{};
  double difficulty = 0.0;
  FailureMode failure = FailureMode::kNone;
  // predictions
  geometry::Points3f pred_vertices;
  std::array<float, 3> camera{};
  body::RotationSet pred_rotations{};
  std::array<float, 72> pred_pose{};
  std::vector<float> pred_betas;
  std::vector<float> pred_features;  // Estimate::features of a learned estimator (empty: none)
  // learned estimator only
  bool pred_valid = true;            // false: the network gave no output (a NaN row)
  geometry::Points3f pred_j17;       // H36M-17 joints of the predicted mesh
  double pred_iou = 0.0;             // mask IoU at original resolution
  std::string failure_class;         // post-hoc class
};

// Mask IoU of a prediction at original resolution (as synth --stats and the losses compute it): the
// weak-perspective silhouette in the 224 crop, uncropped, against the GT mask. An unusable camera renders nothing.
double PredictionMaskIoU(const geometry::Points3f& vertices, const geometry::Faces& faces,
                         const geometry::WeakPerspectiveCamera& camera, const geometry::CropWindow& box,
                         const cv::Mat& gt_mask) {
  cv::Mat full = cv::Mat::zeros(gt_mask.rows, gt_mask.cols, CV_8UC1);
  if (camera.IsUsable() && box.IsValid()) {
    auto sil = render::RenderSilhouetteWeak(vertices, faces, camera);
    if (sil.ok()) {
      cv::Mat uncropped = render::UncropMask(*sil, box, gt_mask.cols, gt_mask.rows);
      if (!uncropped.empty()) full = uncropped;
    }
  }
  const cv::Mat gt = gt_mask.isContinuous() ? gt_mask : gt_mask.clone();
  return metrics::MaskIoU(full.ptr<uint8_t>(), gt.ptr<uint8_t>(), static_cast<int64_t>(gt.total()));
}

}  // namespace

SceneOptions SynthOptions::EffectiveScene() const {
  SceneOptions s = scene.has_value() ? *scene : SceneOptions::ForDomain(domain);
  s.domain = domain;
  if (image_width > 0) s.image_width = image_width;
  if (image_height > 0) {
    if (!scene.has_value()) {  // the domain's person sizes are for its default image height: keep the proportion
      const double f = static_cast<double>(image_height) / s.image_height;
      s.min_person_height_px *= f;
      s.max_person_height_px *= f;
    }
    s.image_height = image_height;
  }
  return s;
}

int SynthOptions::NumSequences() const {
  return samples > 0 ? static_cast<int>((samples + frames - 1) / std::max(1, frames)) : sequences;
}

int64_t SynthOptions::NumSamples() const { return samples > 0 ? samples : static_cast<int64_t>(sequences) * frames; }

base::Status SynthOptions::Validate() const {
  if (samples < 0 || samples > int64_t{1} << 31) {
    return base::InvalidArgumentError("SynthOptions.samples: expected a value in [0, 2^31] (0 = sequences x frames), found " +
                                      std::to_string(samples));
  }
  if (samples == 0 && (sequences < 1 || sequences > 10000000)) {
    return base::InvalidArgumentError("SynthOptions.sequences: expected >= 1, found " + std::to_string(sequences));
  }
  if (frames < 1 || frames > 10000) {
    return base::InvalidArgumentError("SynthOptions.frames: expected a value in [1, 10000], found " +
                                      std::to_string(frames));
  }
  if (image_width < 0 || image_height < 0) {
    return base::InvalidArgumentError("SynthOptions.image_width/image_height: expected >= 0 (0 = domain default), found " +
                                      std::to_string(image_width) + "x" + std::to_string(image_height));
  }
  if (threads < 0) {
    return base::InvalidArgumentError("SynthOptions.threads: expected >= 0, found " + std::to_string(threads));
  }
  if (body_model.empty()) {
    return base::InvalidArgumentError("SynthOptions.body_model: expected \"builtin\" or a path, found an empty string");
  }
  if (scene.has_value() && scene->domain != domain) {
    return base::InvalidArgumentError(std::string("SynthOptions.scene.domain (") + std::string(ToString(scene->domain)) +
                                      ") differs from SynthOptions.domain (" + std::string(ToString(domain)) + ")");
  }
  POSEWATCH_RETURN_IF_ERROR(EffectiveScene().Validate());
  POSEWATCH_RETURN_IF_ERROR(backgrounds.Validate());
  POSEWATCH_RETURN_IF_ERROR(failure_classes.Validate());
  return estimator.Validate();
}

std::string SynthSummary::BriefReport() const {
  std::ostringstream os;
  os << "synth " << ToString(domain) << ": " << samples << " samples (" << sequences << " sequences x " << frames
     << " frames) in " << out_dir << "\n";
  os << std::fixed << std::setprecision(1) << "  " << seconds_total << " s, " << samples_per_second
     << " samples/s; backgrounds: " << backgrounds << "\n";
  return os.str();
}

std::string SynthSummary::FullReport() const {
  std::ostringstream os;
  os << BriefReport() << "  predictions by " << estimator;
  if (invalid_estimates > 0) os << " (" << invalid_estimates << " outputs it could not produce: NaN rows)";
  os << "\n  " << (posthoc_failures ? "failure classes (post-hoc, against the truth):" : "failure modes:");
  for (const auto& [name, n] : failure_counts) {
    os << " " << name << " " << n << std::fixed << std::setprecision(1) << " (" << (100.0 * n / std::max<int64_t>(1, samples))
       << "%)";
  }
  os << "\n  motions (sequences):";
  for (const auto& [name, n] : motion_counts) os << " " << name << " " << n;
  os << "\n";
  return os.str();
}

namespace {

// What meta.json records as the body model: "builtin" or the file's absolute path.
std::string BodyModelMeta(const std::string& name) {
  if (body::BodyModel::IsBuiltinName(name)) return "builtin";
  std::error_code ec;
  const std::string absolute = fs::absolute(name, ec).lexically_normal().string();
  return ec ? name : absolute;
}

// Whether out_dir has entries; an error when it is a file, or not empty and options.force is off.
base::StatusOr<bool> CheckOutputDirectory(const SynthOptions& options, const std::string& out_dir) {
  if (out_dir.empty()) return base::InvalidArgumentError("GenerateSplit: empty output directory");
  if (base::PathExists(out_dir) && !fs::is_directory(out_dir)) {
    return base::InvalidArgumentError(out_dir + ": exists and is not a directory");
  }
  const bool non_empty = DirectoryHasEntries(out_dir);
  if (non_empty && !options.force) {
    return base::AlreadyExistsError(out_dir + ": directory is not empty; refusing to overwrite (use --force)");
  }
  return non_empty;
}

// The image estimator, if any, must predict meshes of the split's body model.
base::Status CheckImageEstimator(const SynthOptions& options, const body::BodyModel& model) {
  const estimator::ImageEstimator* e = options.image_estimator;
  if (e == nullptr || e->body_model().num_vertices() == model.num_vertices()) return base::Status::Ok();
  return base::InvalidArgumentError("SynthOptions.image_estimator: " + e->name() + "'s body model '" +
                                    e->body_model().name() + "' has " +
                                    std::to_string(e->body_model().num_vertices()) + " vertices, the split's body model '" +
                                    options.body_model + "' has " + std::to_string(model.num_vertices()) +
                                    " (give the estimator's with --body-model)");
}

// Empties posewatch's own outputs from a non-empty out_dir (--force; foreign files stay) and makes the image and
// mask folders.
base::Status PrepareOutputDirectory(const std::string& out_dir, bool non_empty) {
  if (non_empty) {
    std::error_code ec;
    for (const char* f : kOutputs) fs::remove(fs::path(out_dir) / f, ec);
    fs::remove_all(fs::path(out_dir) / "images", ec);
    fs::remove_all(fs::path(out_dir) / "masks", ec);
  }
  POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(out_dir + "/images"));
  return base::CreateDirectories(out_dir + "/masks");
}

// Work order: street sequences sorted by their first video frame (decoding then reads forwards); the results do
// not depend on the order.
std::vector<int64_t> SequenceOrder(const BackgroundLibrary& backgrounds, const SceneOptions& scene_options, int K,
                                   int F, const base::Rng& root) {
  std::vector<int64_t> order(static_cast<size_t>(K));
  for (int i = 0; i < K; ++i) order[static_cast<size_t>(i)] = i;
  if (scene_options.domain != Domain::kStreet) return order;
  std::vector<int> start(static_cast<size_t>(K));
  for (int i = 0; i < K; ++i) {
    start[static_cast<size_t>(i)] =
        SequenceScene::StreetStartFrame(backgrounds, scene_options, F, root.Fork(static_cast<uint64_t>(i)).Fork(0));
  }
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    return start[static_cast<size_t>(a)] < start[static_cast<size_t>(b)];
  });
  return order;
}

// The ground truth and hidden factors of a rendered frame into its record.
void RecordTruth(const RenderedFrame& frame, SampleRecord* r) {
  const FrameTruth& t = frame.truth;
  r->pose = t.pose;
  r->betas = t.betas;
  r->S = t.S;
  r->part = t.part;
  r->center = t.crop.center_px;
  r->scale = t.crop.scale;
  r->factors = FactorValues(frame.factors);
}

// A sim-graphcmr prediction into its record.
void RecordSimPrediction(EstimatorOutput&& pred, SampleRecord* r) {
  r->difficulty = pred.difficulty;
  r->failure = pred.failure;
  r->pred_vertices = std::move(pred.vertices);
  r->camera = {static_cast<float>(pred.camera.s), static_cast<float>(pred.camera.tx),
               static_cast<float>(pred.camera.ty)};
  r->pred_rotations = pred.rotmat;
  r->pred_pose = pred.pose;
  r->pred_betas = pred.betas;
}

// Renders the sequences of a split and fills their samples' records: sequences in parallel, the frames of a
// sequence in order (the estimator's temporal state). Sequence k draws from root.Fork(k) only, so the records
// do not depend on the thread count. The first error, or a cancellation, stops every worker.
class SplitRenderer {
 public:
  SplitRenderer(const SynthOptions& options, const SceneOptions& scene_options, const body::BodyModel& model,
                const BackgroundLibrary& backgrounds, const SimGraphCmr& estimator, const std::string& out_dir,
                const base::Rng& root, std::vector<SampleRecord>* records, std::vector<MotionType>* motions)
      : options_(options), scene_options_(scene_options), model_(model), backgrounds_(backgrounds),
        estimator_(estimator), out_dir_(out_dir), root_(root), records_(*records), motions_(*motions),
        stage_(std::string("synth ") + std::string(ToString(options.domain))) {}

  // Renders every sequence in `order`; the first error (kCancelled when cancelled).
  base::Status Run(const std::vector<int64_t>& order) {
    base::ParallelFor(
        static_cast<int64_t>(order.size()),
        [&](int64_t work_index) {
          if (!stop_) RunSequence(order[static_cast<size_t>(work_index)]);
        },
        options_.threads);
    return first_error_;
  }

 private:
  void Fail(const base::Status& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (first_error_.ok()) first_error_ = s;
    stop_ = true;
  }

  // Counts a finished sample and reports progress; false = stop.
  bool SampleDone() {
    const int64_t d = ++done_;
    if (options_.progress || base::CancellationRequested()) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (base::CancellationRequested() ||
          !base::ReportProgress(options_.progress, {stage_, d, static_cast<int64_t>(records_.size()), ""})) {
        stop_ = true;
        if (first_error_.ok()) {
          first_error_ = base::CancelledError(stage_ + ": cancelled after " + std::to_string(d) + " samples");
        }
        return false;
      }
    }
    return true;
  }

  // One sequence: scene, frames (images and masks written as they are rendered), predictions.
  void RunSequence(int64_t seq) {
    const int F = options_.frames;
    const int64_t N = static_cast<int64_t>(records_.size());
    const estimator::ImageEstimator* learned = options_.image_estimator;
    const base::Rng seq_rng = root_.Fork(static_cast<uint64_t>(seq));
    auto scene = SequenceScene::Create(model_, backgrounds_, scene_options_, F, seq_rng.Fork(0));
    if (!scene.ok()) return Fail(scene.status());
    motions_[static_cast<size_t>(seq)] = scene->info().motion;
    base::Rng est_rng = seq_rng.Fork(1);
    std::unique_ptr<EstimatorState> state = estimator_.NewSequence(est_rng);
    const int frames_here = static_cast<int>(std::min<int64_t>(F, N - seq * F));
    std::vector<estimator::EstimateRequest> requests;
    std::vector<cv::Mat> gt_masks;
    for (int f = 0; f < frames_here && !stop_; ++f) {
      auto frame = scene->Render(f);
      if (!frame.ok()) return Fail(frame.status());
      std::optional<EstimatorOutput> pred;
      if (learned == nullptr) {
        base::Rng frame_rng = seq_rng.Fork(1000 + static_cast<uint64_t>(f));
        auto p = estimator_.Predict(frame->truth, frame->factors, state.get(), frame_rng);
        if (!p.ok()) return Fail(p.status());
        pred = std::move(*p);
      }
      const std::string name = SampleName(static_cast<int>(seq), f);
      base::Status s = WriteImagePng(out_dir_ + "/images/" + name, frame->image);
      if (s.ok()) s = WriteOpenCvPng(out_dir_ + "/masks/" + name, frame->mask, /*bilevel=*/true);
      if (!s.ok()) return Fail(s);

      SampleRecord& r = records_[static_cast<size_t>(seq * F + f)];
      RecordTruth(*frame, &r);
      if (learned != nullptr) {
        // Only the image and the box go to the network.
        r.difficulty = estimator_.Difficulty(frame->factors);
        requests.push_back({frame->image, frame->truth.crop});
        gt_masks.push_back(frame->mask);
        continue;
      }
      RecordSimPrediction(std::move(*pred), &r);
      if (!SampleDone()) return;
    }
    if (learned == nullptr || stop_) return;
    EstimateSequence(seq, requests, gt_masks);
  }

  // A learned estimator: the sequence's frames in one EstimateBatch call, one call at a time (the network uses
  // every core; the other workers keep rendering meanwhile).
  void EstimateSequence(int64_t seq, const std::vector<estimator::EstimateRequest>& requests,
                        const std::vector<cv::Mat>& gt_masks) {
    const estimator::ImageEstimator* learned = options_.image_estimator;
    const int V = model_.num_vertices();
    std::vector<estimator::Estimate> estimates;
    {
      std::lock_guard<std::mutex> lock(estimate_mutex_);
      estimates = learned->EstimateBatch(requests);
    }
    if (estimates.size() != requests.size()) {
      return Fail(base::InternalError(stage_ + ": " + learned->name() + " returned " + std::to_string(estimates.size()) +
                                      " outputs for " + std::to_string(requests.size()) + " requests"));
    }
    for (size_t f = 0; f < estimates.size(); ++f) {
      SampleRecord& r = records_[static_cast<size_t>(seq * options_.frames) + f];
      estimator::Estimate& e = estimates[f];
      if (e.valid && e.vertices.rows() != V) {
        return Fail(base::InvalidArgumentError(stage_ + ": " + learned->name() + " returned " +
                                               std::to_string(e.vertices.rows()) + " vertices, the body model has " +
                                               std::to_string(V)));
      }
      r.pred_valid = e.valid;
      if (e.valid) {
        r.pred_vertices = std::move(e.vertices);
        r.camera = {static_cast<float>(e.camera.s), static_cast<float>(e.camera.tx), static_cast<float>(e.camera.ty)};
        r.pred_rotations = e.rotmat;
        r.pred_pose = e.pose;
        r.pred_betas = std::move(e.betas);
        r.pred_features = std::move(e.features);
        auto j17 = model_.Regress("h36m", r.pred_vertices);
        if (!j17.ok()) return Fail(j17.status());
        r.pred_j17 = std::move(*j17);
        r.pred_iou = PredictionMaskIoU(r.pred_vertices, model_.faces(), e.camera, requests[f].box, gt_masks[f]);
      }
      if (!SampleDone()) return;
    }
  }

  const SynthOptions& options_;
  const SceneOptions& scene_options_;
  const body::BodyModel& model_;
  const BackgroundLibrary& backgrounds_;
  const SimGraphCmr& estimator_;
  const std::string& out_dir_;
  const base::Rng& root_;
  std::vector<SampleRecord>& records_;
  std::vector<MotionType>& motions_;
  const std::string stage_;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> done_{0};
  std::mutex mutex_;  // guards first_error_ and the progress callback
  base::Status first_error_;
  std::mutex estimate_mutex_;
};

// A learned estimator's failures, classified after the fact against the truth; the collapse reference is the
// split's mean ground-truth pose.
void ClassifyPostHoc(const FailureClassOptions& options, std::vector<SampleRecord>* records) {
  const size_t N = records->size();
  std::vector<body::RotationSet> truths(N);
  for (size_t i = 0; i < N; ++i) truths[i] = body::PoseToRotations((*records)[i].pose.data());
  const body::RotationSet reference = MeanPose(truths);
  for (size_t i = 0; i < N; ++i) {
    SampleRecord& r = (*records)[i];
    if (!r.pred_valid) {
      r.failure_class = std::string(ToString(FailureClass::kNone));
      continue;
    }
    FailureInput in;
    in.pred_rotmat = r.pred_rotations;
    in.truth_rotmat = truths[i];
    in.pred_joints_h36m = r.pred_j17;
    in.truth_s24 = r.S;
    in.mask_iou = r.pred_iou;
    in.reference = reference;
    r.failure_class = std::string(ToString(ClassifyPrediction(in, options).failure_class));
  }
}

// The records as the arrays of dataset.npz and predictions.npz (N samples, B betas, V vertices, PB predicted
// betas; an invalid estimate is a NaN row).
struct SplitArrays {
  int64_t N = 0;
  int B = 0, V = 0, PB = 0, PF = 0;
  std::vector<std::string> imgname, maskname, failure;
  std::vector<double> center, scale, S, part, pose, shape, has_smpl, total;
  std::vector<int64_t> seq_id, frame_id;
  std::vector<std::vector<double>> factors;
  std::vector<float> pred_vertices, pred_camera, pred_rotmat, pred_betas, pred_pose, pred_features;
};

// The steps of AssembleArrays, in the order it runs them.

// The arrays sized for the records, the predictions NaN until filled.
SplitArrays SizedArrays(const std::vector<SampleRecord>& records, int V, bool learned) {
  SplitArrays a;
  const int64_t N = static_cast<int64_t>(records.size());
  const int B = static_cast<int>(records[0].betas.size());
  // pred_betas' width: the estimator's betas count (sim-graphcmr: B). A valid output with fewer is padded with
  // zeros (the body model's convention for missing betas); an invalid output's row is NaN.
  int PB = learned ? 0 : B;
  for (const SampleRecord& r : records) {
    if (r.pred_valid) PB = std::max(PB, static_cast<int>(r.pred_betas.size()));
  }
  if (PB == 0) PB = B;  // no valid output at all
  // pred_features' width: every valid output of one estimator has the same (estimator/image_estimator.h).
  int PF = 0;
  for (const SampleRecord& r : records) {
    if (r.pred_valid) PF = std::max(PF, static_cast<int>(r.pred_features.size()));
  }
  a.PF = PF;
  a.N = N;
  a.B = B;
  a.V = V;
  a.PB = PB;
  constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
  const size_t n = static_cast<size_t>(N);
  a.imgname.resize(n);
  a.maskname.resize(n);
  a.failure.resize(n);
  a.center.resize(2 * n);
  a.scale.resize(n);
  a.S.resize(n * 96);
  a.part.resize(n * 72);
  a.pose.resize(n * 72);
  a.shape.resize(n * static_cast<size_t>(B));
  a.has_smpl.assign(n, 1.0);
  a.total.resize(n);
  a.seq_id.resize(n);
  a.frame_id.resize(n);
  a.factors.assign(kHiddenFactorNames.size(), std::vector<double>(n));
  a.pred_vertices.assign(n * static_cast<size_t>(V) * 3, kNaNf);
  a.pred_camera.assign(n * 3, kNaNf);
  a.pred_rotmat.assign(n * 216, kNaNf);
  a.pred_betas.assign(n * static_cast<size_t>(PB), kNaNf);
  a.pred_pose.assign(n * 72, kNaNf);
  a.pred_features.assign(n * static_cast<size_t>(PF), kNaNf);
  return a;
}

// Sample i's names, ids, ground truth, hidden factors and failure label (F frames per sequence).
void CopyTruth(const SampleRecord& r, int64_t i, int F, bool learned, SplitArrays* a) {
  const size_t u = static_cast<size_t>(i);
  const int B = a->B;
  const int seq = static_cast<int>(i / F), fr = static_cast<int>(i % F);
  const std::string name = SampleName(seq, fr);
  a->imgname[u] = "images/" + name;
  a->maskname[u] = "masks/" + name;
  a->failure[u] = learned ? r.failure_class : std::string(ToString(r.failure));
  a->seq_id[u] = seq;
  a->frame_id[u] = fr;
  a->center[2 * u] = r.center.x();
  a->center[2 * u + 1] = r.center.y();
  a->scale[u] = r.scale;
  for (int k = 0; k < 96; ++k) a->S[u * 96 + static_cast<size_t>(k)] = r.S.data()[k];
  for (int k = 0; k < 72; ++k) a->part[u * 72 + static_cast<size_t>(k)] = r.part.data()[k];
  for (int k = 0; k < 72; ++k) a->pose[u * 72 + static_cast<size_t>(k)] = r.pose[static_cast<size_t>(k)];
  for (int k = 0; k < B; ++k) a->shape[u * static_cast<size_t>(B) + static_cast<size_t>(k)] = r.betas[static_cast<size_t>(k)];
  for (size_t k = 0; k < kHiddenFactorNames.size(); ++k) a->factors[k][u] = r.factors[k];
  a->total[u] = r.difficulty;
}

// Sample i's valid estimate: vertices, camera, rotations, pose, betas (zero-padded) and features.
void CopyPrediction(const SampleRecord& r, int64_t i, SplitArrays* a) {
  const size_t u = static_cast<size_t>(i);
  const int V = a->V, PB = a->PB, PF = a->PF;
  std::copy_n(r.pred_vertices.data(), static_cast<size_t>(V) * 3, a->pred_vertices.data() + u * static_cast<size_t>(V) * 3);
  std::copy_n(r.camera.data(), 3, a->pred_camera.data() + u * 3);
  for (int j = 0; j < 24; ++j) {
    for (int x = 0; x < 3; ++x) {
      for (int y = 0; y < 3; ++y) {
        a->pred_rotmat[u * 216 + static_cast<size_t>((j * 3 + x) * 3 + y)] = r.pred_rotations[static_cast<size_t>(j)](x, y);
      }
    }
  }
  std::copy_n(r.pred_pose.data(), 72, a->pred_pose.data() + u * 72);
  for (int k = 0; k < PB; ++k) {
    a->pred_betas[u * static_cast<size_t>(PB) + static_cast<size_t>(k)] =
        k < static_cast<int>(r.pred_betas.size()) ? r.pred_betas[static_cast<size_t>(k)] : 0.f;
  }
  if (static_cast<int>(r.pred_features.size()) == PF) {
    std::copy_n(r.pred_features.data(), static_cast<size_t>(PF), a->pred_features.data() + u * static_cast<size_t>(PF));
  }
}

// Assembles the arrays and counts failures and invalid estimates into `summary` (whose failure_counts it starts
// with every label at 0).
SplitArrays AssembleArrays(const std::vector<SampleRecord>& records, int F, int V, bool learned,
                           SynthSummary* summary) {
  SplitArrays a = SizedArrays(records, V, learned);
  if (learned) {
    for (int i = 0; i < kNumFailureClasses; ++i) summary->failure_counts[std::string(ToString(static_cast<FailureClass>(i)))] = 0;
  } else {
    for (int i = 0; i < kNumFailureModes; ++i) summary->failure_counts[std::string(ToString(static_cast<FailureMode>(i)))] = 0;
  }
  for (int64_t i = 0; i < a.N; ++i) {
    const SampleRecord& r = records[static_cast<size_t>(i)];
    CopyTruth(r, i, F, learned, &a);
    ++summary->failure_counts[a.failure[static_cast<size_t>(i)]];
    if (!r.pred_valid) {  // a NaN row, never zeros (data/predictions_file.h)
      ++summary->invalid_estimates;
      continue;
    }
    CopyPrediction(r, i, &a);
  }
  return a;
}

// dataset.npz (the GraphCMR/SPIN layout plus sequence ids, hidden factors and failure labels).
io::NpzWriter DatasetNpz(const SplitArrays& a) {
  const int64_t N = a.N;
  io::NpzWriter ds;
  ds.Add("imgname", io::NpyArray::FromStrings(a.imgname));
  ds.Add("center", io::NpyArray::FromFloat64({N, 2}, a.center.data()));
  ds.Add("scale", io::NpyArray::FromFloat64({N}, a.scale.data()));
  ds.Add("S", io::NpyArray::FromFloat64({N, 24, 4}, a.S.data()));
  ds.Add("part", io::NpyArray::FromFloat64({N, 24, 3}, a.part.data()));
  ds.Add("pose", io::NpyArray::FromFloat64({N, 72}, a.pose.data()));
  ds.Add("shape", io::NpyArray::FromFloat64({N, a.B}, a.shape.data()));
  ds.Add("has_smpl", io::NpyArray::FromFloat64({N}, a.has_smpl.data()));
  ds.Add("maskname", io::NpyArray::FromStrings(a.maskname));
  ds.Add("seq_id", io::NpyArray::FromInt64({N}, a.seq_id.data()));
  ds.Add("frame", io::NpyArray::FromInt64({N}, a.frame_id.data()));
  for (size_t k = 0; k < kHiddenFactorNames.size(); ++k) {
    ds.Add(std::string("difficulty_") + kHiddenFactorNames[k], io::NpyArray::FromFloat64({N}, a.factors[k].data()));
  }
  ds.Add("difficulty_total", io::NpyArray::FromFloat64({N}, a.total.data()));
  ds.Add("failure_mode", io::NpyArray::FromStrings(a.failure));
  return ds;
}

// predictions.npz (GraphCMR's output names).
io::NpzWriter PredictionsNpz(const SplitArrays& a) {
  const int64_t N = a.N;
  io::NpzWriter pr;
  pr.Add("pred_vertices", io::NpyArray::FromFloat32({N, a.V, 3}, a.pred_vertices.data()));
  pr.Add("pred_camera", io::NpyArray::FromFloat32({N, 3}, a.pred_camera.data()));
  pr.Add("pred_rotmat", io::NpyArray::FromFloat32({N, 24, 3, 3}, a.pred_rotmat.data()));
  pr.Add("pred_betas", io::NpyArray::FromFloat32({N, a.PB}, a.pred_betas.data()));
  pr.Add("pred_pose", io::NpyArray::FromFloat32({N, 72}, a.pred_pose.data()));
  if (a.PF > 0) pr.Add("pred_features", io::NpyArray::FromFloat32({N, a.PF}, a.pred_features.data()));
  return pr;
}

// meta.json: what was generated, with which options, and the split's counts.
nlohmann::json SplitMeta(const SynthOptions& options, const SceneOptions& scene_options,
                         const BackgroundLibrary& backgrounds, bool real, const std::string& body_model_meta,
                         const body::BodyModel& model, const SynthSummary& summary, int K, int F, int64_t N) {
  const bool learned = options.image_estimator != nullptr;
  nlohmann::json meta = {
      {"generator", "posewatch synth"},
      {"version", POSEWATCH_VERSION},
      {"domain", std::string(ToString(options.domain))},
      {"in_distribution", options.domain == Domain::kStudio},
      {"seed", options.seed},
      {"sequences", K},
      {"frames", F},
      {"samples", N},
      {"fps", 10},
      {"bg_pool", std::string(ToString(options.bg_pool))},
      {"backgrounds", backgrounds.Describe()},
      {"real_backgrounds", real},
      {"body_model", body_model_meta},
      {"body_model_name", model.name()},
      {"num_vertices", model.num_vertices()},
      {"estimator", summary.estimator},
      {"estimator_options", learned ? nlohmann::json(nullptr) : EstimatorJson(options.estimator)},
      {"failure_labels", learned ? "post-hoc" : "simulated"},
      {"scene_options", SceneJson(scene_options)},
      {"failure_counts", summary.failure_counts},
      {"motion_counts", summary.motion_counts},
      {"hidden_factors", std::vector<std::string>(kHiddenFactorNames.begin(), kHiddenFactorNames.end())},
  };
  if (learned) {
    const FailureClassOptions& c = options.failure_classes;
    meta["failure_class_options"] = {{"turned_min_yaw_deg", c.turned_min_yaw_deg},
                                     {"swap_min_gain", c.swap_min_gain},
                                     {"swap_min_mpjpe_mm", c.swap_min_mpjpe_mm},
                                     {"collapse_max_articulation_ratio", c.collapse_max_articulation_ratio},
                                     {"collapse_min_truth_articulation_deg", c.collapse_min_truth_articulation_deg},
                                     {"collapse_min_mpjpe_mm", c.collapse_min_mpjpe_mm},
                                     {"camera_max_iou", c.camera_max_iou},
                                     {"camera_max_mpjpe_mm", c.camera_max_mpjpe_mm},
                                     {"camera_max_rec_mm", c.camera_max_rec_mm}};
    meta["invalid_estimates"] = summary.invalid_estimates;
    // Which network labelled the split, and what its pred_features hold: a learned monitor trained on several
    // splits refuses to mix networks.
    meta["estimator_fingerprint"] = options.image_estimator->fingerprint();
    meta["features_layout"] = options.image_estimator->features_layout();
  }
  return meta;
}

}  // namespace

base::StatusOr<SynthSummary> GenerateSplit(const SynthOptions& options, const std::string& out_dir) {
  const auto t_start = std::chrono::steady_clock::now();
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(const bool non_empty, CheckOutputDirectory(options, out_dir));
  // Body model, backgrounds and estimator first: nothing in out_dir is touched when they fail.
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const body::BodyModel> model,
                             body::BodyModel::LoadShared(options.body_model));
  const std::string body_model_meta = BodyModelMeta(options.body_model);
  if (!model->HasRegressor("h36m")) {
    return base::FailedPreconditionError(options.body_model +
                                         ": body model has no J_regressor_h36m; add it to the .npz (GraphCMR's "
                                         "J_regressor_h36m.npy) to generate ground-truth joints");
  }
  POSEWATCH_ASSIGN_OR_RETURN(BackgroundLibrary backgrounds, BackgroundLibrary::Create(options.backgrounds, options.bg_pool));
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<SimGraphCmr> estimator, SimGraphCmr::Create(*model, options.estimator));
  POSEWATCH_RETURN_IF_ERROR(CheckImageEstimator(options, *model));
  POSEWATCH_RETURN_IF_ERROR(PrepareOutputDirectory(out_dir, non_empty));
  const SceneOptions scene_options = options.EffectiveScene();
  const bool real = scene_options.domain == Domain::kStudio ? backgrounds.studio_source() == BackgroundSource::kReal
                                                             : backgrounds.street_source() == BackgroundSource::kReal;
  POSEWATCH_LOG(kInfo) << "synth " << ToString(options.domain) << ": " << options.NumSamples() << " samples ("
                       << options.NumSequences() << " sequences of " << options.frames << " frames), seed " << options.seed << ", backgrounds: " << backgrounds.Describe();

  const int K = options.NumSequences(), F = options.frames;
  const int64_t N = options.NumSamples();
  std::vector<SampleRecord> records(static_cast<size_t>(N));
  std::vector<MotionType> motions(static_cast<size_t>(K));
  // Domain-salted root: the same seed gives unrelated studio and street splits.
  const base::Rng root(base::Mix64(options.seed) ^ (options.domain == Domain::kStudio ? 0x51ULL : 0x57ULL));
  SplitRenderer renderer(options, scene_options, *model, backgrounds, *estimator, out_dir, root, &records, &motions);
  const base::Status rendered = renderer.Run(SequenceOrder(backgrounds, scene_options, K, F, root));
  if (!rendered.ok()) {
    std::error_code ec;
    fs::remove_all(fs::path(out_dir) / "images", ec);
    fs::remove_all(fs::path(out_dir) / "masks", ec);
    return rendered;
  }
  const estimator::ImageEstimator* learned = options.image_estimator;
  if (learned != nullptr) ClassifyPostHoc(options.failure_classes, &records);

  // Assemble the arrays and write them.
  const auto t_write = std::chrono::steady_clock::now();
  SynthSummary summary;
  summary.estimator = learned != nullptr ? learned->name() : estimator->name();
  summary.posthoc_failures = learned != nullptr;
  const SplitArrays arrays = AssembleArrays(records, F, model->num_vertices(), learned != nullptr, &summary);
  records.clear();
  records.shrink_to_fit();
  for (int i = 0; i < K; ++i) ++summary.motion_counts[std::string(ToString(motions[static_cast<size_t>(i)]))];
  const nlohmann::json meta =
      SplitMeta(options, scene_options, backgrounds, real, body_model_meta, *model, summary, K, F, N);
  // predictions first, dataset.npz last: a directory with dataset.npz is complete.
  POSEWATCH_RETURN_IF_ERROR(PredictionsNpz(arrays).Write(out_dir + "/predictions.npz", /*compressed=*/false));
  POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(out_dir + "/meta.json", meta.dump(2) + "\n"));
  POSEWATCH_RETURN_IF_ERROR(DatasetNpz(arrays).Write(out_dir + "/dataset.npz", /*compressed=*/false));

  const auto t_end = std::chrono::steady_clock::now();
  summary.domain = options.domain;
  summary.samples = N;
  summary.sequences = K;
  summary.frames = F;
  summary.out_dir = out_dir;
  summary.backgrounds = backgrounds.Describe();
  summary.real_backgrounds = real;
  summary.seconds_total = std::chrono::duration<double>(t_end - t_start).count();
  summary.seconds_writing = std::chrono::duration<double>(t_end - t_write).count();
  summary.samples_per_second = N / std::max(1e-9, summary.seconds_total);
  return summary;
}

// ---------------------------------------------------------------------------------------------------------
// Contact sheets.

base::Status ContactSheetOptions::Validate() const {
  if (max_samples < 1) return base::InvalidArgumentError("ContactSheetOptions.max_samples: expected >= 1, found " + std::to_string(max_samples));
  if (samples_per_row < 1) {
    return base::InvalidArgumentError("ContactSheetOptions.samples_per_row: expected >= 1, found " + std::to_string(samples_per_row));
  }
  if (panel_height < 16 || panel_height > 1024) {
    return base::InvalidArgumentError("ContactSheetOptions.panel_height: expected a value in [16, 1024], found " +
                                      std::to_string(panel_height));
  }
  return base::Status::Ok();
}

namespace {

// What a contact sheet reads from a split: dataset.npz, predictions.npz and meta.json's names.
struct SheetInputs {
  int64_t n = 0;
  std::vector<std::string> imgname, maskname, failure;
  io::Array<double> center, scale;
  io::Array<float> S, cams, verts;
  std::string model_name, domain, estimator_name;
};

base::StatusOr<SheetInputs> ReadSheetInputs(const std::string& dir, const std::string& body_model) {
  SheetInputs in;
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader ds, io::NpzReader::Open(dir + "/dataset.npz"));
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader pr, io::NpzReader::Open(dir + "/predictions.npz"));
  POSEWATCH_ASSIGN_OR_RETURN(in.imgname, ds.GetStrings("imgname", {-1}));
  const int64_t n = static_cast<int64_t>(in.imgname.size());
  in.n = n;
  if (n == 0) return base::InvalidArgumentError(dir + "/dataset.npz: no samples");
  POSEWATCH_ASSIGN_OR_RETURN(in.maskname, ds.GetStrings("maskname", {n}));
  POSEWATCH_ASSIGN_OR_RETURN(in.center, ds.GetFloat64("center", {n, 2}));
  POSEWATCH_ASSIGN_OR_RETURN(in.scale, ds.GetFloat64("scale", {n}));
  POSEWATCH_ASSIGN_OR_RETURN(in.S, ds.GetFloat32("S", {n, 24, 4}));
  in.failure.assign(static_cast<size_t>(n), "");
  if (ds.Has("failure_mode")) { POSEWATCH_ASSIGN_OR_RETURN(in.failure, ds.GetStrings("failure_mode", {n})); }
  POSEWATCH_ASSIGN_OR_RETURN(in.cams, pr.GetFloat32("pred_camera", {n, 3}));
  POSEWATCH_ASSIGN_OR_RETURN(in.verts, pr.GetFloat32("pred_vertices", {n, -1, 3}));

  in.model_name = body_model;
  if (base::PathExists(dir + "/meta.json")) {
    POSEWATCH_ASSIGN_OR_RETURN(const nlohmann::json meta, base::ReadJsonFile(dir + "/meta.json"));
    try {
      if (in.model_name.empty() && meta.contains("body_model")) in.model_name = meta["body_model"].get<std::string>();
      if (meta.contains("domain")) in.domain = meta["domain"].get<std::string>();
      if (meta.contains("estimator") && meta["estimator"].is_string()) in.estimator_name = meta["estimator"].get<std::string>();
    } catch (const std::exception& e) {
      return base::DataLossError(dir + "/meta.json: not valid JSON: " + e.what());
    }
  }
  if (in.model_name.empty()) in.model_name = "builtin";
  return in;
}

// One sample's tile: the image with the person box; the GT silhouette and the network's 224 crop (what the
// estimator sees) with the GT and predicted silhouettes, both zoomed on the box; a label line below.
base::StatusOr<cv::Mat> SampleTile(const std::string& dir, const SheetInputs& in, const body::BodyModel& model,
                                   int64_t i, int ph) {
  const int64_t V = in.verts.dim(1);
  const std::string img_path = dir + "/" + in.imgname[static_cast<size_t>(i)];
  const std::string mask_path = dir + "/" + in.maskname[static_cast<size_t>(i)];
  cv::Mat image = cv::imread(img_path, cv::IMREAD_COLOR);
  if (image.empty()) return base::NotFoundError(img_path + ": cannot read image listed in 'imgname'");
  cv::Mat gt = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
  if (gt.empty()) return base::NotFoundError(mask_path + ": cannot read mask listed in 'maskname'");
  geometry::Points3f pv = Eigen::Map<const geometry::Points3f>(in.verts.data.data() + i * V * 3, V, 3);
  geometry::WeakPerspectiveCamera cam{in.cams.data[static_cast<size_t>(3 * i)], in.cams.data[static_cast<size_t>(3 * i + 1)],
                                      in.cams.data[static_cast<size_t>(3 * i + 2)]};
  geometry::CropWindow win;
  win.center_px = Eigen::Vector2d(in.center.data[static_cast<size_t>(2 * i)], in.center.data[static_cast<size_t>(2 * i + 1)]);
  win.scale = in.scale.data[static_cast<size_t>(i)];
  cv::Mat pred_full = cv::Mat::zeros(image.rows, image.cols, CV_8UC1);
  cv::Mat pred_crop = cv::Mat::zeros(geometry::kDefaultCropSize, geometry::kDefaultCropSize, CV_8UC1);
  if (cam.IsFinite() && win.IsValid()) {
    POSEWATCH_ASSIGN_OR_RETURN(pred_crop, render::RenderSilhouetteWeak(pv, model.faces(), cam));
    cv::Mat full = render::UncropMask(pred_crop, win, image.cols, image.rows);
    if (!full.empty()) pred_full = full;
  }
  const double iou = metrics::MaskIoU(pred_full.ptr<uint8_t>(), gt.ptr<uint8_t>(), static_cast<int64_t>(gt.total()));
  POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model.Regress("h36m", pv));
  metrics::GtJoints24 s24;
  std::copy_n(in.S.data.data() + i * 96, 96, s24.data());
  const metrics::JointLosses jl = metrics::ComputeJointLosses(j17, s24);

  cv::Mat boxed = image.clone();
  const double h = 200.0 * win.scale;
  cv::rectangle(boxed, cv::Rect(static_cast<int>(win.center_px.x() - h / 2), static_cast<int>(win.center_px.y() - h / 2),
                                static_cast<int>(h), static_cast<int>(h)),
                cv::Scalar(0, 255, 255), 2);
  cv::Mat crop = render::CropImage(image, win), gt_crop = render::CropImage(gt, win);
  if (crop.empty() || gt_crop.empty()) {
    crop = cv::Mat::zeros(geometry::kDefaultCropSize, geometry::kDefaultCropSize, CV_8UC3);
    gt_crop = cv::Mat::zeros(geometry::kDefaultCropSize, geometry::kDefaultCropSize, CV_8UC1);
  }
  cv::Mat gt_bin = gt_crop > 127, gt_bgr;
  cv::cvtColor(gt_bin, gt_bgr, cv::COLOR_GRAY2BGR);
  cv::Mat overlay = crop.clone();
  for (int r = 0; r < overlay.rows; ++r) {
    const uint8_t* g = gt_bin.ptr<uint8_t>(r);
    const uint8_t* p = pred_crop.ptr<uint8_t>(r);
    cv::Vec3b* o = overlay.ptr<cv::Vec3b>(r);
    for (int c = 0; c < overlay.cols; ++c) {
      if (!g[c] && !p[c]) continue;
      const cv::Vec3b tint = (g[c] && p[c]) ? cv::Vec3b(0, 220, 0) : (p[c] ? cv::Vec3b(0, 0, 255) : cv::Vec3b(255, 80, 0));
      for (int k2 = 0; k2 < 3; ++k2) o[c][k2] = static_cast<uint8_t>((o[c][k2] + tint[k2]) / 2);
    }
  }
  const int w = std::max(1, static_cast<int>(std::lround(static_cast<double>(image.cols) * ph / image.rows)));
  cv::Mat tile(ph + 22, w + 2 * ph + 4, CV_8UC3, cv::Scalar(32, 32, 32));
  int x = 0;
  for (const cv::Mat* panel : {&boxed, &gt_bgr, &overlay}) {
    const int pw = panel == &boxed ? w : ph;
    cv::Mat small;
    cv::resize(*panel, small, cv::Size(pw, ph), 0, 0, panel == &boxed ? cv::INTER_AREA : cv::INTER_LINEAR);
    small.copyTo(tile(cv::Rect(x, 0, pw, ph)));
    x += pw + 2;
  }
  const std::string& failure = in.failure[static_cast<size_t>(i)];
  std::ostringstream label;
  label << "#" << i << "  MPJPE " << std::fixed << std::setprecision(0) << jl.mpjpe_mm << " mm  IoU "
        << std::setprecision(2) << iou << "  " << failure;
  cv::putText(tile, label.str(), cv::Point(4, ph + 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              failure == "none" || failure.empty() ? cv::Scalar(230, 230, 230) : cv::Scalar(80, 80, 255), 1,
              cv::LINE_AA);
  return tile;
}

}  // namespace

base::StatusOr<cv::Mat> DrawContactSheet(const std::string& dir, const ContactSheetOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(SheetInputs in, ReadSheetInputs(dir, options.body_model));
  const int64_t n = in.n;
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const body::BodyModel> model,
                             body::BodyModel::LoadShared(in.model_name));
  const int64_t V = in.verts.dim(1);
  if (V != model->num_vertices()) {
    return base::InvalidArgumentError(dir + "/predictions.npz: pred_vertices has " + std::to_string(V) +
                                      " vertices, the body model '" + in.model_name + "' has " +
                                      std::to_string(model->num_vertices()));
  }

  // Which samples, and their labels: a learned estimator's split is labelled with the post-hoc classes of its
  // current predictions; --worst ranks every sample by MPJPE.
  const bool posthoc = !in.estimator_name.empty() && in.estimator_name != "sim-graphcmr";
  std::vector<int64_t> picked;
  if (options.worst || posthoc) {
    POSEWATCH_ASSIGN_OR_RETURN(SplitStatistics stats, ComputeSplitStatistics(dir, in.model_name));
    if (posthoc && static_cast<int64_t>(stats.failure_class.size()) == n) in.failure = stats.failure_class;
    if (options.worst) {
      std::vector<int64_t> order(static_cast<size_t>(n));
      for (int64_t i = 0; i < n; ++i) order[static_cast<size_t>(i)] = i;
      auto key = [&](int64_t i) {
        const double m = stats.mpjpe_mm[static_cast<size_t>(i)];
        return std::isnan(m) ? -1.0 : m;  // no output (NaN) is not "worst by MPJPE"
      };
      std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return key(a) > key(b); });
      order.resize(static_cast<size_t>(std::min<int64_t>(options.max_samples, n)));
      picked = std::move(order);
    }
  }
  const int shown = static_cast<int>(std::min<int64_t>(options.max_samples, n));
  const int per_row = std::min(options.samples_per_row, shown);
  const int rows = (shown + per_row - 1) / per_row;
  std::vector<cv::Mat> tiles;
  for (int k = 0; k < shown; ++k) {
    const int64_t i = !picked.empty() ? picked[static_cast<size_t>(k)]
                      : shown == 1   ? 0
                                     : static_cast<int64_t>(k) * (n - 1) / (shown - 1);
    POSEWATCH_ASSIGN_OR_RETURN(cv::Mat tile, SampleTile(dir, in, *model, i, options.panel_height));
    tiles.push_back(tile);
  }
  const int tw = tiles[0].cols, th = tiles[0].rows;
  const int header = 24;
  cv::Mat sheet(header + rows * (th + 4), per_row * (tw + 6), CV_8UC3, cv::Scalar(16, 16, 16));
  std::string title = "posewatch synth " + in.domain + (in.estimator_name.empty() ? "" : " / " + in.estimator_name) +
                      "  (" + std::to_string(n) + " samples" +
                      (options.worst ? ", the " + std::to_string(shown) + " worst by MPJPE" : "") +
                      "): image + box | GT mask | crop: green both, red predicted, blue GT";
  cv::putText(sheet, title, cv::Point(6, 17), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  for (size_t k = 0; k < tiles.size(); ++k) {
    const int r = static_cast<int>(k) / per_row, c = static_cast<int>(k) % per_row;
    tiles[k].copyTo(sheet(cv::Rect(c * (tw + 6), header + r * (th + 4), tw, th)));
  }
  return sheet;
}

base::Status WritePng(const std::string& path, const cv::Mat& image) {
  return WriteOpenCvPng(path, image, /*bilevel=*/false);
}

base::Status WriteContactSheet(const std::string& split_dir, const std::string& png_path,
                               const ContactSheetOptions& options) {
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat sheet, DrawContactSheet(split_dir, options));
  return WriteOpenCvPng(png_path, sheet, /*bilevel=*/false);
}

}  // namespace posewatch::synth
