// src/learn/segmenter/segmenter_training.cc — training the built-in person segmenter (learn/segmenter_training.h).
#include "posewatch/learn/segmenter_training.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>

#include "learn/atom/masks.h"
#include "learn/nn/atom_net.h"
#include "learn/segmenter/segmenter_net.h"
#include "learn/training/fused_adamw.h"
#include "learn/training/training_loop.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/range_check.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::learn {

using nlohmann::json;
using internal::Clock;
using internal::Seconds;

// ------------------------------------------------------------------------------------------------------------------
// Training.

base::Status SegmenterTrainOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  constexpr const char* o = "SegmenterTrainOptions";
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "epochs", epochs, 1, 1000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "batch_size", batch_size, 2, 1024));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "learning_rate", learning_rate, 0.0, 1.0, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "final_lr_fraction", final_lr_fraction, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "weight_decay", weight_decay, 0.0, 1.0, base::Bounds::kOpenHigh));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "heldout_fraction", heldout_fraction, 0.0, 0.9, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "max_images_per_dataset", max_images_per_dataset, 0,
                                                std::numeric_limits<int64_t>::max()));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "colour_jitter", colour_jitter, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "cache_threads", cache_threads, 0, 256));
  POSEWATCH_RETURN_IF_ERROR(CheckPrecision(o, precision));
  return base::Status::Ok();
}

std::string SegmenterTrainOptions::ToJson() const {
  json j = {{"architecture", {{"input_size", architecture.input_size}, {"base_width", architecture.base_width}}},
            {"epochs", epochs},
            {"batch_size", batch_size},
            {"learning_rate", learning_rate},
            {"final_lr_fraction", final_lr_fraction},
            {"weight_decay", weight_decay},
            {"heldout_fraction", heldout_fraction},
            {"max_images_per_dataset", max_images_per_dataset},
            {"flip", flip},
            {"colour_jitter", colour_jitter},
            {"seed", seed},
            {"precision", std::string(ToString(precision))}};
  return j.dump();
}

std::string SegmenterTrainSummary::BriefReport() const {
  std::ostringstream os;
  os << "segmenter: " << epochs.size() << " epoch(s), ";
  int64_t n = 0;
  for (const auto& [name, c] : train_images) n += c;
  os << n << " training images; held-out IoU";
  for (const auto& [name, iou] : heldout_iou) {
    os << " " << name << " " << std::fixed << std::setprecision(3) << iou << " (" << heldout_images.at(name)
       << " images)";
  }
  os << "; " << std::fixed << std::setprecision(1) << total_seconds << " s";
  return os.str();
}

std::string SegmenterTrainSummary::FullReport() const {
  std::ostringstream os;
  os << "epoch        lr  train_loss";
  for (const auto& [name, iou] : heldout_iou) os << "  iou_" << name;
  os << "   img/s  time_s\n";
  for (const SegmenterEpochRecord& r : epochs) {
    char line[128];
    std::snprintf(line, sizeof(line), "%5d  %8.2e  %10.4f", r.epoch, r.learning_rate, r.train_loss);
    os << line;
    for (const auto& [name, iou] : heldout_iou) {
      auto it = r.heldout_iou.find(name);
      std::snprintf(line, sizeof(line), "  %*.3f", static_cast<int>(name.size()) + 4,
                    it == r.heldout_iou.end() ? std::nan("") : it->second);
      os << line;
    }
    std::snprintf(line, sizeof(line), "  %6.1f  %6.1f\n", r.images_per_s, r.seconds);
    os << line;
  }
  os << BriefReport() << "\n";
  return os.str();
}

std::string SegmenterTrainSummary::ToJson() const {
  json rows = json::array();
  for (const SegmenterEpochRecord& r : epochs) {
    rows.push_back({{"epoch", r.epoch},
                    {"learning_rate", r.learning_rate},
                    {"train_loss", r.train_loss},
                    {"heldout_iou", r.heldout_iou},
                    {"images_per_s", r.images_per_s},
                    {"seconds", r.seconds}});
  }
  json j = {{"epochs", rows},
            {"train_images", train_images},
            {"heldout_images", heldout_images},
            {"heldout_iou", heldout_iou},
            {"total_seconds", total_seconds}};
  return j.dump();
}

namespace {

// One cached image: the RGB crop and the GT mask at the network's size (training), and at 224 for held-out IoU.
struct SegImage {
  std::vector<uint8_t> rgb;   // S x S x 3
  std::vector<uint8_t> mask;  // S x S, 1 = person
  cv::Mat rgb_crop;           // held-out only: 224 RGB
  cv::Mat gt_crop;            // held-out only: 224, 255 person / 0 / 1 outside
};

base::Status CacheImages(const data::Dataset& ds, const std::vector<int64_t>& indices, int size, bool heldout,
                         int threads, std::vector<SegImage>* out) {
  out->assign(indices.size(), SegImage{});
  std::vector<base::Status> errors(indices.size());
  base::ParallelFor(
      static_cast<int64_t>(indices.size()),
      [&](int64_t k) {
        const int64_t i = indices[static_cast<size_t>(k)];
        base::StatusOr<cv::Mat> image = ds.LoadImage(i);
        base::StatusOr<cv::Mat> mask = ds.LoadMask(i);
        if (!image.ok() || !mask.ok()) {
          errors[static_cast<size_t>(k)] = image.ok() ? mask.status() : image.status();
          return;
        }
        const geometry::CropWindow& win = ds.sample(i).crop;
        cv::Mat crop_bgr = render::CropImage(*image, win, geometry::kDefaultCropSize), crop_rgb;
        if (crop_bgr.empty()) {
          errors[static_cast<size_t>(k)] = base::InvalidArgumentError("sample " + std::to_string(i) + ": bad crop window");
          return;
        }
        cv::cvtColor(crop_bgr, crop_rgb, cv::COLOR_BGR2RGB);
        SegImage& img = (*out)[static_cast<size_t>(k)];
        cv::Mat small;
        cv::resize(crop_rgb, small, cv::Size(size, size), 0, 0, cv::INTER_AREA);
        img.rgb.assign(small.datastart, small.dataend);
        cv::Mat m;
        double outside = 0.0;
        internal::CropMaskNearest(*mask, win, size, &m, &outside);
        img.mask.resize(static_cast<size_t>(size) * size);
        for (int p = 0; p < size * size; ++p) img.mask[static_cast<size_t>(p)] = m.data[p] == internal::kMaskPerson;
        if (heldout) {
          img.rgb_crop = crop_rgb;
          internal::CropMaskNearest(*mask, win, geometry::kDefaultCropSize, &img.gt_crop, &outside);
        }
      },
      threads);
  for (const base::Status& s : errors) POSEWATCH_RETURN_IF_ERROR(s);
  return base::Status::Ok();
}

double MeanIoU(const SegmenterModel& model, const std::vector<SegImage>& images) {
  double sum = 0.0;
  int64_t n = 0;
  constexpr size_t kBatch = 32;
  for (size_t start = 0; start < images.size(); start += kBatch) {
    std::vector<cv::Mat> crops;
    for (size_t k = start; k < std::min(images.size(), start + kBatch); ++k) crops.push_back(images[k].rgb_crop);
    base::StatusOr<std::vector<cv::Mat>> prob = model.PersonProbability(crops);
    if (!prob.ok()) return std::nan("");
    for (size_t k = 0; k < crops.size(); ++k) {
      cv::Mat pred = (*prob)[k] >= 0.5;
      const double iou = internal::CropIoU(pred, images[start + k].gt_crop, 0.0);
      sum += std::isfinite(iou) ? iou : 1.0;  // both empty: perfect
      ++n;
    }
  }
  return n > 0 ? sum / static_cast<double>(n) : std::nan("");
}

}  // namespace

base::StatusOr<double> SegmenterIoU(const SegmenterModel& model, const data::Dataset& dataset,
                                    const std::vector<int64_t>& indices) {
  std::vector<SegImage> images;
  POSEWATCH_RETURN_IF_ERROR(CacheImages(dataset, indices, model.info().architecture.input_size, true, 0, &images));
  return MeanIoU(model, images);
}

namespace {

constexpr uint64_t kSegmenterSalt = 0x5345474d454e5421ULL;  // "SEGMENT!"
constexpr uint64_t kJitterStream = 0x1000000ULL;             // per-epoch flips and colour jitter

// The training images of every dataset and the held-out images by dataset name.
struct SegmenterData {
  std::vector<SegImage> train;
  std::map<std::string, std::vector<SegImage>> heldout;
};

// Caches each dataset's training and held-out images (the last heldout_fraction of its sequences are held out).
base::Status PrepareSegmenterData(const std::vector<const data::Dataset*>& datasets,
                                  const SegmenterTrainOptions& options, SegmenterData* out,
                                  SegmenterTrainSummary* summary) {
  const int s = options.architecture.input_size;
  for (size_t d = 0; d < datasets.size(); ++d) {
    const data::Dataset& ds = *datasets[d];
    std::string name = !ds.spec().domain.empty() ? ds.spec().domain : ds.spec().name;
    if (name.empty()) name = "dataset" + std::to_string(d);
    if (out->heldout.count(name) != 0) name += "_" + std::to_string(d);
    std::vector<int64_t> with_mask;
    for (const data::Sample& smp : ds.samples()) {
      if (!smp.maskname.empty()) with_mask.push_back(smp.index);
    }
    if (with_mask.empty()) {
      return base::FailedPreconditionError(ds.spec().dataset_npz + ": no sample has a ground-truth mask ('maskname')");
    }
    // Hold out the last sequences: the split's "test" part with train = 1 - heldout, validation = 0.
    data::SplitOptions so;
    so.train_fraction = 1.0 - options.heldout_fraction;
    so.validation_fraction = 0.0;
    const std::vector<data::Split> split = data::SplitBySequence(ds, so);
    std::vector<int64_t> tr, ho;
    for (int64_t i : with_mask) (split[static_cast<size_t>(i)] == data::Split::kTrain ? tr : ho).push_back(i);
    // Refused here, before any epoch: a split that holds out nothing would train and then write a model whose
    // held-out IoU is undefined (NaN), which no loader of it could take as a number.
    if (ho.empty()) {
      std::set<int64_t> sequences;
      for (int64_t i : with_mask) sequences.insert(ds.sample(i).seq_id);
      return base::FailedPreconditionError(
          ds.spec().dataset_npz + ": too small to hold out a sequence: its " + std::to_string(with_mask.size()) +
          " samples with masks are in " + std::to_string(sequences.size()) +
          " sequence(s), and holding out heldout_fraction = " + std::to_string(options.heldout_fraction) +
          " of them leaves none for the held-out IoU (give a split with more sequences, or a larger --heldout)");
    }
    tr = internal::EvenlySpaced(tr, options.max_images_per_dataset);
    std::vector<SegImage> tr_images, ho_images;
    base::ReportProgress(options.progress,
                         {"segmenter: prepare " + name, 0, static_cast<int64_t>(tr.size() + ho.size()), ""});
    POSEWATCH_RETURN_IF_ERROR(CacheImages(ds, tr, s, false, options.cache_threads, &tr_images));
    POSEWATCH_RETURN_IF_ERROR(CacheImages(ds, ho, s, true, options.cache_threads, &ho_images));
    summary->train_images[name] = static_cast<int64_t>(tr_images.size());
    summary->heldout_images[name] = static_cast<int64_t>(ho_images.size());
    for (auto& im : tr_images) out->train.push_back(std::move(im));
    out->heldout[name] = std::move(ho_images);
  }
  return base::Status::Ok();
}

// One step's inputs [B,S,S,3] -> [B,3,S,S] and targets [B,1,S,S], with the per-image flip and colour jitter of
// `epoch` (streams of the seed and the image index, so the batch order does not change an image's noise).
std::pair<torch::Tensor, torch::Tensor> MakeSegmenterBatch(const std::vector<SegImage>& images,
                                                           const std::vector<int64_t>& order, int64_t begin,
                                                           int64_t count, int epoch, const base::Rng& base_rng,
                                                           const SegmenterTrainOptions& options) {
  const int s = options.architecture.input_size;
  torch::Tensor x = torch::empty({count, s, s, 3}, torch::kFloat32);
  torch::Tensor y = torch::empty({count, 1, s, s}, torch::kFloat32);
  float* xp = x.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  for (int64_t k = 0; k < count; ++k) {
    const int64_t idx = order[static_cast<size_t>(begin + k)];
    const SegImage& im = images[static_cast<size_t>(idx)];
    base::Rng rng = base_rng.Fork(kJitterStream + static_cast<uint64_t>(epoch)).Fork(static_cast<uint64_t>(idx));
    const bool flip = options.flip && rng.Bernoulli(0.5);
    const double contrast = 1.0 + options.colour_jitter * rng.Uniform(-1.0, 1.0);
    const double brightness = options.colour_jitter * rng.Uniform(-1.0, 1.0);
    for (int r = 0; r < s; ++r) {
      for (int c = 0; c < s; ++c) {
        const int sc = flip ? s - 1 - c : c;
        const size_t src = static_cast<size_t>(r) * s + sc;
        const size_t dst = static_cast<size_t>(k) * s * s + static_cast<size_t>(r) * s + c;
        for (int ch = 0; ch < 3; ++ch) {
          const double v = im.rgb[src * 3 + ch] / 255.0;
          xp[dst * 3 + ch] = static_cast<float>(std::clamp((v - 0.5) * contrast + 0.5 + brightness, 0.0, 1.0));
        }
        yp[dst] = im.mask[src];
      }
    }
  }
  return {x.permute({0, 3, 1, 2}).contiguous(), y};
}

// Binary cross-entropy plus (1 - soft Dice), the mean over the batch.
torch::Tensor SegmenterLoss(const torch::Tensor& logits, const torch::Tensor& y) {
  torch::Tensor bce = torch::binary_cross_entropy_with_logits(logits, y);
  torch::Tensor p = torch::sigmoid(logits);
  torch::Tensor inter = (p * y).sum({1, 2, 3});
  torch::Tensor dice = (2.0 * inter + 1.0) / (p.sum({1, 2, 3}) + y.sum({1, 2, 3}) + 1.0);
  return bce + (1.0 - dice).mean();
}

// One epoch's training steps; fills the record's loss and throughput. kCancelled when the user stopped it.
base::Status TrainSegmenterEpoch(SegmenterModel& model, torch::optim::Optimizer& optimizer,
                                 const std::vector<SegImage>& train, int epoch, const base::Rng& base_rng,
                                 const SegmenterTrainOptions& options, SegmenterEpochRecord* rec) {
  internal::SegNetImpl& net = *SegmenterAccess::impl(model).net;
  const torch::Device device = SegmenterAccess::impl(model).device;
  const int64_t n = static_cast<int64_t>(train.size());
  const internal::EpochPlan plan = internal::PlanEpoch(n, options.batch_size);
  const std::vector<int64_t> order = base_rng.Fork(static_cast<uint64_t>(epoch)).Permutation(n);
  net.train();
  double loss_sum = 0.0;
  int64_t seen = 0;
  double step_seconds = 0.0;
  const std::string stage = "segmenter epoch " + std::to_string(epoch + 1) + "/" + std::to_string(options.epochs);
  for (int64_t st = 0; st < plan.steps; ++st) {
    const Clock::time_point ts = Clock::now();
    const int64_t begin = st * options.batch_size;
    const int64_t count = std::min<int64_t>(options.batch_size, n - begin);
    auto [x, y] = MakeSegmenterBatch(train, order, begin, count, epoch, base_rng, options);
    optimizer.zero_grad();
    torch::Tensor loss = SegmenterLoss(net.forward(x.to(device)), y.to(device));
    loss.backward();
    optimizer.step();
    loss_sum += loss.item<double>() * count;
    seen += count;
    step_seconds += Seconds(ts, Clock::now());
    std::ostringstream detail;
    detail << "loss " << std::fixed << std::setprecision(3) << loss_sum / seen << " " << std::setprecision(1)
           << seen / std::max(1e-9, step_seconds) << " img/s";
    if (!internal::ContinueTraining(options.progress, {stage, seen, n, detail.str()})) {
      return base::CancelledError("segmenter training interrupted in epoch " + std::to_string(epoch + 1));
    }
  }
  rec->train_loss = seen > 0 ? loss_sum / seen : std::nan("");
  rec->images_per_s = seen / std::max(1e-9, step_seconds);
  return base::Status::Ok();
}

}  // namespace

base::StatusOr<SegmenterTrainResult> TrainSegmenter(const std::vector<const data::Dataset*>& datasets,
                                                    const SegmenterTrainOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (datasets.empty()) return base::InvalidArgumentError("TrainSegmenter: no datasets given");
  EnsureTorchThreadsConfigured();
  const Clock::time_point t0 = Clock::now();
  SegmenterTrainSummary summary;
  SegmenterData data;
  POSEWATCH_RETURN_IF_ERROR(PrepareSegmenterData(datasets, options, &data, &summary));
  if (data.train.size() < 2) return base::FailedPreconditionError("TrainSegmenter: fewer than 2 training images");

  POSEWATCH_ASSIGN_OR_RETURN(SegmenterModel model, SegmenterModel::Create(options.architecture, options.seed));
  model.set_precision(options.precision);
  internal::SegNetImpl& net = *SegmenterAccess::impl(model).net;
  const base::Rng base_rng(base::Mix64(options.seed ^ kSegmenterSalt));
  const int64_t n = static_cast<int64_t>(data.train.size());
  try {
    internal::FusedAdamW optimizer(net.parameters(), torch::optim::AdamWOptions(options.learning_rate)
                                                        .weight_decay(options.weight_decay));
    for (int e = 0; e < options.epochs; ++e) {
      const Clock::time_point te = Clock::now();
      SegmenterEpochRecord rec;
      rec.epoch = e + 1;
      rec.learning_rate =
          internal::CosineLearningRate(options.learning_rate, options.final_lr_fraction, e, options.epochs);
      internal::SetLearningRate(optimizer, rec.learning_rate);
      POSEWATCH_RETURN_IF_ERROR(TrainSegmenterEpoch(model, optimizer, data.train, e, base_rng, options, &rec));
      net.eval();
      for (const auto& [name, images] : data.heldout) rec.heldout_iou[name] = MeanIoU(model, images);
      rec.seconds = Seconds(te, Clock::now());
      summary.epochs.push_back(rec);
      std::ostringstream detail;
      for (const auto& [name, iou] : rec.heldout_iou) {
        detail << name << " IoU " << std::fixed << std::setprecision(3) << iou << " ";
      }
      POSEWATCH_LOG(kInfo) << "segmenter epoch " << rec.epoch << "/" << options.epochs << ": train loss "
                           << std::fixed << std::setprecision(4) << rec.train_loss << ", held-out " << detail.str()
                           << std::setprecision(1) << rec.images_per_s << " img/s, " << rec.seconds << " s";
      const std::string stage = "segmenter epoch " + std::to_string(e + 1) + "/" + std::to_string(options.epochs);
      // The stop of a progress callback at an epoch's end is honoured as in every trainer (ATOM, posewatch-hmr).
      if (!internal::ContinueTraining(options.progress, {stage + " evaluated", n, n, detail.str()}) &&
          e + 1 < options.epochs) {
        return base::CancelledError("segmenter training interrupted after epoch " + std::to_string(e + 1));
      }
    }
  } catch (const std::exception& e) {
    return internal::TorchError("segmenter training", e);
  }
  summary.heldout_iou = summary.epochs.back().heldout_iou;
  summary.total_seconds = Seconds(t0, Clock::now());
  model.mutable_info().heldout_iou = summary.heldout_iou;
  model.mutable_info().training_options_json = options.ToJson();
  model.mutable_info().training_summary_json = summary.ToJson();
  return SegmenterTrainResult{std::move(model), std::move(summary)};
}

}  // namespace posewatch::learn
