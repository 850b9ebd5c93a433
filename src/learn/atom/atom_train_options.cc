// src/learn/atom/atom_train_options.cc — validation and JSON of ATOM's training options (learn/atom_train_options.h).
#include "posewatch/learn/atom_train_options.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "posewatch/base/range_check.h"

namespace posewatch::learn {

using nlohmann::json;

std::string_view ToString(Ablation ablation) {
  switch (ablation) {
    case Ablation::kNone: return "none";
    case Ablation::kNoAug: return "noAug";
    case Ablation::kNoJoint: return "noJoint";
    case Ablation::kNoMask: return "noMask";
  }
  return "unknown";
}

base::StatusOr<Ablation> AblationFromString(std::string_view name) {
  std::string n(name);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  if (n == "none") return Ablation::kNone;
  if (n == "noaug") return Ablation::kNoAug;
  if (n == "nojoint") return Ablation::kNoJoint;
  if (n == "nomask") return Ablation::kNoMask;
  return base::InvalidArgumentError("ablation '" + std::string(name) + "' is not one of none, noAug, noJoint, noMask");
}

base::Status MeshAugmentOptions::Validate() const {
  constexpr const char* o = "MeshAugmentOptions";
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "probability", probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "pose_sigma_rad", pose_sigma_rad, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "global_sigma_rad", global_sigma_rad, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "betas_sigma", betas_sigma, 0.0, 3.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "camera_scale_sigma", camera_scale_sigma, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "camera_translation_sigma", camera_translation_sigma, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "turn_probability", turn_probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "turn_jitter_rad", turn_jitter_rad, 0.0, 0.5 * M_PI));
  return base::Status::Ok();
}

base::Status ImageAugmentOptions::Validate() const {
  constexpr const char* o = "ImageAugmentOptions";
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "probability", probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "min_scale", min_scale, 0.0, 1.0, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "contrast", contrast, 0.0, 0.999));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "brightness", brightness, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "noise_max", noise_max, 0.0, 64.0));
  return base::Status::Ok();
}

base::Status AtomTrainOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(augmentation.Validate());
  POSEWATCH_RETURN_IF_ERROR(image_augmentation.Validate());
  POSEWATCH_RETURN_IF_ERROR(distributed.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckPrecision("AtomTrainOptions", precision));
  constexpr const char* o = "AtomTrainOptions";
  constexpr double kInf = std::numeric_limits<double>::infinity();
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "epochs", epochs, 1, 10000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "batch_size", batch_size, 2, 4096));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "learning_rate", learning_rate, 0.0, 1.0, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "weight_decay", weight_decay, 0.0, 1.0, base::Bounds::kOpenHigh));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "final_lr_fraction", final_lr_fraction, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "early_stopping_patience", early_stopping_patience, 0, 1000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "selection_start_fraction", selection_start_fraction, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "max_train_seconds", max_train_seconds, 0.0, kInf,
                                             base::Bounds::kOpenHigh));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "prepare_threads", prepare_threads, 0, 256));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "eval_batch_size", eval_batch_size, 1, 4096));
  if (resume && checkpoint_path.empty()) {
    return base::InvalidArgumentError("AtomTrainOptions.resume: requires a checkpoint_path");
  }
  if (ablation == Ablation::kNoMask && architecture.use_mask) {
    return base::InvalidArgumentError("AtomTrainOptions.ablation: noMask requires architecture.use_mask = false "
                                      "(call ApplyAblation)");
  }
  if (ablation == Ablation::kNoJoint && architecture.use_joints) {
    return base::InvalidArgumentError("AtomTrainOptions.ablation: noJoint requires architecture.use_joints = false "
                                      "(call ApplyAblation)");
  }
  if (ablation == Ablation::kNoAug && augmentation.probability != 0.0) {
    return base::InvalidArgumentError("AtomTrainOptions.ablation: noAug requires augmentation.probability = 0 "
                                      "(call ApplyAblation)");
  }
  return base::Status::Ok();
}

std::string AtomTrainOptions::ToJson() const {
  json j;
  j["architecture"] = {{"backbone", std::string(ToString(architecture.backbone))},
                       {"input_size", architecture.input_size},
                       {"base_width", architecture.base_width},
                       {"use_mask", architecture.use_mask},
                       {"use_joints", architecture.use_joints},
                       {"head_hidden", architecture.head_hidden}};
  j["ablation"] = std::string(ToString(ablation));
  j["augmentation"] = {{"probability", augmentation.probability},
                       {"pose_sigma_rad", augmentation.pose_sigma_rad},
                       {"global_sigma_rad", augmentation.global_sigma_rad},
                       {"betas_sigma", augmentation.betas_sigma},
                       {"random_strength", augmentation.random_strength},
                       {"camera_scale_sigma", augmentation.camera_scale_sigma},
                       {"camera_translation_sigma", augmentation.camera_translation_sigma},
                       {"turn_probability", augmentation.turn_probability},
                       {"turn_jitter_rad", augmentation.turn_jitter_rad}};
  j["image_augmentation"] = {{"probability", image_augmentation.probability},
                             {"min_scale", image_augmentation.min_scale},
                             {"contrast", image_augmentation.contrast},
                             {"brightness", image_augmentation.brightness},
                             {"noise_max", image_augmentation.noise_max}};
  j["epochs"] = epochs;
  j["batch_size"] = batch_size;
  j["learning_rate"] = learning_rate;
  j["weight_decay"] = weight_decay;
  j["final_lr_fraction"] = final_lr_fraction;
  j["early_stopping_patience"] = early_stopping_patience;
  j["selection_start_fraction"] = selection_start_fraction;
  j["max_train_seconds"] = max_train_seconds;
  json sel = json::array();
  for (Target t : selection_targets) sel.push_back(std::string(ToString(t)));
  j["selection_targets"] = sel;
  j["seed"] = seed;
  j["prepare_threads"] = prepare_threads;
  j["eval_batch_size"] = eval_batch_size;
  j["precision"] = std::string(ToString(precision));
  j["checkpoint_path"] = checkpoint_path;
  j["resume"] = resume;
  j["remove_checkpoint_when_done"] = remove_checkpoint_when_done;
  // Only a distributed run records it, so that single-process files are unchanged.
  if (distributed.enabled()) j["distributed"] = json::parse(distributed.ToJson());
  return j.dump();
}

void ApplyAblation(Ablation ablation, AtomTrainOptions* options) {
  options->ablation = ablation;
  switch (ablation) {
    case Ablation::kNone: break;
    case Ablation::kNoAug: options->augmentation.probability = 0.0; break;
    case Ablation::kNoJoint: options->architecture.use_joints = false; break;
    case Ablation::kNoMask: options->architecture.use_mask = false; break;
  }
}

}  // namespace posewatch::learn
