// Private: the HTML report of a study (tables, curves, scatter plots, histograms, the Fig. 3-style gallery).
#pragma once

#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/eval/results.h"
#include "posewatch/pipeline/study.h"

namespace posewatch::pipeline::internal {

/// Writes options.out_dir/index.html and its thumbnails (options.out_dir/thumbs/). Returns the page's path.
base::StatusOr<std::string> WriteReport(const eval::EvaluationResults& results,
                                        const std::vector<StudyDataset>& studies,
                                        const std::vector<const data::Dataset*>& datasets,
                                        const StudyOptions& options);

}  // namespace posewatch::pipeline::internal
