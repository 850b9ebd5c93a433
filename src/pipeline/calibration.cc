#include "posewatch/pipeline/calibration.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <sstream>

namespace posewatch::pipeline {
namespace {

base::StatusOr<double> ParseNumber(const std::string& s, const std::string& what) {
  std::string t = s;
  t.erase(std::remove_if(t.begin(), t.end(), [](unsigned char c) { return std::isspace(c); }), t.end());
  if (t == "inf" || t == "+inf") return std::numeric_limits<double>::infinity();
  try {
    size_t used = 0;
    const double v = std::stod(t, &used);
    if (used == t.size() && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  return base::InvalidArgumentError(what + ": '" + s + "' is not a number");
}

}  // namespace

base::StatusOr<FailureSpec> FailureSpec::Parse(const std::string& text) {
  const size_t op = text.find_first_of("<>");
  if (op == std::string::npos || op == 0) {
    return base::InvalidArgumentError("failure '" + text + "': expected LOSS>VALUE or LOSS<VALUE, e.g. "
                                      "mpjpe_mm>150 or mask_iou<0.5");
  }
  std::string name = text.substr(0, op);
  name.erase(std::remove_if(name.begin(), name.end(), [](unsigned char c) { return std::isspace(c); }), name.end());
  if (name.size() > 3 && name.compare(name.size() - 3, 3, "_mm") == 0) name.resize(name.size() - 3);
  base::StatusOr<eval::LossKind> kind = eval::LossKindFromString(name);
  if (!kind.ok()) return kind.status().WithContext("failure '" + text + "'");
  const bool greater = text[op] == '>';
  if (greater != eval::HigherIsWorse(*kind)) {
    return base::InvalidArgumentError("failure '" + text + "': " + std::string(eval::ToString(*kind)) +
                                      (eval::HigherIsWorse(*kind) ? " is an error (higher is worse): use '>'"
                                                                  : " is higher-is-better: use '<'"));
  }
  POSEWATCH_ASSIGN_OR_RETURN(const double v, ParseNumber(text.substr(op + 1), "failure '" + text + "'"));
  if (std::isinf(v)) return base::InvalidArgumentError("failure '" + text + "': the threshold must be finite");
  FailureSpec f;
  f.loss = *kind;
  f.threshold = v;
  return f;
}

std::string FailureSpec::Describe() const {
  std::ostringstream os;
  os << eval::ToString(loss) << (eval::HigherIsWorse(loss) ? "_mm > " : " < ") << threshold;
  return os.str();
}

base::StatusOr<BinSpec> BinSpec::Parse(const std::string& text) {
  BinSpec b;
  if (text.empty() || text == "none") return b;
  if (text == "domain") {
    b.feature = Feature::kDomain;
    return b;
  }
  const std::string head = text.substr(0, text.find(':'));
  if (head != "height") {
    return base::InvalidArgumentError("bins '" + text + "': expected none, domain, height or height:E0,E1,...");
  }
  b.feature = Feature::kBoxHeightPx;
  if (text.size() == head.size()) {
    b.edges = {0.0, 80.0, 150.0, std::numeric_limits<double>::infinity()};
    return b;
  }
  std::stringstream ss(text.substr(head.size() + 1));
  std::string item;
  while (std::getline(ss, item, ',')) {
    POSEWATCH_ASSIGN_OR_RETURN(const double v, ParseNumber(item, "bins '" + text + "'"));
    b.edges.push_back(v);
  }
  if (b.edges.size() < 2) {
    return base::InvalidArgumentError("bins '" + text + "': expected at least 2 edges, found " +
                                      std::to_string(b.edges.size()));
  }
  if (b.edges.front() < 0) return base::InvalidArgumentError("bins '" + text + "': the first edge must be >= 0");
  for (size_t i = 1; i < b.edges.size(); ++i) {
    if (!(b.edges[i] > b.edges[i - 1])) {
      return base::InvalidArgumentError("bins '" + text + "': edges must increase (edge " + std::to_string(i) +
                                        " is not above edge " + std::to_string(i - 1) + ")");
    }
  }
  return b;
}

int BinSpec::num_bins() const {
  switch (feature) {
    case Feature::kNone: return 1;
    case Feature::kBoxHeightPx: return static_cast<int>(edges.size()) - 1;
    case Feature::kDomain: return std::max<int>(1, static_cast<int>(domains.size()));
  }
  return 1;
}

std::string BinSpec::Label(int bin) const {
  std::ostringstream os;
  switch (feature) {
    case Feature::kNone: return "all";
    case Feature::kBoxHeightPx:
      os << "box height [" << edges[static_cast<size_t>(bin)] << ", " << edges[static_cast<size_t>(bin) + 1] << ") px";
      return os.str();
    case Feature::kDomain:
      return "domain " + (static_cast<size_t>(bin) < domains.size() ? domains[static_cast<size_t>(bin)] : "?");
  }
  return "?";
}

int BinSpec::BinOf(double h, int dataset_index) const {
  switch (feature) {
    case Feature::kNone: return 0;
    case Feature::kDomain: return dataset_index;
    case Feature::kBoxHeightPx:
      for (size_t k = 0; k + 1 < edges.size(); ++k) {
        if (h >= edges[k] && h < edges[k + 1]) return static_cast<int>(k);
      }
      return -1;
  }
  return -1;
}

namespace {

base::StatusOr<eval::CalibrationPool> Pool(const StudyDataset& sd, const std::vector<std::string>& monitors,
                                           bool oracle, const FailureSpec& failure, const BinSpec& bins,
                                           const std::vector<data::Split>& splits, int dataset_index,
                                           int64_t sequence_offset) {
  const auto loss_it = sd.losses.values.find(failure.loss);
  if (loss_it == sd.losses.values.end()) {
    return base::InvalidArgumentError("dataset '" + sd.name + "' has no ground truth for " +
                                      std::string(eval::ToString(failure.loss)));
  }
  const std::vector<double>& loss = loss_it->second;
  std::vector<const eval::MonitorArrays*> arrays;
  if (!oracle) {
    for (const std::string& name : monitors) {
      const eval::MonitorArrays* found = nullptr;
      for (const auto& m : sd.monitors) {
        if (m.name == name) found = &m;
      }
      if (found == nullptr) {
        std::string have;
        for (const auto& m : sd.monitors) have += (have.empty() ? "" : ", ") + m.name;
        return base::InvalidArgumentError("monitor '" + name + "' is not in the score files of '" + sd.name +
                                          "' (found: " + have + ")");
      }
      arrays.push_back(found);
    }
  }
  eval::CalibrationPool p;
  p.monitors = oracle ? std::vector<std::string>{"oracle"} : monitors;
  p.badness.resize(p.monitors.size());
  for (size_t i = 0; i < loss.size(); ++i) {
    if (std::find(splits.begin(), splits.end(), sd.split[i]) == splits.end()) continue;
    if (std::isnan(loss[i])) continue;
    p.failure.push_back(eval::IsFailure(failure.loss, loss[i], failure.threshold) ? 1 : 0);
    const int64_t seq = sd.sequence[i];
    p.sequence.push_back(seq >= 0 ? sequence_offset + seq : -(sequence_offset + static_cast<int64_t>(i)) - 1);
    p.bin.push_back(bins.BinOf(sd.box_height_px[i], dataset_index));
    if (oracle) {
      p.badness[0].push_back(eval::Oriented(failure.loss, loss[i]));
      continue;
    }
    for (size_t j = 0; j < arrays.size(); ++j) {
      const eval::MonitorArrays& m = *arrays[j];
      const bool valid = m.valid.empty() || m.valid[i] != 0;
      p.badness[j].push_back(valid ? m.badness[i] : eval::kNaN);
    }
  }
  return p;
}

}  // namespace

base::StatusOr<eval::CalibrationPool> MakeCalibrationPool(const StudyDataset& sd,
                                                          const std::vector<std::string>& monitors,
                                                          const FailureSpec& failure, const BinSpec& bins,
                                                          const std::vector<data::Split>& splits, int dataset_index,
                                                          int64_t sequence_offset) {
  if (monitors.empty()) return base::InvalidArgumentError("MakeCalibrationPool: no monitor named");
  return Pool(sd, monitors, false, failure, bins, splits, dataset_index, sequence_offset);
}

base::StatusOr<eval::CalibrationPool> MakeOraclePool(const StudyDataset& sd, const FailureSpec& failure,
                                                     const BinSpec& bins, const std::vector<data::Split>& splits,
                                                     int dataset_index, int64_t sequence_offset) {
  return Pool(sd, {}, true, failure, bins, splits, dataset_index, sequence_offset);
}

base::Status AppendPool(eval::CalibrationPool* a, const eval::CalibrationPool& b) {
  if (a->monitors.empty() && a->failure.empty()) {
    *a = b;
    return base::Status::Ok();
  }
  if (a->monitors != b.monitors) return base::InvalidArgumentError("AppendPool: the pools have different monitors");
  for (size_t j = 0; j < a->badness.size(); ++j) {
    a->badness[j].insert(a->badness[j].end(), b.badness[j].begin(), b.badness[j].end());
  }
  a->failure.insert(a->failure.end(), b.failure.begin(), b.failure.end());
  a->sequence.insert(a->sequence.end(), b.sequence.begin(), b.sequence.end());
  a->bin.insert(a->bin.end(), b.bin.begin(), b.bin.end());
  return base::Status::Ok();
}

}  // namespace posewatch::pipeline
