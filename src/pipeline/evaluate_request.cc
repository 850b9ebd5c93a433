#include "posewatch/pipeline/evaluate_request.h"

#include <set>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/base/json_fields.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/pipeline/naming.h"
#include "posewatch/pipeline/score_table.h"

namespace posewatch::pipeline {

std::string SyntheticSplitInfo(const std::string& dir) {
  if (!base::PathExists(dir + "/meta.json")) return "";
  base::StatusOr<nlohmann::json> parsed = base::ReadJsonFile(dir + "/meta.json");
  if (!parsed.ok() || !parsed->is_object()) return "";
  const nlohmann::json& j = *parsed;
  std::ostringstream os;
  os << " (synthetic " << base::JsonStringOr(j, "domain", "?") << ", " << base::JsonIntegerOr<int>(j, "samples", 0)
     << " samples, seed " << base::JsonIntegerOr<uint64_t>(j, "seed", 0) << ", "
     << base::JsonStringOr(j, "estimator", "?") << ")";
  return os.str();
}

base::StatusOr<StudyOptions> EvaluateRequest::ToStudyOptions(const std::vector<std::string>& monitors_present) const {
  StudyOptions o;
  o.out_dir = out_dir;
  o.evaluate.reject_fraction = reject_fraction;
  o.evaluate.failure_thresholds[eval::LossKind::kMpjpe] = mpjpe_fail_mm;
  o.evaluate.failure_thresholds[eval::LossKind::kMaskIoU] = iou_fail;
  o.evaluate.bootstrap_replicates = bootstrap;
  o.evaluate.seed = seed;
  POSEWATCH_ASSIGN_OR_RETURN(o.evaluate.invalid_policy, eval::InvalidPolicyFromString(invalid));
  o.tables = PaperTableLayout(monitors_present);
  o.write_report = report;
  o.guarantees.clear();
  POSEWATCH_ASSIGN_OR_RETURN(const eval::SamplingUnit unit, eval::SamplingUnitFromString(guarantee_unit));
  if (guarantee_epsilon > 0) {
    eval::ConformalOptions c;
    c.guarantee = eval::GuaranteeKind::kFailureRecall;
    c.epsilon = guarantee_epsilon;
    c.unit = unit;
    o.guarantees.push_back(c);
  }
  if (guarantee_alpha > 0) {
    eval::ConformalOptions c;
    c.guarantee = eval::GuaranteeKind::kSelectiveRisk;
    c.alpha = guarantee_alpha;
    c.delta = guarantee_delta;
    c.unit = unit;
    o.guarantees.push_back(c);
  }
  o.guarantee_bins = guarantee_bins;
  o.guarantee_evaluation.partitions = partitions;
  o.gallery_size = gallery;
  o.gallery_monitor = gallery_monitor;
  for (size_t i = 0; i < inputs.size(); ++i) {
    std::string scores;
    for (const std::string& path : inputs[i].scores) scores += (scores.empty() ? "" : ",") + path;
    o.run_info.push_back({"data " + std::to_string(i + 1), inputs[i].data + SyntheticSplitInfo(inputs[i].data)});
    o.run_info.push_back({"scores " + std::to_string(i + 1), scores});
  }
  std::ostringstream evaluation;
  evaluation << "reject " << reject_fraction * 100 << " %, failure MPJPE > " << mpjpe_fail_mm << " mm, Mask IoU < "
             << iou_fail << ", unjudged outputs: " << invalid;
  o.run_info.push_back({"evaluation", evaluation.str()});
  o.run_info.push_back({"bootstrap", std::to_string(bootstrap) + " replicates, seed " + std::to_string(seed)});
  std::ostringstream g;
  g << "failure recall epsilon " << guarantee_epsilon << ", selective risk alpha " << guarantee_alpha << " delta "
    << guarantee_delta << ", unit " << guarantee_unit << ", bins " << guarantee_bins << ", " << partitions
    << " partitions by sequence";
  o.run_info.push_back({"guarantees", g.str()});
  for (const auto& kv : run_info) o.run_info.push_back(kv);
  o.progress = progress;
  return o;
}

base::StatusOr<StudyResult> Evaluate(const EvaluateRequest& request) {
  // Through the score reader, so that a file it refuses (a shard of `score --shard`) is named here.
  std::set<std::string> monitor_names;
  for (const StudyInput& in : request.inputs) {
    for (const std::string& path : in.scores) {
      POSEWATCH_ASSIGN_OR_RETURN(ScoreCsv csv, ReadScoreCsv(path));
      for (const ScoreCsvMonitor& m : csv.monitors) monitor_names.insert(m.name);
    }
  }
  POSEWATCH_ASSIGN_OR_RETURN(StudyOptions o, request.ToStudyOptions({monitor_names.begin(), monitor_names.end()}));
  return RunStudy(request.inputs, o);
}

}  // namespace posewatch::pipeline
