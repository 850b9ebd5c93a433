// tests/synth/synth_test_util.h — helpers shared by the synth tests.
#pragma once

#include "testing/temp_dir.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>

#include "posewatch/base/logging.h"
#include "posewatch/body/body_model.h"
#include "posewatch/synth/background.h"
#include "posewatch/synth/generate.h"

namespace posewatch::synth::testing {

using posewatch::testing::TempRoot;  // tests/testing/temp_dir.h

using posewatch::testing::FreshTempDir;

/// A procedural background library (tests never depend on opencv-doc being installed).
inline BackgroundLibrary ProceduralBackgrounds(BackgroundPool pool = BackgroundPool::kEval) {
  BackgroundOptions o;
  o.force_procedural = true;
  return BackgroundLibrary::Create(o, pool).value();
}

/// Whether opencv-doc's sample data is installed (tests of the real sources skip otherwise).
inline bool RealBackgroundsInstalled() {
  return std::filesystem::exists(std::string(kOpenCvDocDataDir) + "/" + kStreetVideoName) &&
         std::filesystem::exists(std::string(kOpenCvDocDataDir) + "/building.jpg");
}

/// Small split options with procedural backgrounds, quiet logging.
inline SynthOptions SmallSplit(Domain domain, int sequences, int frames, uint64_t seed) {
  base::SetLogLevel(base::LogLevel::kWarning);
  SynthOptions o;
  o.domain = domain;
  o.sequences = sequences;
  o.frames = frames;
  o.seed = seed;
  o.backgrounds.force_procedural = true;
  return o;
}

/// sim-graphcmr options without any error (a perfect estimator).
inline SimGraphCmrOptions PerfectEstimator() {
  SimGraphCmrOptions e;
  e.joint_rotation_sigma_rad = 0.0;
  e.global_rotation_sigma_rad = 0.0;
  e.betas_sigma = 0.0;
  e.camera_scale_sigma = 0.0;
  e.camera_translation_sigma_m = 0.0;
  e.vertex_noise_m = 0.0;
  e.forced_failure = FailureMode::kNone;
  return e;
}

}  // namespace posewatch::synth::testing
