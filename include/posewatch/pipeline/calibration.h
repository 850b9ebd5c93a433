// posewatch/pipeline/calibration.h — from a study's per-sample arrays to conformal calibration pools
// (`posewatch calibrate`, and the guarantee evaluation of `posewatch evaluate`).
//
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::FailureSpec fail, pipeline::FailureSpec::Parse("mpjpe_mm>150"));
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::BinSpec bins, pipeline::BinSpec::Parse("height:0,80,150,inf"));
//   POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool val,
//                              pipeline::MakeCalibrationPool(study, {"canny"}, fail, bins, {data::Split::kValidation}));
//
// A sample whose true loss is missing (NaN) has no failure label and is left out of every pool. A monitor's
// invalid output (valid = 0) becomes NaN badness: never accepted. Sequence ids are made unique across
// datasets by `sequence_offset`; a sample without a sequence is its own.
//
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/pipeline/study.h"

namespace posewatch::pipeline {

/// What counts as a failure: loss > threshold (errors) or loss < threshold (Mask IoU).
struct FailureSpec {
  eval::LossKind loss = eval::LossKind::kMpjpe;
  /// Natural units (mm, or IoU). Default MPJPE > 150 mm: a pedestrian's joints off by more than a hand's width on
  /// average, an output a perception stack should drop.
  double threshold = 150.0;

  /// "mpjpe_mm>150", "mpjpe>150", "rec_mm>100", "shape_mm>150", "mask_iou<0.5". Errors: kInvalidArgument
  /// naming the text (no comparison, unknown loss, a comparison against the loss's direction, a bad number).
  static base::StatusOr<FailureSpec> Parse(const std::string& text);
  /// "mpjpe_mm > 150".
  std::string Describe() const;
};

/// Bins a monitor can observe at run time (Mondrian calibration).
struct BinSpec {
  enum class Feature { kNone, kBoxHeightPx, kDomain };
  Feature feature = Feature::kNone;
  /// kBoxHeightPx: increasing edges; bin k is [edges[k], edges[k+1]). Default for "height": 0, 80, 150, inf
  /// (people below 80 px are the small pedestrians of street scenes, where estimators fail most).
  std::vector<double> edges;
  /// kDomain: the domain of each bin (filled by the caller from the datasets, one bin per dataset).
  std::vector<std::string> domains;

  /// "" or "none", "height", "height:0,80,150,inf", "domain". Errors: kInvalidArgument naming the text and
  /// what was expected (fewer than 2 edges, edges not increasing, a negative first edge, a bad number).
  static base::StatusOr<BinSpec> Parse(const std::string& text);
  int num_bins() const;
  /// "box height [0, 80) px", "domain street", "all".
  std::string Label(int bin) const;
  /// Bin of a sample; -1 when outside every bin (a height beyond the edges, NaN).
  int BinOf(double box_height_px, int dataset_index) const;
};

/// The samples of `sd` in `splits` with a true loss, as a pool of the named monitors. Errors:
/// kInvalidArgument naming a monitor that `sd` does not have (and the ones it has).
base::StatusOr<eval::CalibrationPool> MakeCalibrationPool(const StudyDataset& sd,
                                                          const std::vector<std::string>& monitors,
                                                          const FailureSpec& failure, const BinSpec& bins,
                                                          const std::vector<data::Split>& splits,
                                                          int dataset_index = 0, int64_t sequence_offset = 0);

/// The oracle on the same samples as MakeCalibrationPool: one monitor "oracle" whose badness is the
/// oriented true loss (eval::Oriented), i.e. a monitor that knows the loss.
base::StatusOr<eval::CalibrationPool> MakeOraclePool(const StudyDataset& sd, const FailureSpec& failure,
                                                     const BinSpec& bins, const std::vector<data::Split>& splits,
                                                     int dataset_index = 0, int64_t sequence_offset = 0);

/// Appends `b` to `a` (same monitors; bins and sequences kept as they are).
base::Status AppendPool(eval::CalibrationPool* a, const eval::CalibrationPool& b);

}  // namespace posewatch::pipeline
