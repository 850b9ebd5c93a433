// python/src/monitors.cc — MonitorSuite, StreamState, FrameVerdict, ScoreTable and score(): the online API.
//
// The suite is described by the library's monitors::SuiteSpec and built by monitors::BuildSuite, as `posewatch
// score` and `watch` build theirs from their flags: the same names, factories, checks and defaults, so that
// score() gives the CLI's numbers.
#include <opencv2/core.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>

#include "common.h"
#include "data_handles.h"
#include "monitors_handles.h"
#include "posewatch/base/threads.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/monitors/suite_spec.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/monitors/segmentation.h"

namespace posewatch::python {
namespace {

/// Everything MonitorSuite(...) / score(...) can be told: the library's description of a suite, which
/// `posewatch score` and `watch` fill from their flags (one BuildSuite, one set of checks and defaults).
using SuiteArgs = monitors::SuiteSpec;

/// posewatch.RejectRules: the rules of a RULES.json (what `posewatch calibrate` writes, `score --reject` reads).
struct RejectRulesHandle {
  std::vector<monitors::RejectRule> rules;
  std::string path;
};

std::vector<std::string> StringListArg(const py::handle& obj, const char* name) {
  if (py::isinstance<py::str>(obj)) {
    // "feature,canny" as on the command line.
    std::vector<std::string> out;
    std::string s = obj.cast<std::string>(), item;
    for (char c : s + ",") {
      if (c == ',') {
        if (!item.empty()) out.push_back(item);
        item.clear();
      } else if (c != ' ') {
        item += c;
      }
    }
    return out;
  }
  try {
    return obj.cast<std::vector<std::string>>();
  } catch (py::cast_error&) {
    ThrowInvalidArgument(std::string(name) + ": expected a list of names or a comma-separated string, found " +
                         Describe(obj));
  }
}

std::string OptionalPath(const py::handle& obj) {
  if (obj.is_none()) return "";
  return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}

/// A rule over all frames, named field by field (the bin and guarantee keep their defaults).
monitors::RejectRule Rule(std::string monitor, double max_badness, bool reject_if_invalid) {
  monitors::RejectRule r;
  r.monitor = std::move(monitor);
  r.max_badness = max_badness;
  r.reject_if_invalid = reject_if_invalid;
  return r;
}

RejectRulesHandle LoadRules(const std::string& path) {
  base::StatusOr<std::vector<monitors::RejectRule>> rules = [&] {
    py::gil_scoped_release release;
    return monitors::ReadRejectRules(path);
  }();
  return RejectRulesHandle{ValueOrThrow(std::move(rules)), path};
}

py::dict RuleDict(const monitors::RejectRule& r) {
  py::dict d;
  d["monitor"] = r.monitor;
  d["max_badness"] = r.max_badness;
  d["reject_if_invalid"] = r.reject_if_invalid;
  d["bin"] = r.bin.Describe();
  d["guarantee"] = r.guarantee;
  return d;
}

SuiteArgs SuiteArgsFrom(const py::handle& monitors_obj, std::shared_ptr<const body::BodyModel> body_model,
                        const py::handle& atom, const py::handle& seg_masks, const std::string& seg_mask_space,
                        const py::handle& seg_model, const py::handle& reject, int time_history,
                        const std::string& time_shape_average, int crop_size, const py::handle& expected_image_size,
                        const std::string& domain, const std::string& precision, const py::handle& ema,
                        int feature_levels) {
  SuiteArgs a;
  a.domain = domain;
  a.precision = precision;
  a.monitors = StringListArg(monitors_obj, "monitors");
  a.body_model = std::move(body_model);
  // atom: "FILE", "NAME=FILE", a list of those, or {name: file}.
  if (py::isinstance<py::dict>(atom)) {
    for (const auto& item : atom.cast<py::dict>()) {
      a.atoms.push_back({item.first.cast<std::string>(), OptionalPath(item.second)});
    }
  } else if (py::isinstance<py::str>(atom) || py::hasattr(atom, "__fspath__")) {
    a.atoms.push_back(ValueOrThrow(monitors::ParseAtomSpec(OptionalPath(atom))));
  } else if (!atom.is_none()) {
    for (const std::string& f : StringListArg(atom, "atom")) a.atoms.push_back(ValueOrThrow(monitors::ParseAtomSpec(f)));
  }
  // ema: "NAME", "NAME=ALPHA", a list of those, or {name: alpha}.
  if (py::isinstance<py::dict>(ema)) {
    for (const auto& item : ema.cast<py::dict>()) {
      a.ema.push_back({item.first.cast<std::string>(), item.second.cast<double>()});
    }
  } else if (!ema.is_none()) {
    for (const std::string& e : StringListArg(ema, "ema")) a.ema.push_back(ValueOrThrow(monitors::ParseEmaSpec(e)));
  }
  a.seg_masks = OptionalPath(seg_masks);
  a.seg_mask_space = seg_mask_space;
  a.seg_model = OptionalPath(seg_model);
  // reject: a RULES.json path (what `score --reject` reads), a RejectRules, {name: max_badness} or
  // [(name, max_badness[, reject_if_invalid]), ...].
  if (py::isinstance<RejectRulesHandle>(reject)) {
    a.reject = reject.cast<const RejectRulesHandle&>().rules;
  } else if (py::isinstance<py::str>(reject) || py::hasattr(reject, "__fspath__")) {
    a.reject = LoadRules(OptionalPath(reject)).rules;
  } else if (py::isinstance<py::dict>(reject)) {
    for (const auto& item : reject.cast<py::dict>()) {
      a.reject.push_back(Rule(item.first.cast<std::string>(), item.second.cast<double>(), true));
    }
  } else if (!reject.is_none()) {
    for (const py::handle rule : reject) {
      const py::tuple t = py::reinterpret_borrow<py::object>(rule).cast<py::tuple>();
      if (t.size() < 2 || t.size() > 3) {
        ThrowInvalidArgument("reject: expected {name: max_badness} or (name, max_badness[, reject_if_invalid]) "
                             "tuples, found a tuple of " + std::to_string(t.size()));
      }
      a.reject.push_back(Rule(t[0].cast<std::string>(), t[1].cast<double>(), t.size() == 3 ? t[2].cast<bool>() : true));
    }
  }
  a.feature_orb_levels = feature_levels;
  a.time_history = time_history;
  a.time_shape_average = time_shape_average;
  a.crop_size = crop_size;
  if (!expected_image_size.is_none()) {
    const auto wh = expected_image_size.cast<std::pair<int, int>>();
    a.expected_image_size = cv::Size(wh.first, wh.second);
  }
  return a;
}

// ---- one frame --------------------------------------------------------------------------------------------------

/// Fills `frame` from Python arguments; `keep` holds the image array the frame's cv::Mat views.
void FrameArgs(const monitors::MonitorSuite& suite, const py::handle& image, const py::handle& center,
               const py::handle& scale, const py::handle& pred_vertices, const py::handle& pred_camera,
               const py::handle& pred_betas, int64_t person_id, const py::handle& pred_rotmat, double timestamp_s,
               const py::handle& pred_features, monitors::Frame* frame, py::array* keep) {
  frame->image = image.is_none() ? cv::Mat() : ImageArg(image, "image", keep);
  frame->crop = CropArg(center, scale);
  const int64_t V = suite.preparer().body_model().num_vertices();
  FloatArray v = FloatArg(pred_vertices, "pred_vertices", {V, 3}, "VC");
  frame->pred_vertices = Eigen::Map<const geometry::Points3f>(v.data(), V, 3);
  frame->pred_camera = CameraArg(pred_camera, "pred_camera");
  if (!pred_betas.is_none()) {
    FloatArray b = FloatArg(pred_betas, "pred_betas", {-1}, "B");
    frame->pred_betas = std::vector<float>(b.data(), b.data() + b.size());
  } else {
    frame->pred_betas.reset();
  }
  if (!pred_rotmat.is_none()) {
    FloatArray r = FloatArg(pred_rotmat, "pred_rotmat", {24, 3, 3});
    body::RotationSet rs;
    for (int j = 0; j < 24; ++j) {
      for (int e = 0; e < 9; ++e) rs[static_cast<size_t>(j)](e / 3, e % 3) = r.data()[j * 9 + e];
    }
    frame->pred_rotmat = rs;
  } else {
    frame->pred_rotmat.reset();
  }
  if (!pred_features.is_none()) {
    FloatArray f = FloatArg(pred_features, "pred_features", {-1}, "F");
    frame->pred_features = std::vector<float>(f.data(), f.data() + f.size());
  } else {
    frame->pred_features.reset();
  }
  frame->person_id = person_id;
  frame->timestamp_s = timestamp_s;
}

StreamStateHandle* StateArg(const py::handle& state, const char* name) {
  if (state.is_none()) return nullptr;
  if (!py::isinstance<StreamStateHandle>(state)) {
    ThrowInvalidArgument(std::string(name) + ": expected a posewatch.StreamState or None, found " + Describe(state));
  }
  return &state.cast<StreamStateHandle&>();
}

monitors::FrameVerdict EvaluateLocked(const monitors::MonitorSuite& suite, const monitors::Frame& frame,
                                      StreamStateHandle* state) {
  if (state == nullptr) return suite.Evaluate(frame, nullptr);
  std::lock_guard<std::mutex> lock(state->mutex);  // a StreamState is not thread-safe; frames of a stream serialise
  return suite.Evaluate(frame, &state->state);
}

monitors::FrameVerdict Evaluate(const SuiteHandle& self, const py::handle& image, const py::handle& center,
                                const py::handle& scale, const py::handle& pred_vertices, const py::handle& pred_camera,
                                const py::handle& pred_betas, int64_t person_id, const py::handle& state,
                                const py::handle& pred_rotmat, double timestamp_s, const py::handle& pred_features) {
  monitors::Frame frame;
  py::array keep;
  FrameArgs(*self.suite, image, center, scale, pred_vertices, pred_camera, pred_betas, person_id, pred_rotmat,
            timestamp_s, pred_features, &frame, &keep);
  StreamStateHandle* s = StateArg(state, "state");
  py::gil_scoped_release release;
  return EvaluateLocked(*self.suite, frame, s);
}

/// The per-person arrays of evaluate_batch / evaluate_image, checked once: pred_vertices [N,V,3] sets N, then
/// centers [N,2], scales [N], pred_cameras [N,3], pred_betas [N,B] or None, person_ids [N] or None.
struct PeopleArgs {
  PeopleArgs(const monitors::MonitorSuite& suite, const py::handle& centers, const py::handle& scales,
             const py::handle& pred_vertices, const py::handle& pred_cameras, const py::handle& pred_betas,
             const py::handle& person_ids)
      : V(suite.preparer().body_model().num_vertices()),
        verts(FloatArg(pred_vertices, "pred_vertices", {-1, V, 3}, "NVC")),
        n(verts.shape(0)),
        c(DoubleArg(centers, "centers", {n, 2})),
        sc(DoubleArg(scales, "scales", {n})),
        cams(DoubleArg(pred_cameras, "pred_cameras", {n, 3})),
        has_betas(!pred_betas.is_none()),
        has_ids(!person_ids.is_none()) {
    if (has_betas) betas = FloatArg(pred_betas, "pred_betas", {n, -1}, "NB");
    if (has_ids) ids = IntArg(person_ids, "person_ids", {n});
  }
  /// Person i's box, mesh, camera, betas and id into `f` (the image and the rest are the caller's).
  void Fill(int64_t i, monitors::Frame* f) const {
    f->crop.center_px = Eigen::Vector2d(c.data()[2 * i], c.data()[2 * i + 1]);
    f->crop.scale = sc.data()[i];
    f->pred_vertices = Eigen::Map<const geometry::Points3f>(verts.data() + i * V * 3, V, 3);
    f->pred_camera = {cams.data()[3 * i], cams.data()[3 * i + 1], cams.data()[3 * i + 2]};
    if (has_betas) {
      const int64_t k = betas.shape(1);
      f->pred_betas = std::vector<float>(betas.data() + i * k, betas.data() + (i + 1) * k);
    }
    f->person_id = has_ids ? ids.data()[i] : -1;
  }

  int64_t V;
  FloatArray verts;
  int64_t n;
  DoubleArray c, sc, cams;
  bool has_betas, has_ids;
  FloatArray betas;
  Int64Array ids;
};

/// states: N StreamState objects (or None entries), or None for all; `unit` names what one of N is in messages.
std::vector<StreamStateHandle*> StatesArg(const py::handle& states, int64_t n, const char* unit) {
  std::vector<StreamStateHandle*> out(static_cast<size_t>(n), nullptr);
  if (states.is_none()) return out;
  py::list sl = AsList(states);
  if (static_cast<int64_t>(sl.size()) != n) {
    ThrowInvalidArgument("states: expected " + std::to_string(n) + " StreamState objects (one per " + unit +
                         "; None = stateless), found " + std::to_string(sl.size()));
  }
  for (int64_t i = 0; i < n; ++i) {
    const std::string name = "states[" + std::to_string(i) + "]";
    out[static_cast<size_t>(i)] = StateArg(sl[static_cast<size_t>(i)], name.c_str());
  }
  return out;
}

std::vector<monitors::FrameVerdict> EvaluateBatch(const SuiteHandle& self, const py::handle& images,
                                                  const py::handle& centers, const py::handle& scales,
                                                  const py::handle& pred_vertices, const py::handle& pred_cameras,
                                                  const py::handle& pred_betas, const py::handle& person_ids,
                                                  const py::handle& states, int threads) {
  const PeopleArgs people(*self.suite, centers, scales, pred_vertices, pred_cameras, pred_betas, person_ids);
  const int64_t n = people.n;
  // images: a sequence of N images (or None), or one [N,H,W,C] array.
  py::list image_list = AsList(images);
  if (static_cast<int64_t>(image_list.size()) != n) {
    ThrowInvalidArgument("images: expected " + std::to_string(n) + " images (one per frame of pred_vertices), found " +
                         std::to_string(image_list.size()));
  }
  const std::vector<StreamStateHandle*> state_ptrs = StatesArg(states, n, "frame");
  std::vector<monitors::Frame> frames(static_cast<size_t>(n));
  std::vector<py::array> keep(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    monitors::Frame& f = frames[static_cast<size_t>(i)];
    const py::handle img = image_list[static_cast<size_t>(i)];
    const std::string name = "images[" + std::to_string(i) + "]";
    f.image = img.is_none() ? cv::Mat() : ImageArg(img, name.c_str(), &keep[static_cast<size_t>(i)]);
    people.Fill(i, &f);
  }
  // Frames sharing a StreamState run in batch order on one thread; distinct streams in parallel.
  std::vector<std::vector<int64_t>> groups;
  std::map<StreamStateHandle*, size_t> group_of;
  for (int64_t i = 0; i < n; ++i) {
    StreamStateHandle* s = state_ptrs[static_cast<size_t>(i)];
    if (s == nullptr) {
      groups.push_back({i});
      continue;
    }
    auto [it, inserted] = group_of.emplace(s, groups.size());
    if (inserted) groups.emplace_back();
    groups[it->second].push_back(i);
  }
  std::vector<monitors::FrameVerdict> out(static_cast<size_t>(n));
  {
    py::gil_scoped_release release;
    base::ParallelFor(
        static_cast<int64_t>(groups.size()),
        [&](int64_t g) {
          for (int64_t i : groups[static_cast<size_t>(g)]) {
            out[static_cast<size_t>(i)] =
                EvaluateLocked(*self.suite, frames[static_cast<size_t>(i)], state_ptrs[static_cast<size_t>(i)]);
          }
        },
        threads);
  }
  return out;
}

/// The persons of one image through MonitorSuite::EvaluateBatch, as `watch` judges a frame: batched monitors (ATOM,
/// the probes) run once over all of them, the others person by person in parallel.
std::vector<monitors::FrameVerdict> EvaluateImage(const SuiteHandle& self, const py::handle& image,
                                                  const py::handle& centers, const py::handle& scales,
                                                  const py::handle& pred_vertices, const py::handle& pred_cameras,
                                                  const py::handle& pred_betas, const py::handle& person_ids,
                                                  const py::handle& states, const py::handle& pred_rotmats,
                                                  const py::handle& pred_features, double timestamp_s, int threads) {
  const PeopleArgs people(*self.suite, centers, scales, pred_vertices, pred_cameras, pred_betas, person_ids);
  const int64_t n = people.n;
  FloatArray rotmats, features;
  if (!pred_rotmats.is_none()) rotmats = FloatArg(pred_rotmats, "pred_rotmats", {n, 24, 3, 3});
  if (!pred_features.is_none()) features = FloatArg(pred_features, "pred_features", {n, -1}, "NF");
  const std::vector<StreamStateHandle*> handles = StatesArg(states, n, "person");
  py::array keep;
  const cv::Mat img = image.is_none() ? cv::Mat() : ImageArg(image, "image", &keep);
  std::vector<monitors::Frame> frames(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    monitors::Frame& f = frames[static_cast<size_t>(i)];
    f.image = img;
    people.Fill(i, &f);
    if (!pred_rotmats.is_none()) {
      body::RotationSet rs;
      const float* r = rotmats.data() + i * 24 * 9;
      for (int j = 0; j < 24; ++j) {
        for (int e = 0; e < 9; ++e) rs[static_cast<size_t>(j)](e / 3, e % 3) = r[j * 9 + e];
      }
      f.pred_rotmat = rs;
    }
    if (!pred_features.is_none()) {
      const int64_t k = features.shape(1);
      f.pred_features = std::vector<float>(features.data() + i * k, features.data() + (i + 1) * k);
    }
    f.timestamp_s = timestamp_s;
  }
  // Each distinct stream is locked for the call (in address order, so that two calls never wait on each other).
  std::vector<StreamStateHandle*> distinct;
  for (StreamStateHandle* h : handles) {
    if (h != nullptr && std::find(distinct.begin(), distinct.end(), h) == distinct.end()) distinct.push_back(h);
  }
  std::sort(distinct.begin(), distinct.end());
  std::vector<monitors::StreamState*> state_ptrs(static_cast<size_t>(n), nullptr);
  for (int64_t i = 0; i < n; ++i) {
    if (handles[static_cast<size_t>(i)] != nullptr) state_ptrs[static_cast<size_t>(i)] = &handles[static_cast<size_t>(i)]->state;
  }
  py::gil_scoped_release release;
  std::vector<std::unique_lock<std::mutex>> locks;
  for (StreamStateHandle* h : distinct) locks.emplace_back(h->mutex);
  return self.suite->EvaluateBatch(frames, state_ptrs, nullptr, threads);
}

// ---- score tables -----------------------------------------------------------------------------------------------

py::dict PredictedDict(const monitors::PredictedLosses& p) {
  py::dict d;
  d["mask_iou"] = p.mask_iou;
  d["mpjpe_mm"] = p.mpjpe_mm;
  d["rec_mm"] = p.rec_mm;
  d["shape_mm"] = p.shape_mm;
  return d;
}

ScoreTableHandle MakeScoreTable(pipeline::ScoreTable table) {
  ScoreTableHandle h;
  const size_t n = table.rows.size();
  std::vector<int64_t> index(n);
  for (size_t i = 0; i < n; ++i) index[i] = table.rows[i].index;
  h.columns.push_back("index");
  h.arrays[py::str("index")] = OwningVector(std::move(index));
  for (size_t k = 0; k < table.monitors.size(); ++k) {
    const std::string& m = table.monitors[k];
    std::vector<double> badness(n), ms(n), iou(n), mpjpe(n), rec(n), shape(n);
    std::vector<uint8_t> valid(n);
    for (size_t i = 0; i < n; ++i) {
      const monitors::MonitorOutput& o = table.rows[i].outputs[k];
      badness[i] = o.badness;
      valid[i] = o.valid ? 1 : 0;
      ms[i] = o.time_ms;
      iou[i] = o.predicted.mask_iou;
      mpjpe[i] = o.predicted.mpjpe_mm;
      rec[i] = o.predicted.rec_mm;
      shape[i] = o.predicted.shape_mm;
    }
    auto add = [&](const std::string& suffix, py::array a) {
      h.columns.push_back(m + suffix);
      h.arrays[py::str(m + suffix)] = std::move(a);
    };
    add("_badness", OwningVector(std::move(badness)));
    add("_valid", OwningVector(std::move(valid)));
    add("_ms", OwningVector(std::move(ms)));
    add("_pred_mask_iou", OwningVector(std::move(iou)));
    add("_pred_mpjpe_mm", OwningVector(std::move(mpjpe)));
    add("_pred_rec_mm", OwningVector(std::move(rec)));
    add("_pred_shape_mm", OwningVector(std::move(shape)));
  }
  if (table.has_decisions) {  // the CLI's decision, decision_reason columns (score --reject)
    py::list decision, reason;
    for (const auto& row : table.rows) {
      decision.append(std::string(monitors::ToString(row.decision)));
      reason.append(row.decision_reason);
    }
    h.columns.push_back("decision");
    h.arrays[py::str("decision")] = decision;
    h.columns.push_back("decision_reason");
    h.arrays[py::str("decision_reason")] = reason;
  }
  h.table = std::make_shared<const pipeline::ScoreTable>(std::move(table));
  return h;
}

ScoreTableHandle Score(const py::handle& dataset_obj, const py::handle& suite_obj, const py::handle& monitors_obj,
                       const py::handle& atom, const py::handle& seg_masks, const std::string& seg_mask_space,
                       const py::handle& seg_model, int time_history, const std::string& time_shape_average,
                       int threads, bool check_images, const py::handle& out, const py::handle& reject,
                       const std::string& domain, const std::string& precision, const py::handle& ema,
                       int feature_levels) {
  DatasetHandle ds = py::isinstance<DatasetHandle>(dataset_obj) ? dataset_obj.cast<DatasetHandle>()
                                                                 : OpenDataset(dataset_obj, py::kwargs());
  std::shared_ptr<const monitors::MonitorSuite> suite;
  if (!suite_obj.is_none()) {
    if (!py::isinstance<SuiteHandle>(suite_obj)) {
      ThrowInvalidArgument("suite: expected a posewatch.MonitorSuite or None, found " + Describe(suite_obj));
    }
    suite = suite_obj.cast<const SuiteHandle&>().suite;
  } else {
    // As `score --domain`: domain-binned rules default to the dataset's domain.
    SuiteArgs a = SuiteArgsFrom(monitors_obj, ds.dataset->body_model_ptr(), atom, seg_masks, seg_mask_space, seg_model,
                                reject, time_history, time_shape_average, geometry::kDefaultCropSize, py::none(),
                                domain.empty() ? ds.dataset->spec().domain : domain, precision, ema,
                                feature_levels);
    base::StatusOr<monitors::MonitorSuite> s = [&] {
      py::gil_scoped_release release;
      return monitors::BuildSuite(a);
    }();
    suite = std::make_shared<const monitors::MonitorSuite>(ValueOrThrow(std::move(s)));
  }
  pipeline::ScoreOptions options;
  options.threads = threads;
  options.check_images = check_images;
  const std::string out_path = OptionalPath(out);
  base::StatusOr<pipeline::ScoreTable> table = [&]() -> base::StatusOr<pipeline::ScoreTable> {
    py::gil_scoped_release release;
    // As the CLI: sequences run in parallel on posewatch's threads; OpenCV does not start its own on top.
    const int workers = threads > 0 ? threads : base::NumThreads();
    const int cv_threads = cv::getNumThreads();
    if (workers > 1) cv::setNumThreads(1);
    base::StatusOr<pipeline::ScoreTable> t = pipeline::ScoreDataset(*ds.dataset, *suite, options);
    if (workers > 1) cv::setNumThreads(cv_threads);
    if (t.ok() && !out_path.empty()) POSEWATCH_RETURN_IF_ERROR(t->WriteCsv(out_path));
    return t;
  }();
  return MakeScoreTable(ValueOrThrow(std::move(table)));
}

}  // namespace

void DeclareMonitors(py::module_& m) {
  py::class_<StreamStateHandle>(m, "StreamState", R"doc(
The memory of one camera stream (TimeM's per-person histories). Keep one per stream and pass it to every
MonitorSuite.evaluate call of that stream, frames in order. Calls with the same state are serialised.
)doc");
  py::class_<monitors::MonitorOutput>(m, "MonitorOutput", "One monitor's judgement of one frame (monitors/monitor.h).");
  py::class_<monitors::FrameVerdict>(m, "FrameVerdict", R"doc(
Everything a MonitorSuite says about one frame: per-monitor badness (higher = worse; NaN when the monitor could
not judge), valid flags and reasons, predicted losses, times, and the accept / reject decision.

    v = suite.evaluate(...)
    v.badness["canny"], v.valid["time"], v.reason["time"], v.predicted["seg"]["mask_iou"]
    v.decision            # "no_threshold", "accept" or "reject";  v.rejected, v.decision_reason
)doc");
  py::class_<SuiteHandle>(m, "MonitorSuite", R"doc(
All monitors of one configuration, created once and shared (monitors/suite.h). The arguments are those of
`posewatch score`: monitors (names or "feature,canny,time"), body_model (None = built-in), atom (FILE, NAME=FILE,
a list of them or {name: file}; LibTorch builds), seg_masks / seg_mask_space / seg_model for "seg",
reject ({name: max_badness} or (name, max_badness[, reject_if_invalid]) tuples), time_history,
time_shape_average, crop_size, expected_image_size (W, H).

    suite = posewatch.MonitorSuite(monitors=["feature", "canny", "time"], reject={"canny": 0.8})
    state = posewatch.StreamState()
    v = suite.evaluate(image_bgr, center, scale, pred_vertices, pred_camera, pred_betas, person_id, state)
)doc");
  py::class_<RejectRulesHandle>(m, "RejectRules", R"doc(
Reject rules from a RULES.json (`posewatch calibrate` writes it, `score --reject` reads it):
    rules = posewatch.RejectRules.load("rules.json")
    suite = posewatch.MonitorSuite(monitors=["canny"], atom="probe.pt", reject=rules, domain="street")
Each verdict's decision is then the one `posewatch score --reject rules.json` writes for that frame.)doc");
  py::class_<ScoreTableHandle>(m, "ScoreTable", R"doc(
The per-sample outputs of score(): a read-only mapping from the CSV column names of `posewatch score`
('index', then per monitor m: m_badness, m_valid, m_ms, m_pred_mask_iou, m_pred_mpjpe_mm, m_pred_rec_mm,
m_pred_shape_mm) to [N] numpy arrays, in dataset index order. write_csv(path) writes the CLI's file.
)doc");
}

void DefineMonitors(py::module_& m) {
  py::reinterpret_borrow<py::class_<StreamStateHandle>>(m.attr("StreamState"))
      .def(py::init<>())
      .def("reset", [](StreamStateHandle& s) {
        py::gil_scoped_release release;
        std::lock_guard<std::mutex> lock(s.mutex);
        s.state.Reset();
      }, "Forgets every person (a new stream).");

  py::reinterpret_borrow<py::class_<monitors::MonitorOutput>>(m.attr("MonitorOutput"))
      .def_readonly("monitor", &monitors::MonitorOutput::monitor)
      .def_readonly("badness", &monitors::MonitorOutput::badness, "Higher = worse; NaN when not valid.")
      .def_readonly("score", &monitors::MonitorOutput::score, "The paper's raw score (e.g. CannyM overlap).")
      .def_readonly("valid", &monitors::MonitorOutput::valid)
      .def_readonly("reason", &monitors::MonitorOutput::reason, "Why not valid ('' when valid).")
      .def_readonly("time_ms", &monitors::MonitorOutput::time_ms)
      .def_property_readonly("predicted", [](const monitors::MonitorOutput& o) { return PredictedDict(o.predicted); },
                             "Predicted losses: mask_iou, mpjpe_mm, rec_mm, shape_mm (NaN = not predicted).")
      .def("__repr__", [](const monitors::MonitorOutput& o) {
        return "<MonitorOutput " + o.monitor + ": " + (o.valid ? "badness " + std::to_string(o.badness)
                                                               : "invalid (" + o.reason + ")") + ">";
      });

  using monitors::FrameVerdict;
  auto per_monitor = [](auto get) {
    return [get](const FrameVerdict& v) {
      py::dict d;
      for (const monitors::MonitorOutput& o : v.outputs) d[py::str(o.monitor)] = get(o);
      return d;
    };
  };
  py::reinterpret_borrow<py::class_<FrameVerdict>>(m.attr("FrameVerdict"))
      .def_readonly("outputs", &FrameVerdict::outputs, "One MonitorOutput per monitor, in suite order.")
      .def_property_readonly("monitors", [](const FrameVerdict& v) {
        std::vector<std::string> names;
        for (const auto& o : v.outputs) names.push_back(o.monitor);
        return names;
      })
      .def_property_readonly("badness", per_monitor([](const monitors::MonitorOutput& o) { return o.badness; }))
      .def_property_readonly("valid", per_monitor([](const monitors::MonitorOutput& o) { return o.valid; }))
      .def_property_readonly("reason", per_monitor([](const monitors::MonitorOutput& o) { return o.reason; }))
      .def_property_readonly("score", per_monitor([](const monitors::MonitorOutput& o) { return o.score; }))
      .def_property_readonly("times_ms", per_monitor([](const monitors::MonitorOutput& o) { return o.time_ms; }))
      .def_property_readonly("predicted",
                             per_monitor([](const monitors::MonitorOutput& o) { return PredictedDict(o.predicted); }))
      .def_readonly("frame_valid", &FrameVerdict::frame_valid, "The shared preparation's checks all passed.")
      .def_readonly("frame_reason", &FrameVerdict::frame_reason)
      .def_readonly("prepare_ms", &FrameVerdict::prepare_ms)
      .def_readonly("total_ms", &FrameVerdict::total_ms, "Preparation plus all monitors, wall time.")
      .def_property_readonly("decision", [](const FrameVerdict& v) { return std::string(monitors::ToString(v.decision)); })
      .def_property_readonly("rejected", [](const FrameVerdict& v) { return v.decision == monitors::Decision::kReject; })
      .def_readonly("decision_reason", &FrameVerdict::decision_reason)
      .def("__getitem__", [](const FrameVerdict& v, const std::string& name) {
        const monitors::MonitorOutput* o = v.Find(name);
        if (o == nullptr) throw py::key_error("no monitor '" + name + "' in this verdict");
        return *o;
      })
      .def("__repr__", [](const FrameVerdict& v) {
        std::string s = "<FrameVerdict " + std::string(monitors::ToString(v.decision));
        for (const auto& o : v.outputs) s += ", " + o.monitor + "=" + (o.valid ? std::to_string(o.badness) : "invalid");
        return s + ">";
      });

  py::reinterpret_borrow<py::class_<SuiteHandle>>(m.attr("MonitorSuite"))
      .def(py::init([](const py::handle& monitors_obj, const py::handle& body_model, const py::handle& atom,
                       const py::handle& seg_masks, const std::string& seg_mask_space, const py::handle& seg_model,
                       const py::handle& reject, int time_history, const std::string& time_shape_average,
                       int crop_size, const py::handle& expected_image_size, const std::string& domain,
                       const std::string& precision, const py::handle& ema, int feature_levels) {
             SuiteArgs a = SuiteArgsFrom(monitors_obj, BodyModelArg(body_model), atom, seg_masks, seg_mask_space,
                                         seg_model, reject, time_history, time_shape_average, crop_size,
                                         expected_image_size, domain, precision, ema, feature_levels);
             base::StatusOr<monitors::MonitorSuite> s = [&] {
               py::gil_scoped_release release;
               return monitors::BuildSuite(a);
             }();
             return SuiteHandle{std::make_shared<const monitors::MonitorSuite>(ValueOrThrow(std::move(s)))};
           }),
           py::arg("monitors") = monitors::SuiteSpec{}.monitors,
           py::arg("body_model") = py::none(), py::arg("atom") = py::none(), py::arg("seg_masks") = py::none(),
           py::arg("seg_mask_space") = monitors::SuiteSpec{}.seg_mask_space, py::arg("seg_model") = py::none(),
           py::arg("reject") = py::none(), py::arg("time_history") = monitors::SuiteSpec{}.time_history,
           py::arg("time_shape_average") = monitors::SuiteSpec{}.time_shape_average,
           py::arg("crop_size") = monitors::SuiteSpec{}.crop_size, py::arg("expected_image_size") = py::none(),
           py::arg("domain") = monitors::SuiteSpec{}.domain, py::arg("precision") = monitors::SuiteSpec{}.precision,
           py::arg("ema") = py::none(), py::arg("feature_levels") = monitors::SuiteSpec{}.feature_orb_levels,
           R"doc(A suite configured as `posewatch score` / `watch` configure theirs. reject: a RULES.json path or a
RejectRules (calibrate's rules, as `score --reject`), {monitor: max_badness} or [(monitor, max_badness[,
reject_if_invalid]), ...]; domain: the deployment's domain for rules binned by domain ("studio", "street"; ""
= such rules apply to no frame); precision: the learned monitors' arithmetic, 'fp32', 'bf16' or 'auto' (the
CLI's default); ema: causal per-track averages of atom monitors, as `score --ema` ("NAME", "NAME=ALPHA", a list
of those, or {name: alpha}), each added as the monitor NAME_ema; feature_levels: FeatureM's ORB pyramid levels, as
`score --feature-levels` (fewer: faster; scores and thresholds hold for the level count they came from).)doc")
      .def("evaluate", &Evaluate, py::arg("image"), py::arg("center"), py::arg("scale"), py::arg("pred_vertices"),
           py::arg("pred_camera"), py::arg("pred_betas") = py::none(), py::arg("person_id") = -1,
           py::arg("state") = py::none(), py::kw_only(), py::arg("pred_rotmat") = py::none(),
           py::arg("timestamp") = std::nan(""), py::arg("pred_features") = py::none(),
           R"doc(Runs every monitor on one frame and returns a FrameVerdict (never raises on a bad frame).

image: [H,W,3] uint8 BGR (or [H,W] grey; None = no image: pixel monitors are invalid), viewed without a copy;
center [2], scale: the person's box (GraphCMR/SPIN); pred_vertices [V,3] float (V = the body model's);
pred_camera [3] [s, tx, ty]; pred_betas [B] (TimeM's shape term) or None; person_id: track id (-1 unknown);
state: the stream's StreamState (None: TimeM is invalid); pred_features [F] float: the estimator's internals for a
white-box probe (HmrEstimator.estimate's "pred_features"), or None. Argument errors raise InvalidArgumentError naming
the argument. The GIL is released while the monitors run.)doc")
      .def("evaluate_batch", &EvaluateBatch, py::arg("images"), py::arg("centers"), py::arg("scales"),
           py::arg("pred_vertices"), py::arg("pred_cameras"), py::arg("pred_betas") = py::none(),
           py::arg("person_ids") = py::none(), py::arg("states") = py::none(), py::arg("threads") = 0,
           R"doc(evaluate() on N frames of different streams in parallel: images (N images or None), centers [N,2],
scales [N], pred_vertices [N,V,3], pred_cameras [N,3], pred_betas [N,B] or None, person_ids [N] or None,
states (N StreamState or None). Frames sharing a state run in batch order. Returns N FrameVerdicts.)doc")
      .def("evaluate_image", &EvaluateImage, py::arg("image"), py::arg("centers"), py::arg("scales"),
           py::arg("pred_vertices"), py::arg("pred_cameras"), py::arg("pred_betas") = py::none(),
           py::arg("person_ids") = py::none(), py::arg("states") = py::none(), py::kw_only(),
           py::arg("pred_rotmats") = py::none(), py::arg("pred_features") = py::none(),
           py::arg("timestamp") = std::nan(""), py::arg("threads") = 0,
           R"doc(The N persons of one image at once, as `posewatch watch` judges a video frame: image [H,W,3]
uint8 BGR (or None), centers [N,2], scales [N], pred_vertices [N,V,3], pred_cameras [N,3], pred_betas [N,B],
person_ids [N] and states (one StreamState per person, e.g. per track) or None, pred_rotmats [N,24,3,3] and
pred_features [N,F] (the probes' inputs) or None. Batched monitors (ATOM, the probes) run one pass over all N;
the others run person by person in parallel. Returns N FrameVerdicts, equal to evaluate() on each person in
order (the batched networks to float rounding). The GIL is released.)doc")
      .def_property_readonly("monitor_names", [](const SuiteHandle& s) { return s.suite->monitor_names(); })
      .def_property_readonly("body_model", [](const SuiteHandle& s) { return BodyModelHandle{s.suite->options().body_model}; })
      .def("__repr__", [](const SuiteHandle& s) {
        std::string names;
        for (const auto& n : s.suite->monitor_names()) names += (names.empty() ? "" : ", ") + n;
        return "<posewatch.MonitorSuite [" + names + "]>";
      });

  py::reinterpret_borrow<py::class_<RejectRulesHandle>>(m.attr("RejectRules"))
      .def_static("load", [](const py::handle& path) { return LoadRules(OptionalPath(path)); }, py::arg("path"),
                  "Reads a rules file as `score --reject` does. Raises NotFoundError (missing file), "
                  "InvalidArgumentError naming the JSON path, expected and found value (another schema, a bad "
                  "rule), StatusError (DATA_LOSS: not JSON or nested too deeply; OUT_OF_RANGE: over 4 MiB).")
      .def_property_readonly("rules", [](const RejectRulesHandle& r) {
        py::list out;
        for (const auto& rule : r.rules) out.append(RuleDict(rule));
        return out;
      }, "The rules as dicts: monitor, max_badness, reject_if_invalid, bin (in words), guarantee.")
      .def_property_readonly("path", [](const RejectRulesHandle& r) { return r.path; })
      .def("__len__", [](const RejectRulesHandle& r) { return r.rules.size(); })
      .def("__repr__", [](const RejectRulesHandle& r) {
        return "<posewatch.RejectRules " + std::to_string(r.rules.size()) + " rule(s) from " + r.path + ">";
      });

  py::reinterpret_borrow<py::class_<ScoreTableHandle>>(m.attr("ScoreTable"))
      .def("__getitem__", [](const ScoreTableHandle& t, const std::string& key) -> py::object {
        if (!t.arrays.contains(key)) throw py::key_error("no column '" + key + "' in this score table");
        return t.arrays[py::str(key)];
      })
      .def("__contains__", [](const ScoreTableHandle& t, const std::string& key) { return t.arrays.contains(key); })
      .def("__len__", [](const ScoreTableHandle& t) { return t.columns.size(); })
      .def("__iter__", [](const ScoreTableHandle& t) { return py::iter(py::cast(t.columns)); })
      .def("keys", [](const ScoreTableHandle& t) { return t.columns; })
      .def("items", [](const ScoreTableHandle& t) {
        py::list l;
        for (const auto& c : t.columns) l.append(py::make_tuple(c, t.arrays[py::str(c)]));
        return l;
      })
      .def("to_dict", [](const ScoreTableHandle& t) { return py::dict(t.arrays); }, "A dict of the columns.")
      .def_property_readonly("monitors", [](const ScoreTableHandle& t) { return t.table->monitors; })
      .def_property_readonly("num_samples", [](const ScoreTableHandle& t) { return t.table->rows.size(); })
      .def_property_readonly("frame_reasons", [](const ScoreTableHandle& t) {
        std::vector<std::string> r;
        for (const auto& row : t.table->rows) r.push_back(row.frame_reason);
        return r;
      }, "Per sample, the preparation's reason ('' when the frame was fully valid).")
      .def("invalid_summary", [](const ScoreTableHandle& t) { return t.table->InvalidSummary(); })
      .def("write_csv", [](const ScoreTableHandle& t, const py::handle& path) {
        const std::string p = OptionalPath(path);
        py::gil_scoped_release release;
        ThrowIfError(t.table->WriteCsv(p));
      }, py::arg("path"), "Writes the CSV `posewatch score --out` writes (atomically).")
      .def("__repr__", [](const ScoreTableHandle& t) {
        return "<posewatch.ScoreTable " + std::to_string(t.table->rows.size()) + " samples x " +
               std::to_string(t.table->monitors.size()) + " monitors>";
      });

  m.def("score", &Score, py::arg("dataset"), py::arg("suite") = py::none(), py::kw_only(),
        py::arg("monitors") = monitors::SuiteSpec{}.monitors, py::arg("atom") = py::none(),
        py::arg("seg_masks") = py::none(), py::arg("seg_mask_space") = monitors::SuiteSpec{}.seg_mask_space,
        py::arg("seg_model") = py::none(), py::arg("time_history") = monitors::SuiteSpec{}.time_history,
        py::arg("time_shape_average") = monitors::SuiteSpec{}.time_shape_average, py::arg("threads") = 0,
        py::arg("check_images") = true, py::arg("out") = py::none(), py::arg("reject") = py::none(),
        py::arg("domain") = monitors::SuiteSpec{}.domain, py::arg("precision") = monitors::SuiteSpec{}.precision,
        py::arg("ema") = py::none(), py::arg("feature_levels") = monitors::SuiteSpec{}.feature_orb_levels,
        R"doc(Runs the monitors over every sample of a dataset, as `posewatch score` (sequences in parallel,
the frames of a sequence in order so TimeM sees time). dataset: a Dataset or a path. Either a MonitorSuite or
the suite arguments of the CLI (monitors, atom, seg_masks, reject = a RULES.json path or RejectRules, domain,
ema, ...; the dataset's body model). out: also write the CLI's CSV there. Returns a ScoreTable. The GIL is released.)doc");

  // Benchmark support (bench/python_evaluate_bench.py): the same frame evaluated n times in a C++ loop.
  m.def("_time_cpp_evaluate",
        [](const SuiteHandle& self, const py::handle& image, const py::handle& center, const py::handle& scale,
           const py::handle& pred_vertices, const py::handle& pred_camera, const py::handle& pred_betas,
           int64_t person_id, StreamStateHandle& state, int n) {
          monitors::Frame frame;
          py::array keep;
          FrameArgs(*self.suite, image, center, scale, pred_vertices, pred_camera, pred_betas, person_id, py::none(),
                    std::nan(""), py::none(), &frame, &keep);
          py::gil_scoped_release release;
          std::lock_guard<std::mutex> lock(state.mutex);
          const auto t0 = std::chrono::steady_clock::now();
          for (int i = 0; i < n; ++i) {
            monitors::FrameVerdict v = self.suite->Evaluate(frame, &state.state);
            (void)v;
          }
          return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        },
        "Internal: seconds for n MonitorSuite::Evaluate calls on one frame, from C++ (no Python per call).");
}

}  // namespace posewatch::python
