// posewatch/report/evaluation_report.h — the standard figures of an evaluation and the glue to a report page.
//
// Builds, from eval results, the plots a reader of the paper expects next to Tables I–III: risk–coverage and
// sparsification curves per dataset and loss (each monitor, the oracle and the random reference), and, from
// per-sample data the caller holds, predicted-vs-true scatter plots and before/after-rejection histograms.
//
//   POSEWATCH_RETURN_IF_ERROR(report::AddEvaluation(page, results, layout));   // tables + curves
//   POSEWATCH_ASSIGN_OR_RETURN(auto svg, report::PredictedVsTrueSvg(true_mpjpe, atom_mpjpe,
//                                                                   eval::LossKind::kMpjpe, "ATOM, studio"));
//
// Thread-safety: pure functions (AddEvaluation mutates only the builder it is given).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/results.h"
#include "posewatch/report/html.h"
#include "posewatch/report/svg.h"

namespace posewatch::report {

/// Risk–coverage curves of `monitors` (empty = all of the dataset) for `kind`, plus the oracle (dashed) and
/// random rejection (dotted, the mean risk). Errors: kNotFound when the dataset has no loss `kind`.
base::StatusOr<std::string> RiskCoverageSvg(const eval::DatasetEvaluation& dataset, eval::LossKind kind,
                                            const std::vector<std::string>& monitors,
                                            const eval::TableOptions& names);

/// Normalised sparsification curves, oracle dashed, random (= 1) dotted. Errors as RiskCoverageSvg.
base::StatusOr<std::string> SparsificationSvg(const eval::DatasetEvaluation& dataset, eval::LossKind kind,
                                              const std::vector<std::string>& monitors,
                                              const eval::TableOptions& names);

/// Scatter of a monitor's predicted loss against the true loss with the y = x line. [N] each, natural units.
base::StatusOr<std::string> PredictedVsTrueSvg(const std::vector<double>& true_loss,
                                               const std::vector<double>& predicted_loss, eval::LossKind kind,
                                               const std::string& title);

/// Overlaid density histograms of the true loss of all samples and of those kept (kept[i] != 0) after
/// rejection. Errors: kInvalidArgument when the lengths differ.
base::StatusOr<std::string> RejectionHistogramSvg(const std::vector<double>& true_loss,
                                                  const std::vector<uint8_t>& kept, eval::LossKind kind,
                                                  const std::string& title);

/// The thumbnails of the `count` outputs with the worst true loss among those with mask[i] != 0 (empty = all),
/// worst first, each captioned "<loss> <value>" — the paper's Fig. 3: call it with an empty mask ("before") and
/// with eval::KeptMask(score, 0.2) ("after ATOM rejection"). `path_of(i)` gives sample i's PNG path relative to
/// the page (the caller writes the thumbnails). Samples with a NaN loss are skipped.
std::vector<GalleryImage> WorstOutputsGallery(const std::vector<double>& true_loss, eval::LossKind kind,
                                              int64_t count, const std::function<std::string(int64_t)>& path_of,
                                              const std::vector<uint8_t>& mask = {});

/// Adds to `page`: a "Tables" section with results.Tables(layout), then per dataset a section with the
/// risk–coverage and sparsification figures of each of its losses (main monitors of `layout`).
base::Status AddEvaluation(ReportBuilder& page, const eval::EvaluationResults& results,
                           const eval::TableOptions& layout);

}  // namespace posewatch::report
