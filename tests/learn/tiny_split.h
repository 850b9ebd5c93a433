// tests/learn/tiny_split.h — a tiny synthetic split (generated once per test program, procedural backgrounds, small
// images) for the tests that need real images, masks and sim-graphcmr predictions.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <unistd.h>

#include "posewatch/data/dataset.h"
#include "posewatch/synth/generate.h"

namespace posewatch::learn::testing {

/// Generates a split of `sequences` x `frames` of `domain` at 256 x 192 px with people 100-170 px tall and
/// procedural backgrounds into `dir` (emptied first). Throws std::runtime_error naming the failure.
inline void GenerateTinySplit(const std::filesystem::path& dir, synth::Domain domain, int sequences, int frames,
                              uint64_t seed, int threads = 0) {
  std::filesystem::remove_all(dir);
  synth::SynthOptions o;
  o.domain = domain;
  o.sequences = sequences;
  o.frames = frames;
  o.seed = seed;
  o.threads = threads;
  synth::SceneOptions scene = synth::SceneOptions::ForDomain(domain);
  scene.image_width = 256;
  scene.image_height = 192;
  scene.min_person_height_px = 100;
  scene.max_person_height_px = 170;
  o.scene = scene;
  o.image_width = 256;
  o.image_height = 192;
  o.backgrounds.force_procedural = true;
  auto summary = synth::GenerateSplit(o, dir.string());
  if (!summary.ok()) throw std::runtime_error("tiny split: " + summary.status().ToString());
}

/// 4 sequences x 5 frames of `domain` (seed 5), generated once per test program.
inline const data::Dataset& TinySplit(synth::Domain domain = synth::Domain::kStudio) {
  static std::unique_ptr<data::Dataset> datasets[2];
  const int k = domain == synth::Domain::kStudio ? 0 : 1;
  if (!datasets[k]) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / ("posewatch_learn_tiny_" + std::to_string(::getpid())) /
                         std::string(synth::ToString(domain));
    GenerateTinySplit(dir, domain, 4, 5, 5, 2);
    auto ds = data::Dataset::Open(dir.string());
    if (!ds.ok()) throw std::runtime_error("tiny split: " + ds.status().ToString());
    datasets[k] = std::make_unique<data::Dataset>(std::move(ds).value());
  }
  return *datasets[k];
}

}  // namespace posewatch::learn::testing
