// posewatch/synth/generate.h — generating a synthetic split directory, and contact sheets of one.
//
//   synth::SynthOptions opt;
//   opt.domain = synth::Domain::kStreet;
//   opt.sequences = 50;
//   opt.frames = 10;
//   opt.seed = 7;
//   opt.progress = bar.Callback();
//   POSEWATCH_ASSIGN_OR_RETURN(synth::SynthSummary summary, synth::GenerateSplit(opt, "out/street"));
//   std::cerr << summary.BriefReport();
//
// The directory layout and keys are those of include/posewatch/data/dataset.h, so data::Dataset::Open reads it
// like real data:
//   DIR/dataset.npz      imgname (N,) <U, center (N,2) f8, scale (N,) f8, S (N,24,4) f8, part (N,24,3) f8,
//                        pose (N,72) f8, shape (N,B) f8, has_smpl (N,) f8 (all 1), maskname (N,) <U,
//                        seq_id (N,) i8, frame (N,) i8, difficulty_<factor> (N,) f8 for each HiddenFactors field
//                        plus difficulty_total (the estimator's combined D), failure_mode (N,) <U ("none", ...):
//                        sim-graphcmr's drawn failure, or for a learned estimator (SynthOptions::image_estimator)
//                        the post-hoc class of its prediction (failure_classes.h: none, turned, left_right_swap,
//                        collapsed_pose, misplaced_camera)
//   DIR/predictions.npz  pred_vertices (N,V,3) f4, pred_camera (N,3) f4, pred_rotmat (N,24,3,3) f4,
//                        pred_betas (N,B) f4, pred_pose (N,72) f4
//   DIR/images/sSSSSS_fFFF.png   scene images (8-bit RGB PNG, ~330 KB at 640x480); DIR/masks/sSSSSS_fFFF.png GT
//                        silhouettes (1-bit PNG; cv::imread gives 0 / 255)
//   DIR/meta.json        generator version, domain, in_distribution, seed, options, background sources, body
//                        model, estimator name ("sim-graphcmr" or the learned estimator's, "posewatch-hmr") and
//                        options, failure_labels ("simulated" or "post-hoc"), failure counts
// Who predicts: sim-graphcmr by default, from the ground truth and the hidden factors; with
// SynthOptions::image_estimator, that network from the rendered image and the box only (each sequence's frames
// in one EstimateBatch call, one call at a time while other sequences render).
// Samples are ordered by sequence, then frame (row i = seq * frames + frame; only the last sequence may be short). B = min(10, model betas).
// Determinism: the same options (threads excluded) give byte-identical dataset.npz, predictions.npz, meta.json
// and images — every sequence draws from base::Rng(seed-derived).Fork(sequence), independent of scheduling.
// Memory: the predictions are held until the end, about N * V * 12 bytes (60 KB per sample for the built-in
// model).
//
// Thread-safety: GenerateSplit may be called concurrently for different directories.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/estimator/image_estimator.h"
#include "posewatch/synth/background.h"
#include "posewatch/synth/estimator.h"
#include "posewatch/synth/failure_classes.h"
#include "posewatch/synth/scene.h"

namespace posewatch::synth {

struct SynthOptions {
  /// Which domain to generate. Default kStudio.
  Domain domain = Domain::kStudio;
  /// Number of sequences (person tracks), >= 1. Default 20.
  int sequences = 20;
  /// Frames per sequence at 10 fps, in [1, 10000]. Default 10 (1 s tracks).
  int frames = 10;
  /// If > 0: exactly this many samples; `sequences` is then ignored and becomes ceil(samples / frames), the
  /// last sequence being cut short. Default 0 (sequences x frames).
  int64_t samples = 0;
  /// Seed of everything random. Default 0.
  uint64_t seed = 0;
  /// "builtin" (the openly licensed posewatch-body) or a path to an SMPL-layout .npz with a J_regressor_h36m.
  std::string body_model = "builtin";
  /// Background pool. Default kEval (evaluation splits must not share backgrounds with segmenter training data;
  /// generate that with kTrain).
  BackgroundPool bg_pool = BackgroundPool::kEval;
  /// Image size, px; 0 = the domain's default (studio 640x480, street 768x576). Without an explicit `scene`, the
  /// domain's person heights scale with image_height (a 320x240 studio split has 90-200 px people).
  int image_width = 0;
  int image_height = 0;
  /// Scene parameters; unset = SceneOptions::ForDomain(domain) (with image_width/height applied).
  std::optional<SceneOptions> scene;
  BackgroundOptions backgrounds;
  /// The sim-graphcmr error model (used when image_estimator is null; its difficulty formula also gives
  /// difficulty_total with a learned estimator, without the per-sequence multiplier).
  SimGraphCmrOptions estimator;
  /// Who writes predictions.npz. nullptr (default): sim-graphcmr. Non-null: this network predicts from the
  /// rendered image and the box (never the ground truth); meta.json names it (name()); failure_mode holds the
  /// post-hoc class of each prediction (ClassifyPrediction against the truth, with the split's mean GT pose as
  /// the collapse reference). Not owned; must outlive the call; its body model must have the split's body
  /// model's vertex count (kInvalidArgument otherwise). An output the network could not produce (valid = false)
  /// is a NaN row (data/predictions_file.h), classified `none`.
  const estimator::ImageEstimator* image_estimator = nullptr;
  /// Thresholds of the post-hoc classification (with image_estimator).
  FailureClassOptions failure_classes;
  /// Overwrite the outputs in a non-empty directory. Default false (kAlreadyExists). Only posewatch's own
  /// outputs (dataset.npz, predictions.npz, meta.json, images/, masks/) are removed; other files stay.
  bool force = false;
  /// Worker threads; 0 = base::NumThreads(). Results do not depend on it.
  int threads = 0;
  /// Called after every finished sample (from worker threads, serialised by the callee); returning false
  /// cancels: the call returns kCancelled, the images written so far are removed, no dataset.npz is written.
  base::ProgressCallback progress;

  /// Number of sequences and of samples that will be generated.
  int NumSequences() const;
  int64_t NumSamples() const;
  /// The scene options in force (scene, or the domain defaults, with the image size applied).
  SceneOptions EffectiveScene() const;
  /// kInvalidArgument naming the field, the valid range and the value found (also checks the nested options).
  base::Status Validate() const;
};

struct SynthSummary {
  Domain domain = Domain::kStudio;
  int64_t samples = 0;
  int sequences = 0;
  int frames = 0;
  std::string out_dir;
  std::string backgrounds;  ///< BackgroundLibrary::Describe()
  bool real_backgrounds = false;
  std::string estimator;                          ///< the predicting estimator's name ("sim-graphcmr", ...)
  bool posthoc_failures = false;                  ///< failure_counts are post-hoc classes (a learned estimator)
  int64_t invalid_estimates = 0;                  ///< outputs the learned estimator could not produce (NaN rows)
  std::map<std::string, int64_t> failure_counts;  ///< per FailureMode (or FailureClass) name, including "none"
  std::map<std::string, int64_t> motion_counts;   ///< sequences per MotionType name
  double seconds_total = 0.0;
  double seconds_writing = 0.0;  ///< writing dataset.npz / predictions.npz / meta.json
  double samples_per_second = 0.0;

  /// Two lines: what was written, where, how fast.
  std::string BriefReport() const;
  /// BriefReport plus failure and motion counts.
  std::string FullReport() const;
};

/// Generates one split into `out_dir` (created if missing). Errors: Validate(); kAlreadyExists (non-empty
/// directory without force); kNotFound / kInvalidArgument / kDataLoss from the body model file; kUnavailable
/// (backgrounds missing and fallback disabled); kCancelled; kInternal (I/O).
base::StatusOr<SynthSummary> GenerateSplit(const SynthOptions& options, const std::string& out_dir);

struct ContactSheetOptions {
  /// Samples shown, >= 1. Default 12 (evenly spread over the split, in sequence order).
  int max_samples = 12;
  /// true: show the max_samples worst samples by MPJPE instead (worst first). Default false.
  bool worst = false;
  /// Samples side by side on one row of the sheet (each is 3 panels: image, GT silhouette, crop with overlay).
  /// Default 2.
  int samples_per_row = 2;
  /// Panel height, px (16..1024). Default 180.
  int panel_height = 180;
  /// Body model used to render the predicted silhouettes; "" = the one named in meta.json ("builtin" otherwise).
  std::string body_model;
  base::Status Validate() const;
};

/// Draws a contact sheet of a split directory: for each shown sample its image with the person box, the GT
/// silhouette zoomed on the box, and the network's 224 crop (render::CropImage: what the estimator sees) with the
/// GT and the predicted silhouette (GraphCMR's camera in the crop) overlaid in colour (green = both, red =
/// predicted only, blue = GT only), labelled with the sample's MPJPE, mask IoU (at original resolution) and
/// failure mode: sim-graphcmr's drawn failure, or for a split of another estimator (meta.json) the post-hoc
/// class (failure_classes.h) computed from the split's current predictions.npz. Returns CV_8UC3 BGR. Errors: kNotFound (no dataset.npz / predictions.npz / images), kDataLoss,
/// kInvalidArgument.
base::StatusOr<cv::Mat> DrawContactSheet(const std::string& split_dir, const ContactSheetOptions& options = {});

/// Writes an 8-bit image (1 or 3 channels, BGR) as PNG through OpenCV at compression level 9: deterministic bytes,
/// temporary file + rename. Errors: kInternal (encoding or I/O), kNotFound (missing directory).
base::Status WritePng(const std::string& path, const cv::Mat& image);

/// Convenience: DrawContactSheet then a deterministic PNG write (atomic).
base::Status WriteContactSheet(const std::string& split_dir, const std::string& png_path,
                               const ContactSheetOptions& options = {});

}  // namespace posewatch::synth
