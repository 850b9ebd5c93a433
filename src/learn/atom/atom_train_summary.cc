// src/learn/atom/atom_train_summary.cc — ATOM's training summary: reports and JSON (learn/atom_train_loop.h), and the
// JSON of its rows shared with the checkpoint (atom_train_json.h).
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <sstream>

#include "learn/atom/atom_train_json.h"
#include "learn/nn/json_fields.h"
#include "posewatch/learn/atom_train_loop.h"

namespace posewatch::learn {
namespace internal {

using nlohmann::json;

json NumberOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }
double NumberOr(const json& j, double fallback) { return j.is_number() ? j.get<double>() : fallback; }

json TargetsToJson(const TargetVector& v) {
  json a = json::array();
  for (double x : v) a.push_back(NumberOrNull(x));
  return a;
}
TargetVector TargetsFromJson(const json& a) {
  TargetVector v = NaNTargets();
  for (int t = 0; t < kNumTargets && t < static_cast<int>(a.size()); ++t) v[t] = NumberOr(a[t], v[t]);
  return v;
}

json AtomEpochToJson(const AtomEpochRecord& r) {
  return {{"epoch", r.epoch},
          {"learning_rate", r.learning_rate},
          {"train_loss", NumberOrNull(r.train_loss)},
          {"validation_loss", NumberOrNull(r.validation_loss)},
          {"validation_pearson", TargetsToJson(r.validation_pearson)},
          {"validation_score", NumberOrNull(r.validation_score)},
          {"augmented_fraction", r.augmented_fraction},
          {"images_per_s", r.images_per_s},
          {"seconds", r.seconds},
          {"best", r.best}};
}

AtomEpochRecord AtomEpochFromJson(const json& j) {
  AtomEpochRecord r;
  r.epoch = internal::JsonInteger<int>(j.at("epoch"));
  r.learning_rate = j.at("learning_rate").get<double>();
  r.train_loss = NumberOr(j.at("train_loss"), std::nan(""));
  r.validation_loss = NumberOr(j.at("validation_loss"), std::nan(""));
  r.validation_pearson = TargetsFromJson(j.at("validation_pearson"));
  r.validation_score = NumberOr(j.at("validation_score"), std::nan(""));
  r.augmented_fraction = j.at("augmented_fraction").get<double>();
  r.images_per_s = j.at("images_per_s").get<double>();
  r.seconds = j.at("seconds").get<double>();
  r.best = j.at("best").get<bool>();
  return r;
}

std::string FormatR(double r) {
  if (!std::isfinite(r)) return "  n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(3) << r;
  return os.str();
}

}  // namespace internal

using nlohmann::json;

std::string AtomTrainSummary::BriefReport() const {
  std::ostringstream os;
  os << "ATOM training: " << epochs.size() << " epoch(s) on " << train_examples << " examples ("
     << validation_examples << " validation), best epoch " << best_epoch << " with validation score "
     << internal::FormatR(best_validation_score) << ", stopped: " << ToString(stop_reason) << ", " << std::fixed << std::setprecision(1)
     << total_seconds << " s" << (resumed ? " (resumed)" : "");
  return os.str();
}

std::string AtomTrainSummary::FullReport() const {
  std::ostringstream os;
  os << "epoch        lr  train_loss  val_loss  r_iou r_mpjpe  r_rec r_shape  score  aug%   img/s  time_s\n";
  for (const AtomEpochRecord& r : epochs) {
    char line[256];
    std::snprintf(line, sizeof(line), "%5d  %8.2e  %10.4f  %8.4f  %5s  %6s %6s  %6s %6s  %4.0f  %6.1f  %6.1f%s\n",
                  r.epoch, r.learning_rate, r.train_loss, r.validation_loss,
                  internal::FormatR(r.validation_pearson[0]).c_str(), internal::FormatR(r.validation_pearson[1]).c_str(),
                  internal::FormatR(r.validation_pearson[2]).c_str(), internal::FormatR(r.validation_pearson[3]).c_str(),
                  internal::FormatR(r.validation_score).c_str(), 100.0 * r.augmented_fraction, r.images_per_s, r.seconds,
                  r.best ? "  *" : "");
    os << line;
  }
  os << BriefReport() << "\n";
  return os.str();
}

std::string AtomTrainSummary::ToJson() const {
  json j;
  json rows = json::array();
  for (const AtomEpochRecord& r : epochs) rows.push_back(internal::AtomEpochToJson(r));
  j["epochs"] = rows;
  j["best_epoch"] = best_epoch;
  j["best_validation_score"] = internal::NumberOrNull(best_validation_score);
  j["stop_reason"] = std::string(ToString(stop_reason));
  j["train_examples"] = train_examples;
  j["validation_examples"] = validation_examples;
  j["total_seconds"] = total_seconds;
  j["resumed"] = resumed;
  return j.dump();
}

base::StatusOr<AtomTrainSummary> AtomTrainSummary::FromJson(const std::string& json_text) {
  POSEWATCH_ASSIGN_OR_RETURN(json j, internal::ParseRecord(json_text, "training summary"));
  if (!j.is_object()) return base::DataLossError("training summary is not a JSON object");
  AtomTrainSummary s;
  try {
    for (const json& r : j.at("epochs")) s.epochs.push_back(internal::AtomEpochFromJson(r));
    s.best_epoch = internal::JsonInteger<int>(j.at("best_epoch"));
    s.best_validation_score = internal::NumberOr(j.at("best_validation_score"), std::nan(""));
    base::StatusOr<StopReason> reason = StopReasonFromString(j.at("stop_reason").get<std::string>());
    if (!reason.ok()) return base::DataLossError("training summary: " + reason.status().message());
    s.stop_reason = *reason;
    s.train_examples = internal::JsonInteger<int64_t>(j.at("train_examples"));
    s.validation_examples = internal::JsonInteger<int64_t>(j.at("validation_examples"));
    s.total_seconds = j.at("total_seconds").get<double>();
    s.resumed = j.at("resumed").get<bool>();
  } catch (const std::exception& e) {
    return base::DataLossError(std::string("training summary: ") + e.what());
  }
  return s;
}

}  // namespace posewatch::learn
