// tests/learn/tiny_hmr_options.h — a posewatch-hmr training configuration small enough for unit tests: a narrow
// ResNet-18 (base width 8) at 32 px, 48 generated samples over procedural rooms, batch 8, 8 epochs.
#pragma once

#include "posewatch/learn/hmr_training.h"

namespace posewatch::learn::testing {

inline HmrTrainOptions TinyHmrOptions() {
  HmrTrainOptions o;
  o.architecture.base_width = 8;
  o.architecture.input_size = 32;
  o.architecture.regressor_hidden = 64;
  o.samples = 48;
  o.validation_samples = 8;
  o.frames_per_sequence = 4;
  o.batch_size = 8;
  o.epochs = 8;
  o.learning_rate = 3e-3;
  o.procedural_backgrounds = true;
  o.seed = 3;
  return o;
}

}  // namespace posewatch::learn::testing
