// src/learn/atom/atom_train_dataset.cc — training ATOM on a dataset split (learn/atom_train_dataset.h).
#include "posewatch/learn/atom_train_dataset.h"

#include <chrono>

#include "learn/training/training_loop.h"
#include "posewatch/base/logging.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/learn/atom_dataset_source.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

std::vector<int64_t> SplitIndices(const std::vector<data::Split>& split, data::Split which) {
  std::vector<int64_t> out;
  for (size_t i = 0; i < split.size(); ++i) {
    if (split[i] == which) out.push_back(static_cast<int64_t>(i));
  }
  return out;
}

AtomDatasetTrainOptions AtomDatasetTrainOptions::PaperPreset() {
  AtomDatasetTrainOptions o;
  o.train.architecture.backbone = Backbone::kResNet50;
  o.train.architecture.input_size = geometry::kDefaultCropSize;  // the paper's input: the crop itself
  o.train.architecture.head_hidden = {512, 128};
  o.train.epochs = 30;
  o.train.early_stopping_patience = 6;
  return o;
}

base::Status AtomDatasetTrainOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(train.Validate());
  POSEWATCH_RETURN_IF_ERROR(split.Validate());
  if (max_train_samples < 0) {
    return base::InvalidArgumentError("AtomDatasetTrainOptions.max_train_samples: expected >= 0, found " +
                                      std::to_string(max_train_samples));
  }
  if (max_validation_samples < 0) {
    return base::InvalidArgumentError("AtomDatasetTrainOptions.max_validation_samples: expected >= 0, found " +
                                      std::to_string(max_validation_samples));
  }
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(device));
  if (cache_threads < 0 || cache_threads > 256) {
    return base::InvalidArgumentError("AtomDatasetTrainOptions.cache_threads: expected [0, 256], found " +
                                      std::to_string(cache_threads));
  }
  return base::Status::Ok();
}

base::StatusOr<AtomDatasetTrainResult> TrainAtom(const data::Dataset& dataset,
                                                 const AtomDatasetTrainOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  const Clock::time_point t0 = Clock::now();
  const std::vector<data::Split> split = data::SplitBySequence(dataset, options.split);
  const std::vector<int64_t> train_idx =
      internal::EvenlySpaced(SplitIndices(split, data::Split::kTrain), options.max_train_samples);
  const std::vector<int64_t> val_idx =
      internal::EvenlySpaced(SplitIndices(split, data::Split::kValidation), options.max_validation_samples);
  const AtomTrainOptions& to = options.train;
  POSEWATCH_ASSIGN_OR_RETURN(
      std::unique_ptr<DatasetExampleSource> train,
      DatasetExampleSource::Create(dataset, train_idx, to.architecture, to.augmentation, options.cache_threads,
                                   to.progress, "prepare train samples"));
  POSEWATCH_ASSIGN_OR_RETURN(
      std::unique_ptr<DatasetExampleSource> validation,
      DatasetExampleSource::Create(dataset, val_idx, to.architecture, to.augmentation, options.cache_threads,
                                   to.progress, "prepare validation samples"));
  if (train->size() < 2 || validation->size() < 3) {
    return base::FailedPreconditionError(
        dataset.spec().dataset_npz + ": too few usable samples to train ATOM: " + std::to_string(train->size()) +
        " training (need >= 2) and " + std::to_string(validation->size()) + " validation (need >= 3) of " +
        std::to_string(dataset.size()) + " (" + std::to_string(train->skipped() + validation->skipped()) +
        " could not be prepared)");
  }
  const double cache_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  POSEWATCH_LOG(kInfo) << "ATOM training: " << train->size() << " training and " << validation->size()
                       << " validation samples prepared in " << cache_seconds << " s ("
                       << train->skipped() + validation->skipped() << " skipped)";

  POSEWATCH_ASSIGN_OR_RETURN(AtomModel model, AtomModel::Create(to.architecture, to.seed));
  POSEWATCH_RETURN_IF_ERROR(model.ToDevice(options.device));
  AtomModelInfo& info = model.mutable_info();
  info.crop_size = train->loss_computer().options().crop_size;
  info.regressor = train->loss_computer().options().regressor;
  info.body_model = dataset.spec().body_model;
  info.body_model_vertices = dataset.body_model().num_vertices();
  info.ablation = std::string(ToString(to.ablation));
  info.dataset_name = dataset.spec().name;
  info.dataset_path = dataset.spec().dataset_npz;
  info.dataset_size = dataset.size();
  info.split.resize(split.size());
  for (size_t i = 0; i < split.size(); ++i) info.split[i] = static_cast<uint8_t>(split[i]);

  base::StatusOr<AtomTrainSummary> summary = TrainOnExamples(*train, *validation, to, &model);
  if (!summary.ok()) return summary.status();
  AtomDatasetTrainResult result{std::move(model), std::move(summary).value()};
  result.train_samples = train->size();
  result.validation_samples = validation->size();
  result.skipped_samples = train->skipped() + validation->skipped();
  result.cache_seconds = cache_seconds;
  result.augment_ms_per_example = train->MeanAugmentMs();
  return result;
}

}  // namespace posewatch::learn
