// tests/learn/tiny_split.h — a tiny synthetic split (generated once per test program, procedural backgrounds, small
// images) for the tests that need real images, masks and sim-graphcmr predictions.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>
#include <unistd.h>

#include "posewatch/data/dataset.h"
#include "posewatch/synth/generate.h"

namespace posewatch::learn::testing {

/// 4 sequences x 5 frames of the studio domain at 256 x 192 px with people 100-170 px tall (seed 5).
inline const data::Dataset& TinySplit(synth::Domain domain = synth::Domain::kStudio) {
  static std::unique_ptr<data::Dataset> datasets[2];
  const int k = domain == synth::Domain::kStudio ? 0 : 1;
  if (!datasets[k]) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / ("posewatch_learn_tiny_" + std::to_string(::getpid())) /
                         std::string(synth::ToString(domain));
    fs::remove_all(dir);
    synth::SynthOptions o;
    o.domain = domain;
    o.sequences = 4;
    o.frames = 5;
    o.seed = 5;
    o.threads = 2;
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
    auto ds = data::Dataset::Open(dir.string());
    if (!ds.ok()) throw std::runtime_error("tiny split: " + ds.status().ToString());
    datasets[k] = std::make_unique<data::Dataset>(std::move(ds).value());
  }
  return *datasets[k];
}

}  // namespace posewatch::learn::testing
