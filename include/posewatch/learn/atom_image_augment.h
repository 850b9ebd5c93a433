// posewatch/learn/atom_image_augment.h — the photometric augmentation of ATOM's grey crop (an extension of the
// paper; its options are ImageAugmentOptions in learn/atom_train_options.h).
//
//   base::Rng rng = learn::ExampleRng(seed, epoch, i).Fork(stream);
//   if (rng.Bernoulli(options.probability)) learn::AugmentImage(options, rng, &example.input);
//
// Thread-safety: reentrant (the input and the stream are the caller's).
#pragma once

#include "posewatch/base/rng.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_options.h"

namespace posewatch::learn {

/// Applies the photometric augmentation to the grey channel of `input` with the noise of `rng` (deterministic).
void AugmentImage(const ImageAugmentOptions& options, base::Rng& rng, PackedInput* input);

}  // namespace posewatch::learn
