#include "posewatch/learn/segmenter.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/script.h>
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <mutex>
#include <sstream>

#include "learn/atom_net.h"
#include "learn/masks.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::learn {
namespace {

namespace nn = torch::nn;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr const char* kFormatName = "posewatch-segmenter";
constexpr int kFormatVersion = 1;
constexpr const char* kMetadataKey = "posewatch_segmenter_metadata";
constexpr int kCropSize = 224;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

struct ConvBnReluImpl : nn::Module {
  ConvBnReluImpl(int64_t in, int64_t out, int64_t stride) {
    conv = register_module("conv", nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1).bias(false)));
    bn = register_module("bn", nn::BatchNorm2d(out));
  }
  torch::Tensor forward(torch::Tensor x) { return torch::relu(bn->forward(conv->forward(x))); }
  nn::Conv2d conv{nullptr};
  nn::BatchNorm2d bn{nullptr};
};
TORCH_MODULE(ConvBnRelu);

// A small U-Net: three stride-2 levels (widths w, 2w, 4w, 8w), bilinear upsampling with skip concatenation and
// one 3x3 convolution per decoder level, a 1x1 person-logit head. Input RGB in [0,1]; ImageNet normalisation inside.
struct SegNetImpl : nn::Module {
  explicit SegNetImpl(const SegmenterArchitecture& a) {
    const int64_t w = a.base_width;
    e0a = register_module("e0a", ConvBnRelu(3, w, 1));
    e0b = register_module("e0b", ConvBnRelu(w, w, 1));
    e1a = register_module("e1a", ConvBnRelu(w, 2 * w, 2));
    e1b = register_module("e1b", ConvBnRelu(2 * w, 2 * w, 1));
    e2a = register_module("e2a", ConvBnRelu(2 * w, 4 * w, 2));
    e2b = register_module("e2b", ConvBnRelu(4 * w, 4 * w, 1));
    e3a = register_module("e3a", ConvBnRelu(4 * w, 8 * w, 2));
    e3b = register_module("e3b", ConvBnRelu(8 * w, 8 * w, 1));
    d2 = register_module("d2", ConvBnRelu(8 * w + 4 * w, 2 * w, 1));
    d1 = register_module("d1", ConvBnRelu(2 * w + 2 * w, w, 1));
    d0 = register_module("d0", ConvBnRelu(w + w, w, 1));
    head = register_module("head", nn::Conv2d(nn::Conv2dOptions(w, 1, 1)));
    mean = register_buffer("mean", torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1}));
    stddev = register_buffer("stddev", torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1}));
  }
  static torch::Tensor Up(const torch::Tensor& x, const torch::Tensor& like) {
    return torch::nn::functional::interpolate(
        x, torch::nn::functional::InterpolateFuncOptions()
               .size(std::vector<int64_t>{like.size(2), like.size(3)})
               .mode(torch::kBilinear)
               .align_corners(false));
  }
  torch::Tensor forward(torch::Tensor x) {
    x = (x - mean) / stddev;
    torch::Tensor s0 = e0b->forward(e0a->forward(x));
    torch::Tensor s1 = e1b->forward(e1a->forward(s0));
    torch::Tensor s2 = e2b->forward(e2a->forward(s1));
    torch::Tensor s3 = e3b->forward(e3a->forward(s2));
    torch::Tensor y = d2->forward(torch::cat({Up(s3, s2), s2}, 1));
    y = d1->forward(torch::cat({Up(y, s1), s1}, 1));
    y = d0->forward(torch::cat({Up(y, s0), s0}, 1));
    return head->forward(y);  // [B,1,S,S] logits
  }
  ConvBnRelu e0a{nullptr}, e0b{nullptr}, e1a{nullptr}, e1b{nullptr}, e2a{nullptr}, e2b{nullptr}, e3a{nullptr},
      e3b{nullptr}, d2{nullptr}, d1{nullptr}, d0{nullptr};
  nn::Conv2d head{nullptr};
  torch::Tensor mean, stddev;
};
TORCH_MODULE(SegNet);

std::vector<int64_t> EvenlySpaced(const std::vector<int64_t>& v, int64_t max_count) {
  if (max_count <= 0 || static_cast<int64_t>(v.size()) <= max_count) return v;
  std::vector<int64_t> out;
  const double step = static_cast<double>(v.size()) / static_cast<double>(max_count);
  for (int64_t k = 0; k < max_count; ++k) out.push_back(v[static_cast<size_t>(std::floor(k * step))]);
  return out;
}

base::Status CheckRgb(const cv::Mat& m, size_t index) {
  if (m.empty() || m.type() != CV_8UC3 || m.rows != m.cols || m.rows < 8) {
    std::ostringstream os;
    os << "batch item " << index << ": expected a square CV_8UC3 RGB crop of side >= 8, found " << m.cols << "x"
       << m.rows << " type " << m.type();
    return base::InvalidArgumentError(os.str());
  }
  return base::Status::Ok();
}

// [B,3,S,S] float in [0,1] from S x S RGB buffers.
torch::Tensor RgbBatch(const std::vector<const uint8_t*>& rgb, int size) {
  const int64_t b = static_cast<int64_t>(rgb.size());
  torch::Tensor t = torch::empty({b, size, size, 3}, torch::kUInt8);
  uint8_t* p = t.data_ptr<uint8_t>();
  const size_t n = static_cast<size_t>(size) * size * 3;
  for (int64_t i = 0; i < b; ++i) std::copy(rgb[static_cast<size_t>(i)], rgb[static_cast<size_t>(i)] + n, p + i * n);
  return t.permute({0, 3, 1, 2}).to(torch::kFloat32).div_(255.0).contiguous();
}

}  // namespace

// ------------------------------------------------------------------------------------------------------------------
// Architecture, metadata, model.

base::Status SegmenterArchitecture::Validate() const {
  if (input_size < 32 || input_size > 512 || input_size % 16 != 0) {
    return base::InvalidArgumentError("SegmenterArchitecture.input_size: expected a multiple of 16 in [32, 512], found " +
                                      std::to_string(input_size));
  }
  if (base_width < 4 || base_width > 128 || base_width % 4 != 0) {
    return base::InvalidArgumentError("SegmenterArchitecture.base_width: expected a multiple of 4 in [4, 128], found " +
                                      std::to_string(base_width));
  }
  return base::Status::Ok();
}

std::string SegmenterInfo::ToJson() const {
  json j;
  j["format"] = kFormatName;
  j["version"] = kFormatVersion;
  j["architecture"] = {{"input_size", architecture.input_size}, {"base_width", architecture.base_width}};
  j["heldout_iou"] = heldout_iou;
  j["training_options"] = training_options_json.empty() ? json(nullptr) : json::parse(training_options_json);
  j["training_summary"] = training_summary_json.empty() ? json(nullptr) : json::parse(training_summary_json);
  return j.dump();
}

base::StatusOr<SegmenterInfo> SegmenterInfo::FromJson(const std::string& text) {
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return base::DataLossError("segmenter metadata is not a JSON object");
  if (j.value("format", "") != kFormatName || j.value("version", 0) != kFormatVersion) {
    return base::DataLossError("segmenter metadata: keys 'format'/'version' expected '" + std::string(kFormatName) +
                               "' / " + std::to_string(kFormatVersion));
  }
  SegmenterInfo info;
  try {
    info.architecture.input_size = j.at("architecture").at("input_size").get<int>();
    info.architecture.base_width = j.at("architecture").at("base_width").get<int>();
    info.heldout_iou = j.at("heldout_iou").get<std::map<std::string, double>>();
    if (!j.at("training_options").is_null()) info.training_options_json = j.at("training_options").dump();
    if (!j.at("training_summary").is_null()) info.training_summary_json = j.at("training_summary").dump();
  } catch (const json::exception& e) {
    return base::DataLossError(std::string("segmenter metadata: ") + e.what());
  }
  base::Status s = info.architecture.Validate();
  if (!s.ok()) return base::DataLossError("segmenter metadata: " + s.message());
  return info;
}

struct SegmenterModel::Impl {
  SegmenterInfo info;
  SegNet net{nullptr};
  torch::Device device{torch::kCPU};
};

struct SegmenterAccess {
  static SegmenterModel::Impl& impl(SegmenterModel& m) { return *m.impl_; }
};

SegmenterModel::SegmenterModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SegmenterModel::SegmenterModel(SegmenterModel&&) noexcept = default;
SegmenterModel& SegmenterModel::operator=(SegmenterModel&&) noexcept = default;
SegmenterModel::~SegmenterModel() = default;
const SegmenterInfo& SegmenterModel::info() const { return impl_->info; }
SegmenterInfo& SegmenterModel::mutable_info() { return impl_->info; }

int64_t SegmenterModel::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

base::StatusOr<SegmenterModel> SegmenterModel::Create(const SegmenterArchitecture& architecture, uint64_t seed) {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->info.architecture = architecture;
  try {
    torch::manual_seed(seed);
    impl->net = SegNet(architecture);
    impl->net->eval();
  } catch (const std::exception& e) {
    return internal::TorchError("creating the segmenter", e);
  }
  return SegmenterModel(std::move(impl));
}

base::Status SegmenterModel::Save(const std::string& path) const {
  return internal::SaveArchive(*impl_->net, kMetadataKey, impl_->info.ToJson(), path, "the segmenter");
}

base::StatusOr<SegmenterModel> SegmenterModel::Load(const std::string& path, const std::string& device) {
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(device));
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such segmenter file");
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->device = torch::Device(device);
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string meta, internal::LoadArchive(path, impl->device, kMetadataKey,
                                                                          "a posewatch segmenter", &archive));
  base::StatusOr<SegmenterInfo> info = SegmenterInfo::FromJson(meta);
  if (!info.ok()) return info.status().WithContext(path);
  impl->info = std::move(info).value();
  try {
    impl->net = SegNet(impl->info.architecture);
    impl->net->to(impl->device);
    impl->net->load(archive);
    impl->net->eval();
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": weights do not match the recorded architecture: " +
                               internal::TorchError("", e).message());
  }
  return SegmenterModel(std::move(impl));
}

base::StatusOr<std::vector<cv::Mat>> SegmenterModel::PersonProbability(const std::vector<cv::Mat>& crops) const {
  std::vector<cv::Mat> out;
  if (crops.empty()) return out;
  const int s = impl_->info.architecture.input_size;
  std::vector<cv::Mat> resized(crops.size());
  std::vector<const uint8_t*> ptrs;
  for (size_t i = 0; i < crops.size(); ++i) {
    POSEWATCH_RETURN_IF_ERROR(CheckRgb(crops[i], i));
    if (crops[i].rows == s) {
      resized[i] = crops[i].isContinuous() ? crops[i] : crops[i].clone();
    } else {
      cv::resize(crops[i], resized[i], cv::Size(s, s), 0, 0, cv::INTER_AREA);
    }
    ptrs.push_back(resized[i].ptr<uint8_t>());
  }
  try {
    c10::InferenceMode guard;
    torch::Tensor x = RgbBatch(ptrs, s).to(impl_->device);
    torch::Tensor p = torch::sigmoid(impl_->net->forward(x)).to(torch::kCPU).contiguous();
    for (size_t i = 0; i < crops.size(); ++i) {
      cv::Mat small(s, s, CV_32FC1, p[static_cast<int64_t>(i)][0].data_ptr<float>());
      cv::Mat full;
      if (crops[i].rows == s) {
        full = small.clone();
      } else {
        cv::resize(small, full, crops[i].size(), 0, 0, cv::INTER_LINEAR);
      }
      out.push_back(full);
    }
  } catch (const std::exception& e) {
    return internal::TorchError("SegmenterModel::PersonProbability", e);
  }
  return out;
}

// ------------------------------------------------------------------------------------------------------------------
// Training.

base::Status SegmenterTrainOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  auto fail = [](const std::string& f, const std::string& expected, double v) {
    std::ostringstream os;
    os << "SegmenterTrainOptions." << f << ": expected " << expected << ", found " << v;
    return base::InvalidArgumentError(os.str());
  };
  if (epochs < 1 || epochs > 1000) return fail("epochs", "[1, 1000]", epochs);
  if (batch_size < 2 || batch_size > 1024) return fail("batch_size", "[2, 1024]", batch_size);
  if (!(learning_rate > 0 && learning_rate <= 1)) return fail("learning_rate", "(0, 1]", learning_rate);
  if (!(final_lr_fraction >= 0 && final_lr_fraction <= 1)) return fail("final_lr_fraction", "[0, 1]", final_lr_fraction);
  if (!(weight_decay >= 0 && weight_decay < 1)) return fail("weight_decay", "[0, 1)", weight_decay);
  if (!(heldout_fraction > 0 && heldout_fraction <= 0.9)) return fail("heldout_fraction", "(0, 0.9]", heldout_fraction);
  if (max_images_per_dataset < 0) return fail("max_images_per_dataset", ">= 0", static_cast<double>(max_images_per_dataset));
  if (!(colour_jitter >= 0 && colour_jitter <= 1)) return fail("colour_jitter", "[0, 1]", colour_jitter);
  if (cache_threads < 0 || cache_threads > 256) return fail("cache_threads", "[0, 256]", cache_threads);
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
            {"seed", seed}};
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
        cv::Mat crop_bgr = render::CropImage(*image, win, kCropSize), crop_rgb;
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
          internal::CropMaskNearest(*mask, win, kCropSize, &img.gt_crop, &outside);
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

base::StatusOr<SegmenterTrainResult> TrainSegmenter(const std::vector<const data::Dataset*>& datasets,
                                                    const SegmenterTrainOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (datasets.empty()) return base::InvalidArgumentError("TrainSegmenter: no datasets given");
  EnsureTorchThreadsConfigured();
  const Clock::time_point t0 = Clock::now();
  const int s = options.architecture.input_size;
  SegmenterTrainSummary summary;
  std::vector<SegImage> train;
  std::map<std::string, std::vector<SegImage>> heldout;
  for (size_t d = 0; d < datasets.size(); ++d) {
    const data::Dataset& ds = *datasets[d];
    std::string name = !ds.spec().domain.empty() ? ds.spec().domain : ds.spec().name;
    if (name.empty()) name = "dataset" + std::to_string(d);
    if (heldout.count(name) != 0) name += "_" + std::to_string(d);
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
    tr = EvenlySpaced(tr, options.max_images_per_dataset);
    std::vector<SegImage> tr_images, ho_images;
    base::ReportProgress(options.progress, {"segmenter: prepare " + name, 0, static_cast<int64_t>(tr.size() + ho.size()), ""});
    POSEWATCH_RETURN_IF_ERROR(CacheImages(ds, tr, s, false, options.cache_threads, &tr_images));
    POSEWATCH_RETURN_IF_ERROR(CacheImages(ds, ho, s, true, options.cache_threads, &ho_images));
    summary.train_images[name] = static_cast<int64_t>(tr_images.size());
    summary.heldout_images[name] = static_cast<int64_t>(ho_images.size());
    for (auto& im : tr_images) train.push_back(std::move(im));
    heldout[name] = std::move(ho_images);
  }
  if (train.size() < 2) return base::FailedPreconditionError("TrainSegmenter: fewer than 2 training images");

  POSEWATCH_ASSIGN_OR_RETURN(SegmenterModel model, SegmenterModel::Create(options.architecture, options.seed));
  SegNetImpl& net = *SegmenterAccess::impl(model).net;
  const int64_t n = static_cast<int64_t>(train.size());
  const int64_t steps = n / options.batch_size + (n % options.batch_size >= 2 ? 1 : 0);
  const base::Rng base_rng(base::Mix64(options.seed ^ 0x5345474d454e5421ULL));
  try {
    torch::optim::AdamW opt(net.parameters(),
                            torch::optim::AdamWOptions(options.learning_rate).weight_decay(options.weight_decay));
    for (int e = 0; e < options.epochs; ++e) {
      const Clock::time_point te = Clock::now();
      const double lo = options.learning_rate * options.final_lr_fraction;
      const double lr = options.epochs <= 1 ? options.learning_rate
                                            : lo + 0.5 * (options.learning_rate - lo) *
                                                       (1.0 + std::cos(M_PI * e / (options.epochs - 1.0)));
      for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
      const std::vector<int64_t> order = base_rng.Fork(static_cast<uint64_t>(e)).Permutation(n);
      net.train();
      double loss_sum = 0.0;
      int64_t seen = 0;
      double step_seconds = 0.0;
      const std::string stage = "segmenter epoch " + std::to_string(e + 1) + "/" + std::to_string(options.epochs);
      for (int64_t st = 0; st < steps; ++st) {
        const Clock::time_point ts = Clock::now();
        const int64_t begin = st * options.batch_size;
        const int64_t count = std::min<int64_t>(options.batch_size, n - begin);
        torch::Tensor x = torch::empty({count, s, s, 3}, torch::kFloat32);
        torch::Tensor y = torch::empty({count, 1, s, s}, torch::kFloat32);
        float* xp = x.data_ptr<float>();
        float* yp = y.data_ptr<float>();
        for (int64_t k = 0; k < count; ++k) {
          const int64_t idx = order[static_cast<size_t>(begin + k)];
          const SegImage& im = train[static_cast<size_t>(idx)];
          base::Rng rng = base_rng.Fork(0x1000000ULL + static_cast<uint64_t>(e)).Fork(static_cast<uint64_t>(idx));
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
        x = x.permute({0, 3, 1, 2}).contiguous().to(SegmenterAccess::impl(model).device);
        y = y.to(SegmenterAccess::impl(model).device);
        opt.zero_grad();
        torch::Tensor logits = net.forward(x);
        torch::Tensor bce = torch::binary_cross_entropy_with_logits(logits, y);
        torch::Tensor p = torch::sigmoid(logits);
        torch::Tensor inter = (p * y).sum({1, 2, 3});
        torch::Tensor dice = (2.0 * inter + 1.0) / (p.sum({1, 2, 3}) + y.sum({1, 2, 3}) + 1.0);
        torch::Tensor loss = bce + (1.0 - dice).mean();
        loss.backward();
        opt.step();
        loss_sum += loss.item<double>() * count;
        seen += count;
        step_seconds += Seconds(ts, Clock::now());
        std::ostringstream detail;
        detail << "loss " << std::fixed << std::setprecision(3) << loss_sum / seen << " " << std::setprecision(1)
               << seen / std::max(1e-9, step_seconds) << " img/s";
        if (!base::ReportProgress(options.progress, {stage, seen, n, detail.str()}) ||
            base::CancellationRequested()) {
          return base::CancelledError("segmenter training interrupted in epoch " + std::to_string(e + 1));
        }
      }
      net.eval();
      SegmenterEpochRecord rec;
      rec.epoch = e + 1;
      rec.learning_rate = lr;
      rec.train_loss = seen > 0 ? loss_sum / seen : std::nan("");
      for (const auto& [name, images] : heldout) rec.heldout_iou[name] = MeanIoU(model, images);
      rec.images_per_s = seen / std::max(1e-9, step_seconds);
      rec.seconds = Seconds(te, Clock::now());
      summary.epochs.push_back(rec);
      std::ostringstream detail;
      for (const auto& [name, iou] : rec.heldout_iou) {
        detail << name << " IoU " << std::fixed << std::setprecision(3) << iou << " ";
      }
      POSEWATCH_LOG(kInfo) << "segmenter epoch " << rec.epoch << "/" << options.epochs << ": train loss "
                           << std::fixed << std::setprecision(4) << rec.train_loss << ", held-out " << detail.str()
                           << std::setprecision(1) << rec.images_per_s << " img/s, " << rec.seconds << " s";
      base::ReportProgress(options.progress, {stage + " evaluated", n, n, detail.str()});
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

// ------------------------------------------------------------------------------------------------------------------
// Sources.

base::StatusOr<std::shared_ptr<BuiltinSegmentationSource>> BuiltinSegmentationSource::Create(
    std::shared_ptr<const SegmenterModel> model, double threshold, std::string label) {
  if (model == nullptr) return base::InvalidArgumentError("BuiltinSegmentationSource: model is null");
  if (!(threshold > 0.0 && threshold < 1.0)) {
    return base::InvalidArgumentError("BuiltinSegmentationSource: threshold expected in (0, 1), found " +
                                      std::to_string(threshold));
  }
  std::shared_ptr<BuiltinSegmentationSource> s(new BuiltinSegmentationSource());
  s->model_ = std::move(model);
  s->threshold_ = threshold;
  s->label_ = std::move(label);
  return s;
}

base::StatusOr<monitors::PersonMasks> BuiltinSegmentationSource::Segment(const monitors::PreparedFrame& frame) const {
  if (frame.crop_rgb.empty()) {
    return base::InvalidArgumentError("segmenter: the frame has no RGB crop (it needs an image and a usable crop window)");
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<cv::Mat> prob, model_->PersonProbability({frame.crop_rgb}));
  return monitors::PersonMasksFromProbability(prob[0], threshold_, monitors::MaskSpace::kCrop);
}

struct TorchScriptSegmentationSource::Impl {
  torch::jit::Module module;
  torch::Device device{torch::kCPU};
};

TorchScriptSegmentationSource::~TorchScriptSegmentationSource() = default;

base::Status TorchScriptSegmentationSource::Options::Validate() const {
  if (path.empty()) return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.path: required");
  if (input_size < 0 || input_size > 4096) {
    return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.input_size: expected [0, 4096], found " +
                                      std::to_string(input_size));
  }
  if (!(threshold > 0.0 && threshold < 1.0)) {
    return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.threshold: expected (0, 1), found " +
                                      std::to_string(threshold));
  }
  base::Status d = CheckDevice(device);
  if (d.code() == base::StatusCode::kInvalidArgument) return d;
  return base::Status::Ok();
}

base::StatusOr<std::shared_ptr<TorchScriptSegmentationSource>> TorchScriptSegmentationSource::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(options.device));
  if (!base::PathExists(options.path)) return base::NotFoundError(options.path + ": no such TorchScript file");
  EnsureTorchThreadsConfigured();
  std::shared_ptr<TorchScriptSegmentationSource> src(new TorchScriptSegmentationSource());
  src->options_ = options;
  src->impl_ = std::make_unique<Impl>();
  src->impl_->device = torch::Device(options.device);
  try {
    src->impl_->module = torch::jit::load(options.path, src->impl_->device);
    src->impl_->module.eval();
  } catch (const std::exception& e) {
    return base::DataLossError(options.path + ": not a TorchScript module (" + internal::TorchError("", e).message() + ")");
  }
  // One dummy call checks the output contract.
  const int side = options.input_size > 0 ? options.input_size : 64;
  cv::Mat dummy(side, side, CV_8UC3, cv::Scalar(128, 128, 128));
  base::StatusOr<cv::Mat> probe = src->PersonProbability(dummy);
  if (!probe.ok()) {
    return base::InvalidArgumentError(options.path + ": the module does not follow the segmentation contract: " +
                                      probe.status().message());
  }
  return src;
}

base::StatusOr<cv::Mat> TorchScriptSegmentationSource::PersonProbability(const cv::Mat& rgb) const {
  if (rgb.empty() || rgb.type() != CV_8UC3) {
    return base::InvalidArgumentError("TorchScript segmenter: expected a CV_8UC3 RGB image");
  }
  cv::Mat in = rgb;
  if (options_.input_size > 0) {
    const double f = static_cast<double>(options_.input_size) / std::max(rgb.rows, rgb.cols);
    const cv::Size size = options_.space == monitors::MaskSpace::kCrop
                              ? cv::Size(options_.input_size, options_.input_size)
                              : cv::Size(std::max(1, static_cast<int>(std::lround(rgb.cols * f))),
                                         std::max(1, static_cast<int>(std::lround(rgb.rows * f))));
    cv::resize(rgb, in, size, 0, 0, f < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (!in.isContinuous()) in = in.clone();
  try {
    c10::InferenceMode guard;
    torch::Tensor x = torch::from_blob(in.data, {1, in.rows, in.cols, 3}, torch::kUInt8)
                          .permute({0, 3, 1, 2})
                          .to(torch::kFloat32)
                          .div(255.0);
    if (options_.normalize) {
      const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1});
      const torch::Tensor sd = torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1});
      x = (x - mean) / sd;
    }
    x = x.contiguous().to(impl_->device);
    c10::IValue result = impl_->module.forward({x});
    if (result.isTuple()) result = result.toTupleRef().elements().at(0);
    if (result.isList()) result = result.toListRef().at(0);
    if (!result.isTensor()) return base::InvalidArgumentError("TorchScript segmenter: the output is not a tensor");
    torch::Tensor t = result.toTensor().to(torch::kCPU).to(torch::kFloat32);
    std::ostringstream shape;
    shape << t.sizes();
    torch::Tensor prob;
    if (t.dim() == 4 && t.size(0) == 1 && (t.size(1) == 1 || t.size(1) == 2)) {
      if (t.size(1) == 1) {
        prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t[0][0]) : t[0][0];
      } else {
        prob = options_.output == OutputKind::kLogits ? torch::softmax(t[0], 0)[1] : t[0][1];
      }
    } else if (t.dim() == 3 && t.size(0) == 1) {
      prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t[0]) : t[0];
    } else if (t.dim() == 2) {
      prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t) : t;
    } else {
      return base::InvalidArgumentError("TorchScript segmenter: output shape " + shape.str() +
                                        " is not [1,1,h,w], [1,2,h,w], [1,h,w] or [h,w]");
    }
    prob = prob.clamp(0.0, 1.0).contiguous();
    cv::Mat small(static_cast<int>(prob.size(0)), static_cast<int>(prob.size(1)), CV_32FC1, prob.data_ptr<float>());
    cv::Mat out;
    if (small.size() == rgb.size()) {
      out = small.clone();
    } else {
      cv::resize(small, out, rgb.size(), 0, 0, cv::INTER_LINEAR);
    }
    return out;
  } catch (const std::exception& e) {
    return internal::TorchError("TorchScript segmenter " + options_.path, e);
  }
}

base::StatusOr<monitors::PersonMasks> TorchScriptSegmentationSource::Segment(const monitors::PreparedFrame& frame) const {
  cv::Mat rgb;
  if (options_.space == monitors::MaskSpace::kCrop) {
    if (frame.crop_rgb.empty()) {
      return base::InvalidArgumentError("TorchScript segmenter: the frame has no RGB crop (needs an image and a crop)");
    }
    rgb = frame.crop_rgb;
  } else {
    if (frame.frame == nullptr || frame.frame->image.empty()) {
      return base::InvalidArgumentError("TorchScript segmenter: the frame has no image");
    }
    const cv::Mat& img = frame.frame->image;
    if (img.channels() == 3) {
      cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB);
    } else if (img.channels() == 4) {
      cv::cvtColor(img, rgb, cv::COLOR_BGRA2RGB);
    } else {
      cv::cvtColor(img, rgb, cv::COLOR_GRAY2RGB);
    }
  }
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat prob, PersonProbability(rgb));
  return monitors::PersonMasksFromProbability(prob, options_.threshold, options_.space);
}

base::StatusOr<std::shared_ptr<const monitors::SegmentationSource>> OpenSegmentationModel(const std::string& path,
                                                                                         const std::string& device) {
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such segmentation model file");
  base::StatusOr<SegmenterModel> builtin = SegmenterModel::Load(path, device);
  if (builtin.ok()) {
    auto model = std::make_shared<const SegmenterModel>(std::move(builtin).value());
    POSEWATCH_ASSIGN_OR_RETURN(auto src, BuiltinSegmentationSource::Create(model, 0.5, path));
    return std::shared_ptr<const monitors::SegmentationSource>(src);
  }
  if (builtin.status().code() == base::StatusCode::kUnavailable) return builtin.status();
  TorchScriptSegmentationSource::Options o;
  o.path = path;
  o.device = device;
  base::StatusOr<std::shared_ptr<TorchScriptSegmentationSource>> ts = TorchScriptSegmentationSource::Create(o);
  if (!ts.ok()) {
    return base::DataLossError(path + ": neither a posewatch segmenter (" + builtin.status().message() +
                               ") nor a usable TorchScript segmenter (" + ts.status().message() + ")");
  }
  return std::shared_ptr<const monitors::SegmentationSource>(*ts);
}

}  // namespace posewatch::learn
