// posewatch/synth/background.h — real background images for the synthetic benchmark, split into two disjoint
// pools, with a procedural fallback.
//
// Sources (Debian package `opencv-doc`, directory /usr/share/doc/opencv-doc/examples/data):
//   studio  the colour photographs listed by StudioPhotoGroups() (random crops, flips and scales), plus plain
//           painted walls generated on the fly;
//   street  the frames of `vtest.avi` (768x576, 795 frames at 10 fps, an elevated camera over a campus
//           crossing with real pedestrians). A street sequence plays consecutive frames, so the real
//           pedestrians in the background move while the synthetic person walks.
// Pools (--bg-pool): `train` and `eval` never share a source. Photos are assigned to a pool by scene group
// (a stereo pair or two views of one scene are one group, so near-duplicates never straddle the pools); the
// video is cut in time: frames [0, 380) train, [415, 795) eval, leaving 3.5 s between the two so that no
// background frame of one pool is a near-copy of a frame of the other. Plain walls (studio) and procedural
// backgrounds are generated per sample and belong to neither pool.
// Fallback: when the sources are missing (or BackgroundOptions::force_procedural), studio scenes use procedural
// rooms (gradient walls, doors, shelves, posters, floor) and street scenes a procedural road with kerbs,
// lawns, buildings and moving dark figures. BackgroundLibrary::Describe() says which is in use, and
// InstallHint() how to get the real ones.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto lib, synth::BackgroundLibrary::Create({}, synth::BackgroundPool::kEval));
//   cv::Mat bg = lib.StudioBackground(640, 480, rng);                       // CV_8UC3 BGR
//   POSEWATCH_ASSIGN_OR_RETURN(auto frames, lib.StreetFrames(start, 10, 768, 576, rng));
//
// Thread-safety: a BackgroundLibrary is immutable after Create; all const methods may run concurrently
// (StreetFrames shares one forward-reading video decoder, with the last 48 frames, behind a mutex).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"

namespace posewatch::synth {

/// Which half of the background sources a split draws from.
enum class BackgroundPool : uint8_t { kTrain = 0, kEval };
/// "train", "eval".
std::string_view ToString(BackgroundPool pool);
/// Errors: kInvalidArgument naming the value and the valid ones.
base::StatusOr<BackgroundPool> BackgroundPoolFromString(std::string_view name);

/// Default location of the opencv-doc sample data.
inline constexpr const char* kOpenCvDocDataDir = "/usr/share/doc/opencv-doc/examples/data";
/// The street video in that directory.
inline constexpr const char* kStreetVideoName = "vtest.avi";

/// The studio photographs of a pool: each inner vector is one scene group (file names in the data directory).
std::vector<std::vector<std::string>> StudioPhotoGroups(BackgroundPool pool);
/// The half-open frame range [begin, end) of vtest.avi that a pool uses.
struct FrameRange {
  int begin = 0;
  int end = 0;
  int size() const { return end - begin; }
};
FrameRange StreetFramePool(BackgroundPool pool);

struct BackgroundOptions {
  /// Directory holding the photographs and vtest.avi. Default: opencv-doc's examples/data.
  std::string data_dir = kOpenCvDocDataDir;
  /// Use the procedural backgrounds even when the real ones are present (tests, offline machines).
  /// Default false.
  bool force_procedural = false;
  /// When the real sources are missing: true = fall back to procedural backgrounds with a warning,
  /// false = Create fails with kUnavailable and InstallHint(). Default true.
  bool allow_procedural_fallback = true;
  /// Studio only: probability of a plain painted wall instead of a photograph. Range [0,1]. Default 0.2.
  double plain_wall_probability = 0.2;
  /// Studio only: the crop of a photograph covers this fraction range of the photo's shorter side before
  /// being resized to the output. Range 0 < min <= max <= 1. Defaults 0.45 .. 1.0.
  double min_crop_fraction = 0.45;
  double max_crop_fraction = 1.0;

  /// kInvalidArgument naming the field, the valid range and the value found.
  base::Status Validate() const;
};

/// What a BackgroundLibrary uses.
enum class BackgroundSource : uint8_t { kReal = 0, kProcedural };

class BackgroundLibrary {
 public:
  /// Loads the photographs of `pool` (a few MB) and checks that the video opens. Errors: the options'
  /// Validate(); kUnavailable when the sources are missing and the fallback is not allowed (the message says
  /// how to install them); kDataLoss when a listed photo exists but cannot be decoded.
  static base::StatusOr<BackgroundLibrary> Create(const BackgroundOptions& options, BackgroundPool pool);

  BackgroundPool pool() const { return pool_; }
  BackgroundSource studio_source() const { return studio_source_; }
  BackgroundSource street_source() const { return street_source_; }
  /// One line: which sources and pool are in use, e.g. "studio: 24 opencv-doc photos (eval pool) + plain
  /// walls; street: vtest.avi frames 415-794 (eval pool)".
  std::string Describe() const;
  /// How to install the real backgrounds ("sudo apt-get install opencv-doc").
  static std::string InstallHint();

  /// A studio background, width x height CV_8UC3 BGR: a random crop (position, size, horizontal flip) of a
  /// random photo of the pool, or a plain wall, or a procedural room. Deterministic in the rng state.
  cv::Mat StudioBackground(int width, int height, base::Rng& rng) const;

  /// First frame of a random street clip of `num_frames` consecutive frames inside the pool (clips longer than
  /// the pool play forwards then backwards).
  int SampleStreetStart(int num_frames, base::Rng& rng) const;
  /// `count` consecutive street frames from `start` (see SampleStreetStart), each width x height CV_8UC3 BGR
  /// (resized from 768x576 when the size differs). The Mats may share pixels with each other and with the
  /// decoder's cache: treat them as read-only (clone before drawing). With procedural backgrounds, `rng` seeds the scene (its
  /// figures move from frame to frame); with the video it is unused. Errors: kDataLoss when the video cannot
  /// be read at the requested frames.
  base::StatusOr<std::vector<cv::Mat>> StreetFrames(int start, int count, int width, int height,
                                                    base::Rng& rng) const;

 private:
  BackgroundOptions options_;
  BackgroundPool pool_ = BackgroundPool::kEval;
  BackgroundSource studio_source_ = BackgroundSource::kProcedural;
  BackgroundSource street_source_ = BackgroundSource::kProcedural;
  std::shared_ptr<const std::vector<cv::Mat>> photos_;  // decoded photos of the pool (BGR)
  std::string video_path_;
};

}  // namespace posewatch::synth
