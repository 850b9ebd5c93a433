// posewatch/video/tracker.h — person tracks across frames: each detection gets the id of the person it continues,
// so that TimeM (monitors/time_monitor.h) compares a person's mesh with that same person's previous meshes.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto tracker, video::IouTracker::Create({}));
//   for (each frame t) {
//     std::vector<video::TrackedBox> people = tracker->Update(detections_t);
//     for (const auto& p : people) estimate(p.box, p.track_id);       // confirmed tracks seen in this frame
//   }
//
// IouTracker (SORT-like, Bewley et al. 2016, without the Kalman filter): each track predicts its box one frame
// ahead with a smoothed constant velocity; tracks and detections are matched by an optimal assignment
// (video/assignment.h) on cost 1 - IoU(prediction, detection) when the IoU reaches min_iou, else on the
// centre distance relative to the track's height when within max_center_distance (a fast or briefly merged
// person); other pairs are not allowed. Birth: an unmatched detection starts a tentative track, confirmed after
// min_hits consecutive matches (false detections rarely last). Death: a track unmatched for more than
// max_missed frames ends; meanwhile it coasts on its velocity, so a person hidden for a few frames (another
// person passing in front, a blob merge) gets its id back when seen again.
//
// Thread-safety: a tracker is stateful; one per stream, one thread.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/video/box.h"

namespace posewatch::video {

/// A detection with the id of its track.
struct TrackedBox {
  int64_t track_id = -1;  ///< >= 1, unique over the tracker's life; never reused
  Box box;                ///< this frame's detection box (not the prediction)
  int hits = 0;           ///< frames this track has been matched in, this one included
};

class Tracker {
 public:
  virtual ~Tracker() = default;
  /// Consumes the next frame's detections; returns the confirmed tracks matched in this frame, one per
  /// matched detection, in detection order. Detections with no area are ignored.
  virtual std::vector<TrackedBox> Update(const std::vector<Box>& detections) = 0;
  /// Tracks alive now (confirmed or tentative, matched or coasting).
  virtual int num_live_tracks() const = 0;
};

class IouTracker : public Tracker {
 public:
  struct Options {
    /// Smallest IoU between a track's predicted box and a detection for an IoU match. Default 0.2 (people move
    /// ~5 % of their height per frame at 25 fps; lower lets neighbours swap). Valid [0, 1].
    double min_iou = 0.2;
    /// Largest centre distance, in units of the track's box height, for a distance match when the IoU is below
    /// min_iou. Default 0.6. Valid >= 0 (0 = IoU matches only).
    double max_center_distance = 0.6;
    /// Matches needed to confirm a track (reported from the min_hits-th on). Default 3. Valid >= 1.
    int min_hits = 3;
    /// Frames a confirmed track may go unmatched before it ends. Default 15 (0.6 s at 25 fps: a person passing
    /// behind another). A tentative track ends at its first miss. Valid >= 0.
    int max_missed = 15;
    /// Weight of the newest velocity measurement in the smoothed velocity, (0, 1]. Default 0.3.
    double velocity_smoothing = 0.3;
    /// Weight of the newest box size in the smoothed size used for prediction, (0, 1]. Default 0.5.
    double size_smoothing = 0.5;
    base::Status Validate() const;
  };
  static base::StatusOr<std::unique_ptr<IouTracker>> Create(Options options);

  std::vector<TrackedBox> Update(const std::vector<Box>& detections) override;
  int num_live_tracks() const override { return static_cast<int>(tracks_.size()); }

 private:
  struct Track {
    int64_t id = 0;
    double cx = 0, cy = 0, w = 0, h = 0;  // last estimated centre and smoothed size
    double vx = 0, vy = 0;                 // px per frame
    int hits = 0;
    int missed = 0;                        // frames since the last match
    bool confirmed = false;
    Box Predicted() const;
  };
  explicit IouTracker(Options options) : options_(options) {}
  // The steps of Update: the cost of matching each track to each usable detection, the track each detection
  // is assigned to (-1: none), a detection's new track, the update of a matched track, the coasting or end of
  // the unmatched ones.
  std::vector<std::vector<double>> MatchCosts(const std::vector<Box>& detections, const std::vector<int>& dets) const;
  std::vector<int> AssignDetections(const std::vector<std::vector<double>>& cost, size_t num_dets) const;
  Track StartTrack(const Box& b);
  void FollowDetection(const Box& b, Track& tr) const;
  void CoastOrEndUnmatched(const std::vector<bool>& matched);
  Options options_;
  std::vector<Track> tracks_;
  int64_t next_id_ = 1;
};

}  // namespace posewatch::video
