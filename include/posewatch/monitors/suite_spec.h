// posewatch/monitors/suite_spec.h — a MonitorSuite described by names and files, as a front end receives it
// (`posewatch score` and `watch` flags, Python's MonitorSuite(...) and score(...)), and the one function that turns
// the description into a suite with every check made once.
//
//   monitors::SuiteSpec spec;
//   spec.monitors = {"feature", "canny", "time", "seg"};
//   spec.atoms = {{"probe", "out/demo/models/probe.pt"}};       // learned monitors through the "atom" factory
//   spec.seg_model = "out/demo/models/segmenter.pt";
//   spec.body_model = dataset.body_model_ptr();
//   POSEWATCH_ASSIGN_OR_RETURN(monitors::MonitorSuite suite, monitors::BuildSuite(spec));
//
// Contract:
//  - Built-in names (IsBuiltinMonitor) are configured by the suite; other names run their registered factory
//    (registry.h); "atom" in `monitors` only says that `atoms` is not empty. Every model of `atoms` goes through
//    the "atom" factory, which reads its kind from the file (the paper's ATOM or a probe) and checks its body
//    model and crop size against `body_model` / `crop_size`; a model whose own name differs from its entry's
//    runs renamed, with a stream memory of its own (RenamedMonitor).
//  - Errors are kInvalidArgument (or the factory's code) and spell the fields as the front end does
//    (`names`: "--atom" on the command line, "atom" in Python), so each front end reports in its own words.
//
// Thread-safety: BuildSuite is safe to call concurrently (the registry serialises).
#pragma once

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/monitors/feature_monitor.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/monitors/segmentation.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/monitors/time_monitor.h"

namespace posewatch::monitors {

/// A learned monitor: the name its columns and rules use, and its model file.
struct AtomSpec {
  std::string name = "atom";
  std::string path;
};

/// A causal per-track average of a learned monitor's prediction (temporal_monitor.h), added as NAME_ema.
struct EmaSpec {
  std::string name;
  /// Smoothing in (0, 1]; NaN = TemporalMonitor's default.
  double alpha = std::numeric_limits<double>::quiet_NaN();
};

/// How the fields are spelt in errors (the front end's flag or argument names).
struct SuiteSpecNames {
  std::string monitors = "monitors";
  std::string atom = "atom";
  std::string atom_usage = "atom=FILE";
  std::string ema = "ema";
  std::string seg_masks = "seg_masks";
  std::string seg_model = "seg_model";
  std::string seg_usage = "seg_masks=PATH or seg_model=FILE";
  std::string reject = "reject";
  /// The command-line spelling (`posewatch score`, `watch`).
  static SuiteSpecNames CommandLine();
};

struct SuiteSpec {
  /// Monitor names. Default: the paper's three classical monitors.
  std::vector<std::string> monitors = {"feature", "canny", "time"};
  std::vector<AtomSpec> atoms;
  std::vector<EmaSpec> ema;
  /// SegIoU's masks: precomputed (a PNG folder or an .npz, in `seg_mask_space`: "original" or "crop"), a model
  /// file of the "model" segmentation factory, or a source built by the caller (`segmentation`, e.g. watch's
  /// background subtraction). At most one; one is required when "seg" is listed.
  std::string seg_masks;
  std::string seg_mask_space = "original";
  std::string seg_model;
  std::shared_ptr<const SegmentationSource> segmentation;
  /// FeatureM's ORB pyramid levels (feature_monitor.h). Default: FeatureMonitor's (8, OpenCV's and the paper's).
  /// Fewer levels make FeatureM faster; a suite's scores and the thresholds calibrated on them hold only for the
  /// level count they were computed with (README "Real video" measures 3 levels against 8).
  int feature_orb_levels = FeatureMonitor::Options{}.orb_levels;
  /// TimeM's options (time_monitor.h): its history and how the shape average is formed.
  int time_history = TimeMonitor::Options{}.history;
  std::string time_shape_average = "paper_half";
  /// Reject rules (reject_rules.h), and the deployment domain of domain-binned rules.
  std::vector<RejectRule> reject;
  std::string domain;
  /// Where the rules came from (a file path; "" = given in code), for the context of errors about them.
  std::string reject_source;
  /// What the frames are: the body model of the outputs, the crop side, the image size the frames must have
  /// (0 x 0 = any).
  std::shared_ptr<const body::BodyModel> body_model;
  int crop_size = geometry::kDefaultCropSize;
  cv::Size expected_image_size = cv::Size(0, 0);
  /// The learned monitors' and segmenter's arithmetic ("fp32", "bf16", "auto") and device ("cpu", "cuda:N").
  std::string precision = "auto";
  std::string device = "cpu";
  SuiteSpecNames names;
};

/// The suite `spec` describes. Errors: kInvalidArgument naming the field (a name listed twice, "atom" without a
/// model, a learned monitor's name already used, an EMA of no running learned monitor, "seg" without masks or
/// with two sources, no monitor at all, a rule of a monitor that does not run), the factories' errors (a model
/// file that cannot be read, another body model) with the entry as context.
base::StatusOr<MonitorSuite> BuildSuite(const SuiteSpec& spec);

/// "FILE" -> {"atom", FILE}; "NAME=FILE" -> {NAME, FILE}. Errors: kInvalidArgument naming `field` and `text`
/// when the file part is empty.
base::StatusOr<AtomSpec> ParseAtomSpec(const std::string& text, const std::string& field = "atom");
/// "NAME" or "NAME=ALPHA". Errors: kInvalidArgument naming `field` and `text` when ALPHA is not a number.
base::StatusOr<EmaSpec> ParseEmaSpec(const std::string& text, const std::string& field = "ema");

}  // namespace posewatch::monitors
