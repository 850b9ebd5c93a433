// posewatch/eval/failure_detection.h — how well a badness score separates failures from good outputs.
//
// A failure is a sample whose true loss crosses a threshold (eval::IsFailure: MPJPE > 150 mm, Mask IoU < 0.5
// by default, see EvaluateOptions). The monitor's badness is the score; failures are the positive class, and
// "predicted positive at threshold t" means badness >= t. Ties in badness are handled exactly: AUROC gives half
// credit to tied pairs, AUPR and FPR@TPR move the threshold across a whole tie group at once.
//
//   std::vector<uint8_t> failed = ...;            // 1 = failure
//   double auc = eval::Auroc(badness, failed);    // 1 perfect, 0.5 random, 0 inverted
//   double ap  = eval::Aupr(badness, failed);     // average precision, failures positive
//   double fpr = eval::FprAtTpr(badness, failed, 0.95);
//
// Samples whose score is NaN are skipped (±inf are legal scores). All functions return NaN when there is no
// positive or no negative sample left. Lengths must match (std::invalid_argument otherwise).
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <vector>

namespace posewatch::eval {

/// Area under the ROC curve = P(score of a failure > score of a good sample) + 0.5 P(tie)
/// (Mann–Whitney U / (P·N), average ranks for ties). [N] scores, [N] labels (nonzero = positive).
double Auroc(const std::vector<double>& score, const std::vector<uint8_t>& positive);

/// Average precision with failures as positives: sum over distinct score thresholds, from the highest, of
/// (recall_k - recall_{k-1}) * precision_k (the step-wise area without interpolation, as sklearn's
/// average_precision_score). 1 for a perfect ranking; the positive rate for an uninformative constant score.
double Aupr(const std::vector<double>& score, const std::vector<uint8_t>& positive);

/// False positive rate at the first (highest) threshold whose true positive rate reaches `tpr`
/// (predicted positive = score >= threshold; no interpolation between thresholds). `tpr` in (0, 1], else
/// std::invalid_argument. 0 for a perfect ranking.
double FprAtTpr(const std::vector<double>& score, const std::vector<uint8_t>& positive, double tpr = 0.95);

}  // namespace posewatch::eval
