// posewatch/learn/atom_examples.h — ATOM's training examples: one (network input, true losses) pair, the
// interface of a source of them, and the per-example random stream that makes training independent of threads.
//
//   class MySource : public learn::AtomExampleSource {
//     int64_t size() const override { return n_; }
//     base::Status Get(int64_t i, bool augment, base::Rng& rng, learn::AtomExample* out) const override;
//   };
//   base::Rng rng = learn::ExampleRng(seed, epoch, i);   // what the trainer passes to Get for example i
//
// Sources over a dataset (with mesh augmentation): learn/atom_dataset_source.h; the loop: learn/atom_train_loop.h.
#pragma once

#include <cstdint>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/learn/atom_model.h"

namespace posewatch::learn {

/// One training pair: the packed network input and its true losses (raw units; NaN where the sample has no
/// ground truth for a loss — that target is left out of the loss for this example).
struct AtomExample {
  PackedInput input;
  TargetVector targets = NaNTargets();
  bool augmented = false;  ///< the source perturbed the mesh for this example
};

/// Where training examples come from. Implementations must be safe for concurrent Get calls.
class AtomExampleSource {
 public:
  virtual ~AtomExampleSource() = default;
  /// Number of examples (dataset samples) in this split.
  virtual int64_t size() const = 0;
  /// Fills example i in [0, size()). With `augment` the source perturbs the sample, drawing all its noise from
  /// `rng` (a stream unique to (seed, epoch, i)); without it the result must not depend on rng.
  virtual base::Status Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const = 0;
};

/// The stream that decides augmentation of example i in epoch e (first draw: Bernoulli(probability)) and then
/// feeds the source's noise.
base::Rng ExampleRng(uint64_t seed, int epoch, int64_t index);

}  // namespace posewatch::learn
