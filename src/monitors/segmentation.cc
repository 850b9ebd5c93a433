#include "posewatch/monitors/segmentation.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <system_error>

#include "posewatch/io/npy.h"

namespace posewatch::monitors {
namespace {

namespace fs = std::filesystem;

std::string SizeString(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

/// Checks a loaded layer against the frame: kCrop layers must be crop x crop; kOriginal layers must have the
/// frame image's size when the frame has one.
base::Status CheckLayerSize(const cv::Mat& layer, MaskSpace space, const PreparedFrame& frame,
                            const std::string& context) {
  if (space == MaskSpace::kCrop) {
    if (layer.cols != frame.crop_size || layer.rows != frame.crop_size) {
      return base::InvalidArgumentError(context + ": crop-space mask is " + SizeString(layer.cols, layer.rows) +
                                        ", expected " + SizeString(frame.crop_size, frame.crop_size));
    }
  } else if (frame.frame != nullptr && !frame.frame->image.empty()) {
    const cv::Mat& image = frame.frame->image;
    if (layer.cols != image.cols || layer.rows != image.rows) {
      return base::InvalidArgumentError(context + ": mask is " + SizeString(layer.cols, layer.rows) +
                                        ", expected the image's size " + SizeString(image.cols, image.rows));
    }
  }
  return base::Status::Ok();
}

}  // namespace

std::string_view ToString(MaskSpace space) {
  switch (space) {
    case MaskSpace::kOriginal:
      return "original";
    case MaskSpace::kCrop:
      return "crop";
  }
  return "?";
}

base::StatusOr<MaskSpace> MaskSpaceFromString(std::string_view name) {
  if (name == "original") return MaskSpace::kOriginal;
  if (name == "crop") return MaskSpace::kCrop;
  return base::InvalidArgumentError("mask space '" + std::string(name) + "': expected one of original, crop");
}

PersonMasks PersonMasksFromProbability(const cv::Mat& probability, double threshold, MaskSpace space) {
  PersonMasks masks;
  masks.space = space;
  if (probability.empty()) return masks;
  cv::Mat layer;
  cv::compare(probability, threshold, layer, cv::CMP_GE);  // 255 where person
  masks.layers.push_back(std::move(layer));
  return masks;
}

PersonMasks PersonMasksFromProbability(const std::vector<cv::Mat>& instance_probabilities, double threshold,
                                       MaskSpace space) {
  PersonMasks masks;
  masks.space = space;
  for (const cv::Mat& p : instance_probabilities) {
    if (p.empty()) continue;
    cv::Mat layer;
    cv::compare(p, threshold, layer, cv::CMP_GE);
    masks.layers.push_back(std::move(layer));
  }
  return masks;
}

// ----------------------------------------------------------------------------------------------------------
// PngMaskSource

base::Status PngMaskSource::Options::Validate() const {
  if (dir.empty()) return base::InvalidArgumentError("PngMaskSource::Options.dir: expected a directory, found \"\"");
  if (index_digits < 1 || index_digits > 12) {
    return base::InvalidArgumentError("PngMaskSource::Options.index_digits: expected an integer in [1, 12], found " +
                                      std::to_string(index_digits));
  }
  if (binary_threshold < 1 || binary_threshold > 65535) {
    return base::InvalidArgumentError(
        "PngMaskSource::Options.binary_threshold: expected an integer in [1, 65535], found " +
        std::to_string(binary_threshold));
  }
  return base::Status::Ok();
}

base::StatusOr<std::shared_ptr<PngMaskSource>> PngMaskSource::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  std::error_code ec;
  if (!fs::is_directory(options.dir, ec)) {
    return base::NotFoundError("PngMaskSource: mask directory '" + options.dir + "' does not exist");
  }
  return std::shared_ptr<PngMaskSource>(new PngMaskSource(std::move(options)));
}

std::string PngMaskSource::PathFor(const Frame& frame) const {
  if (options_.naming == Naming::kImageName && !frame.image_name.empty()) {
    fs::path rel(frame.image_name);
    rel.replace_extension(".png");
    return (fs::path(options_.dir) / rel).string();
  }
  if (frame.index < 0) return std::string();
  char name[32];
  std::snprintf(name, sizeof(name), "%0*lld.png", options_.index_digits, static_cast<long long>(frame.index));
  return (fs::path(options_.dir) / name).string();
}

base::StatusOr<PersonMasks> PngMaskSource::Segment(const PreparedFrame& frame) const {
  try {
    if (frame.frame == nullptr) return base::InvalidArgumentError("PngMaskSource: prepared frame has no source frame");
    const Frame& src = *frame.frame;
    std::string path = PathFor(src);
    if (path.empty()) {
      return base::InvalidArgumentError("PngMaskSource " + options_.dir +
                                        ": the frame has neither an image name nor a dataset index");
    }
    std::error_code ec;
    if (!fs::exists(path, ec) && options_.naming == Naming::kImageName && !src.image_name.empty()) {
      // Fallback: the image's file name alone, directly in the mask directory.
      const std::string flat = (fs::path(options_.dir) / fs::path(src.image_name).filename()).replace_extension(".png").string();
      if (fs::exists(flat, ec)) path = flat;
    }
    if (!fs::exists(path, ec)) return base::NotFoundError("PngMaskSource: no mask file " + path);
    cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (raw.empty()) return base::DataLossError("PngMaskSource: cannot decode " + path);
    cv::Mat layer;
    if (options_.kind == Kind::kInstanceLabels) {
      if (raw.channels() != 1 || (raw.depth() != CV_8U && raw.depth() != CV_16U)) {
        return base::InvalidArgumentError("PngMaskSource: " + path +
                                          ": instance labels need a single-channel 8- or 16-bit PNG, found " +
                                          std::to_string(raw.channels()) + " channels of depth " +
                                          std::to_string(raw.depth()) + " (use Kind::kBinary for colour masks)");
      }
      layer = raw;
    } else {
      cv::Mat grey;
      if (raw.channels() == 3) {
        cv::cvtColor(raw, grey, cv::COLOR_BGR2GRAY);
      } else if (raw.channels() == 4) {
        cv::cvtColor(raw, grey, cv::COLOR_BGRA2GRAY);
      } else {
        grey = raw;
      }
      cv::compare(grey, static_cast<double>(options_.binary_threshold), layer, cv::CMP_GE);
    }
    POSEWATCH_RETURN_IF_ERROR(CheckLayerSize(layer, options_.space, frame, "PngMaskSource: " + path));
    PersonMasks masks;
    masks.space = options_.space;
    masks.layers.push_back(std::move(layer));
    return masks;
  } catch (const std::exception& e) {
    return base::InternalError(std::string("PngMaskSource: ") + e.what());
  }
}

// ----------------------------------------------------------------------------------------------------------
// NpzMaskSource

base::StatusOr<std::shared_ptr<NpzMaskSource>> NpzMaskSource::Open(const std::string& path, Options options) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray masks, npz.Read("masks"));
  if (masks.ndim() != 3) {
    return base::InvalidArgumentError(path + ": key 'masks': expected shape [K,H,W], found " +
                                      io::ShapeToString(masks.shape()));
  }
  const int64_t k = masks.shape()[0], h = masks.shape()[1], w = masks.shape()[2];
  if (h < 1 || w < 1 || h > 32767 || w > 32767) {
    return base::InvalidArgumentError(path + ": key 'masks': expected 1 <= H, W <= 32767, found " +
                                      io::ShapeToString(masks.shape()));
  }
  std::shared_ptr<NpzMaskSource> source(new NpzMaskSource());
  source->path_ = path;
  source->options_ = options;
  cv::Mat all;  // [K*H, W]
  switch (masks.dtype()) {
    case io::DType::kBool:
    case io::DType::kUInt8:
    case io::DType::kInt8:
      all = cv::Mat(static_cast<int>(k * h), static_cast<int>(w), CV_8UC1);
      if (k > 0) std::memcpy(all.data, masks.data(), static_cast<size_t>(k * h * w));
      if (masks.dtype() == io::DType::kInt8) {
        for (int64_t i = 0; i < k * h * w; ++i) {
          if (static_cast<int8_t>(all.data[i]) < 0) {
            return base::InvalidArgumentError(path + ": key 'masks': negative labels are not allowed");
          }
        }
      }
      break;
    case io::DType::kInt16:
    case io::DType::kUInt16:
    case io::DType::kInt32:
    case io::DType::kUInt32:
    case io::DType::kInt64:
    case io::DType::kUInt64: {
      POSEWATCH_ASSIGN_OR_RETURN(std::vector<int64_t> values, masks.ToInt64());
      all = cv::Mat(static_cast<int>(k * h), static_cast<int>(w), CV_32SC1);
      int32_t* out = all.ptr<int32_t>();
      for (size_t i = 0; i < values.size(); ++i) {
        if (values[i] < 0 || values[i] > std::numeric_limits<int32_t>::max()) {
          return base::InvalidArgumentError(path + ": key 'masks': labels must be in [0, 2^31), found " +
                                            std::to_string(values[i]));
        }
        out[i] = static_cast<int32_t>(values[i]);
      }
      break;
    }
    default:
      return base::InvalidArgumentError(path + ": key 'masks': expected a bool or integer dtype, found " +
                                        std::string(io::ToString(masks.dtype())));
  }
  source->slices_.reserve(static_cast<size_t>(k));
  for (int64_t i = 0; i < k; ++i) {
    source->slices_.push_back(all.rowRange(static_cast<int>(i * h), static_cast<int>((i + 1) * h)));
  }
  if (npz.Has("index")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<int64_t> index, npz.GetInt64("index", {k}));
    source->key_ = Key::kIndex;
    for (int64_t i = 0; i < k; ++i) source->by_index_[index.data[static_cast<size_t>(i)]].push_back(static_cast<int32_t>(i));
  } else if (npz.Has("imgname")) {
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<std::string> names, npz.GetStrings("imgname", {k}));
    source->key_ = Key::kImageName;
    for (int64_t i = 0; i < k; ++i) source->by_name_[names[static_cast<size_t>(i)]].push_back(static_cast<int32_t>(i));
  }
  return source;
}

base::StatusOr<PersonMasks> NpzMaskSource::Segment(const PreparedFrame& frame) const {
  try {
    if (frame.frame == nullptr) return base::InvalidArgumentError("NpzMaskSource: prepared frame has no source frame");
    const Frame& src = *frame.frame;
    PersonMasks masks;
    masks.space = options_.space;
    const std::vector<int32_t>* picks = nullptr;
    int32_t single = -1;
    switch (key_) {
      case Key::kPosition:
        if (src.index < 0) {
          return base::InvalidArgumentError(path_ + ": masks are looked up by dataset index, the frame has none");
        }
        if (src.index >= num_slices()) {
          return base::NotFoundError(path_ + ": no mask slice for sample index " + std::to_string(src.index) + " (" +
                                     std::to_string(num_slices()) + " slices)");
        }
        single = static_cast<int32_t>(src.index);
        break;
      case Key::kIndex: {
        if (src.index < 0) {
          return base::InvalidArgumentError(path_ + ": masks are looked up by dataset index, the frame has none");
        }
        auto it = by_index_.find(src.index);
        if (it != by_index_.end()) picks = &it->second;
        break;
      }
      case Key::kImageName: {
        if (src.image_name.empty()) {
          return base::InvalidArgumentError(path_ + ": masks are looked up by image name, the frame has none");
        }
        auto it = by_name_.find(src.image_name);
        if (it != by_name_.end()) picks = &it->second;
        break;
      }
    }
    auto add = [&](int32_t i) -> base::Status {
      const cv::Mat& slice = slices_[static_cast<size_t>(i)];
      POSEWATCH_RETURN_IF_ERROR(CheckLayerSize(slice, options_.space, frame, path_ + ": slice " + std::to_string(i)));
      masks.layers.push_back(slice.clone());
      return base::Status::Ok();
    };
    if (single >= 0) POSEWATCH_RETURN_IF_ERROR(add(single));
    if (picks != nullptr) {
      for (int32_t i : *picks) POSEWATCH_RETURN_IF_ERROR(add(i));
    }
    return masks;
  } catch (const std::exception& e) {
    return base::InternalError("NpzMaskSource " + path_ + ": " + e.what());
  }
}

base::StatusOr<std::shared_ptr<const SegmentationSource>> OpenPrecomputedMasks(const std::string& path,
                                                                               MaskSpace space) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return base::NotFoundError("precomputed masks: '" + path + "' does not exist");
  if (fs::is_directory(path, ec)) {
    PngMaskSource::Options options;
    options.dir = path;
    options.space = space;
    POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<PngMaskSource> png, PngMaskSource::Create(std::move(options)));
    return std::shared_ptr<const SegmentationSource>(std::move(png));
  }
  if (fs::path(path).extension() == ".npz") {
    NpzMaskSource::Options options;
    options.space = space;
    POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<NpzMaskSource> npz, NpzMaskSource::Open(path, options));
    return std::shared_ptr<const SegmentationSource>(std::move(npz));
  }
  return base::InvalidArgumentError("precomputed masks: '" + path +
                                    "': expected a directory of PNGs or an .npz file");
}

}  // namespace posewatch::monitors
