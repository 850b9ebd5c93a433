// src/learn/atom/atom_image_augment.cc — the photometric augmentation of ATOM's grey crop
// (learn/atom_image_augment.h).
#include "posewatch/learn/atom_image_augment.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace posewatch::learn {

void AugmentImage(const ImageAugmentOptions& o, base::Rng& rng, PackedInput* input) {
  const int s = input->size;
  if (s < 2 || input->pixels.size() < static_cast<size_t>(s) * s) return;
  cv::Mat grey(s, s, CV_8UC1, input->pixels.data());
  const double scale = rng.Uniform(o.min_scale, 1.0);
  const double contrast = 1.0 + o.contrast * rng.Uniform(-1.0, 1.0);
  const double brightness = 255.0 * o.brightness * rng.Uniform(-1.0, 1.0);
  const double noise = o.noise_max * rng.Uniform();
  const int small = std::max(2, static_cast<int>(std::lround(s * scale)));
  if (small < s) {
    cv::Mat low;
    cv::resize(grey, low, cv::Size(small, small), 0, 0, cv::INTER_AREA);
    cv::resize(low, grey, cv::Size(s, s), 0, 0, cv::INTER_LINEAR);
  }
  const double mean = cv::mean(grey)[0];
  base::Rng noise_rng = rng.Fork(1);
  for (int k = 0; k < s * s; ++k) {
    double v = (grey.data[k] - mean) * contrast + mean + brightness;
    if (noise > 0.0) v += noise * noise_rng.Normal();
    grey.data[k] = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
  }
}

}  // namespace posewatch::learn
