// src/learn/hmr/hmr_data.h — private: the estimator's training samples (rendered or read from datasets), their
// augmentation, and batches of tensors.
//
// A sample keeps the crop of a window `context` times the person's box (same centre) at `context_px` pixels
// (the network input size times the context) and its labels in the box's normalised crop coordinates
// u = 2 (p - c) / h (so [-1, 1] spans the box, GraphCMR's weak-perspective convention u = s (X + t)).
#pragma once

#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/hmr_training.h"

namespace posewatch::learn::internal {

struct HmrSample {
  std::vector<uint8_t> crop;             ///< [context_px, context_px, 3] BGR
  std::array<float, 24 * 9> rotmat{};    ///< GT local rotations, row-major 3x3 each, crop-camera frame
  std::vector<float> betas;              ///< [B] (zero-padded to the architecture's num_betas)
  std::array<float, 17 * 3> joints3d{};  ///< GT H36M-17, pelvis-centred, m
  std::array<float, 17 * 3> joints2d{};  ///< (u, v, conf) in the box's normalised crop coordinates
  std::array<float, 3> camera{};         ///< true weak-perspective camera [s, tx, ty] of the box crop
  std::array<float, 3> root{};           ///< the GT root joint J_0 (rest pose, shaped; the global rotation's pivot), m
  int64_t sequence = 0;
};

struct HmrSampleSet {
  int context_px = 0;     ///< side of the stored crops
  double context = 1.0;   ///< context_px / input size: the stored window is `context` box sides wide
  int num_betas = 0;
  std::vector<HmrSample> samples;
};

/// Renders `count` studio samples (train background pool, sequences of `frames` frames) from `seed`, in parallel
/// (base::NumThreads()). progress: (done, count). Errors: scene/background errors, kCancelled.
base::StatusOr<HmrSampleSet> RenderHmrSamples(const body::BodyModel& model, int64_t count, int frames,
                                              uint64_t seed, int input_size, double context, int num_betas,
                                              bool procedural_backgrounds, const base::ProgressCallback& progress);

/// The samples of `dataset` listed in `rows`. Needs S, part, pose and shape (has_smpl). Errors:
/// kInvalidArgument naming the dataset and the missing field, image errors.
base::StatusOr<HmrSampleSet> LoadHmrSamples(const data::Dataset& dataset, const std::vector<int64_t>& rows,
                                            int input_size, double context, int num_betas,
                                            const base::ProgressCallback& progress);

/// Mean rotations (6-D, chordal mean projected to SO(3) per joint), betas and camera of a sample set.
HmrMeanParameters ComputeMeanParameters(const HmrSampleSet& set, int num_betas);

/// A batch: images uint8 [B,3,S,S] RGB, rotmat [B,24,3,3], betas [B,nb], joints3d [B,17,3], joints2d [B,17,3],
/// camera [B,3].
struct HmrBatch {
  torch::Tensor images, rotmat, betas, joints3d, joints2d, camera;
};

/// Builds a batch from samples `idx`; with augmentation, sample k uses Rng(seed).Fork(epoch).Fork(idx[k]).
/// Without it, the centre box of each crop (no jitter, no pixel changes). Runs on `threads` threads.
/// `layout` ChannelsLast: the images are written channels-last (the same values; what bf16 training feeds, so
/// no reordering copy follows).
HmrBatch MakeBatch(const HmrSampleSet& set, const std::vector<int64_t>& idx, int input_size,
                   const HmrAugmentOptions* augment, uint64_t seed, int epoch,
                   torch::MemoryFormat layout = torch::MemoryFormat::Contiguous);

}  // namespace posewatch::learn::internal
