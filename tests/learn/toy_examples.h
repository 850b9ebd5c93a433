// tests/learn/toy_examples.h — a synthetic AtomExampleSource whose true losses are known functions of the inputs,
// so that training has something learnable and every test can state the answer by construction.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>

#include "posewatch/base/rng.h"
#include "posewatch/learn/atom_examples.h"
#include "posewatch/learn/atom_train_loop.h"

namespace posewatch::learn::testing {

class ToyExampleSource : public AtomExampleSource {
 public:
  /// `n` examples of side `size`; `offset` shifts the example ids (train / validation use disjoint ids).
  ToyExampleSource(int64_t n, int size, int channels, int64_t offset = 0, bool with_shape = true)
      : n_(n), size_(size), channels_(channels), offset_(offset), with_shape_(with_shape) {}

  int64_t size() const override { return n_; }

  base::Status Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const override {
    const int64_t id = i + offset_;
    base::Rng own(static_cast<uint64_t>(id) * 7919 + 11);
    double level = own.Uniform(20.0, 235.0);  // grey level of the person square
    const double joint = own.Normal(0.0, 0.2);
    if (augment) {
      level = std::clamp(level + 30.0 * rng.Normal(), 0.0, 255.0);
      augment_calls_.fetch_add(1);
    }
    const int side = std::max(2, static_cast<int>(std::lround(size_ * (0.3 + 0.6 * level / 255.0))));
    out->input.size = size_;
    out->input.channels = channels_;
    out->input.pixels.assign(static_cast<size_t>(channels_) * size_ * size_, 0);
    const int lo = (size_ - side) / 2;
    for (int r = lo; r < lo + side; ++r) {
      for (int c = lo; c < lo + side; ++c) {
        out->input.pixels[static_cast<size_t>(r * size_ + c)] = static_cast<uint8_t>(level);
        if (channels_ > 1) out->input.pixels[static_cast<size_t>(size_ * size_ + r * size_ + c)] = 255;
      }
    }
    out->input.vector.fill(0.0f);
    for (int k = 0; k < kNumJointValues; ++k) out->input.vector[k] = static_cast<float>(0.05 * std::sin(id + k));
    out->input.vector[3] = static_cast<float>(joint);
    out->input.vector[kNumJointValues] = 0.9f;
    const double g = level / 255.0;
    out->targets[0] = g;
    out->targets[1] = 50.0 + 100.0 * g + 100.0 * joint;
    out->targets[2] = 0.5 * out->targets[1];
    out->targets[3] = with_shape_ ? 30.0 + 20.0 * g : std::nan("");
    out->augmented = augment;
    return base::Status::Ok();
  }

  int64_t augment_calls() const { return augment_calls_.load(); }

 private:
  int64_t n_;
  int size_;
  int channels_;
  int64_t offset_;
  bool with_shape_;
  mutable std::atomic<int64_t> augment_calls_{0};
};

}  // namespace posewatch::learn::testing
