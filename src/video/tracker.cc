#include "posewatch/video/tracker.h"

#include <cmath>
#include <string>

#include "posewatch/video/assignment.h"

namespace posewatch::video {

base::Status IouTracker::Options::Validate() const {
  if (!(min_iou >= 0.0 && min_iou <= 1.0)) return base::InvalidArgumentError("IouTracker::Options::min_iou: expected [0, 1], found " + std::to_string(min_iou));
  if (!(max_center_distance >= 0.0) || !std::isfinite(max_center_distance)) {
    return base::InvalidArgumentError("IouTracker::Options::max_center_distance: expected finite >= 0, found " +
                                      std::to_string(max_center_distance));
  }
  if (min_hits < 1) return base::InvalidArgumentError("IouTracker::Options::min_hits: expected >= 1, found " + std::to_string(min_hits));
  if (max_missed < 0) return base::InvalidArgumentError("IouTracker::Options::max_missed: expected >= 0, found " + std::to_string(max_missed));
  if (!(velocity_smoothing > 0.0 && velocity_smoothing <= 1.0)) {
    return base::InvalidArgumentError("IouTracker::Options::velocity_smoothing: expected (0, 1], found " + std::to_string(velocity_smoothing));
  }
  if (!(size_smoothing > 0.0 && size_smoothing <= 1.0)) {
    return base::InvalidArgumentError("IouTracker::Options::size_smoothing: expected (0, 1], found " + std::to_string(size_smoothing));
  }
  return base::Status::Ok();
}

base::StatusOr<std::unique_ptr<IouTracker>> IouTracker::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return std::unique_ptr<IouTracker>(new IouTracker(options));
}

Box IouTracker::Track::Predicted() const {
  const double steps = 1.0 + missed;  // a coasting track has not been updated for `missed` frames
  return Box{cx + vx * steps - 0.5 * w, cy + vy * steps - 0.5 * h, w, h, 1.0};
}

namespace {

// The indices of the detections with an area.
std::vector<int> UsableDetections(const std::vector<Box>& detections) {
  std::vector<int> dets;
  for (int i = 0; i < static_cast<int>(detections.size()); ++i) {
    if (detections[i].area() > 0.0) dets.push_back(i);
  }
  return dets;
}

}  // namespace

// Cost matrix tracks x usable detections: 1 - IoU for an IoU match, 1 + the centre distance for a distance
// match, kInfeasibleCost for neither.
std::vector<std::vector<double>> IouTracker::MatchCosts(const std::vector<Box>& detections,
                                                        const std::vector<int>& dets) const {
  std::vector<std::vector<double>> cost(tracks_.size(), std::vector<double>(dets.size(), kInfeasibleCost));
  for (size_t t = 0; t < tracks_.size(); ++t) {
    const Box pred = tracks_[t].Predicted();
    for (size_t d = 0; d < dets.size(); ++d) {
      const Box& b = detections[dets[d]];
      const double iou = BoxIoU(pred, b);
      if (iou >= options_.min_iou && iou > 0.0) {
        cost[t][d] = 1.0 - iou;
        continue;
      }
      const double dist = std::hypot(pred.center_x() - b.center_x(), pred.center_y() - b.center_y()) /
                          std::max(1.0, pred.height);
      if (dist <= options_.max_center_distance) cost[t][d] = 1.0 + dist;  // always worse than any IoU match
    }
  }
  return cost;
}

std::vector<int> IouTracker::AssignDetections(const std::vector<std::vector<double>>& cost, size_t num_dets) const {
  const std::vector<int> assigned = SolveAssignment(cost);
  std::vector<int> track_of_det(num_dets, -1);
  for (size_t t = 0; t < tracks_.size(); ++t) {
    const int d = assigned.empty() ? -1 : assigned[t];
    if (d >= 0 && cost[t][d] < kInfeasibleCost) track_of_det[d] = static_cast<int>(t);
  }
  return track_of_det;
}

IouTracker::Track IouTracker::StartTrack(const Box& b) {
  Track n;
  n.id = next_id_++;
  n.cx = b.center_x();
  n.cy = b.center_y();
  n.w = b.width;
  n.h = b.height;
  n.hits = 1;
  n.confirmed = options_.min_hits <= 1;
  return n;
}

void IouTracker::FollowDetection(const Box& b, Track& tr) const {
  const double steps = 1.0 + tr.missed;
  const double mvx = (b.center_x() - tr.cx) / steps, mvy = (b.center_y() - tr.cy) / steps;
  // A detection much larger than the track (a merged blob) would corrupt the velocity: keep the old one.
  const bool merged_like = b.area() > 1.8 * tr.w * tr.h;
  if (tr.hits == 1) {
    tr.vx = mvx;
    tr.vy = mvy;
  } else if (!merged_like) {
    const double a = options_.velocity_smoothing;
    tr.vx = (1 - a) * tr.vx + a * mvx;
    tr.vy = (1 - a) * tr.vy + a * mvy;
  }
  if (merged_like) {
    // Follow the prediction rather than the merged box's centre.
    tr.cx += tr.vx * steps;
    tr.cy += tr.vy * steps;
  } else {
    tr.cx = b.center_x();
    tr.cy = b.center_y();
    const double s = options_.size_smoothing;
    tr.w = (1 - s) * tr.w + s * b.width;
    tr.h = (1 - s) * tr.h + s * b.height;
  }
  tr.missed = 0;
  ++tr.hits;
  if (tr.hits >= options_.min_hits) tr.confirmed = true;
}

// Unmatched tracks coast or die.
void IouTracker::CoastOrEndUnmatched(const std::vector<bool>& matched) {
  std::vector<Track> alive;
  alive.reserve(tracks_.size());
  for (size_t t = 0; t < tracks_.size(); ++t) {
    Track tr = tracks_[t];
    if (!matched[t]) {
      ++tr.missed;
      if (!tr.confirmed || tr.missed > options_.max_missed) continue;
    }
    alive.push_back(tr);
  }
  tracks_ = std::move(alive);
}

std::vector<TrackedBox> IouTracker::Update(const std::vector<Box>& detections) {
  const std::vector<int> dets = UsableDetections(detections);
  const std::vector<int> track_of_det = AssignDetections(MatchCosts(detections, dets), dets.size());
  std::vector<bool> matched(tracks_.size(), false);
  std::vector<TrackedBox> out;
  for (size_t d = 0; d < dets.size(); ++d) {
    const Box& b = detections[dets[d]];
    const int t = track_of_det[d];
    if (t < 0) {
      const Track n = StartTrack(b);
      tracks_.push_back(n);
      matched.push_back(true);
      if (n.confirmed) out.push_back({n.id, b, n.hits});
      continue;
    }
    Track& tr = tracks_[t];
    matched[t] = true;
    FollowDetection(b, tr);
    if (tr.confirmed) out.push_back({tr.id, b, tr.hits});
  }
  CoastOrEndUnmatched(matched);
  return out;
}

}  // namespace posewatch::video
