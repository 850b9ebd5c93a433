// posewatch/pipeline/losses_table.h — the losses CSV of `posewatch losses`: its writer and, beside it, the reader
// that `evaluate --losses` and `calibrate --losses` (pipeline::LoadStudyDataset) use, so that the columns are
// named in one place.
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::DatasetLosses l, data::ComputeDatasetLosses(dataset));
//   POSEWATCH_RETURN_IF_ERROR(pipeline::WriteLossesCsv("out/losses_studio.csv", l.per_sample));
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<data::TrueLosses> back,
//                              pipeline::ReadLossesCsv("out/losses_studio.csv", dataset.size()));
//
// CSV layout: a header row `index, mask_iou, mpjpe_mm, rec_mm, shape_mm`, then one row per sample in index
// order; numbers use io::FormatCsvDouble (9 significant digits); a loss the sample has no ground truth for (NaN)
// is an empty cell and reads back as NaN. The file is written atomically (io::WriteCsv).
//
// Thread-safety: reentrant functions.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/true_losses.h"

namespace posewatch::pipeline {

/// The columns, in CSV order.
inline constexpr const char* kLossesColumns[] = {"index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"};

/// Writes one row per element of `per_sample` (row i is sample i). Errors: io::WriteCsv's (naming `path`).
base::Status WriteLossesCsv(const std::string& path, const std::vector<data::TrueLosses>& per_sample);

/// Reads a file written by WriteLossesCsv for a dataset of `num_samples` samples. Errors: io::ReadCsv's;
/// kInvalidArgument "<path>: has R rows, the dataset has N samples" for another row count, and the CSV reader's
/// error naming the file and column for a missing loss column or a cell that is not a number.
base::StatusOr<std::vector<data::TrueLosses>> ReadLossesCsv(const std::string& path, int64_t num_samples);

}  // namespace posewatch::pipeline
