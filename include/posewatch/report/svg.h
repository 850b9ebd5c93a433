// posewatch/report/svg.h — a tiny SVG plotting library: scatter, line and histogram plots with nice axes.
//
// Every function returns one standalone <svg> element (UTF-8 text) that can be written to a .svg file or
// inlined into HTML. No ids, scripts or external references are emitted, so several plots can share one page.
// Text (titles, labels, legends) is XML-escaped. Non-finite data values are skipped; values outside an explicit
// axis range are dropped (scatter, histogram) or clamped to the frame (lines). Output is deterministic.
//
//   report::ScatterOptions so;
//   so.plot.title = "ATOM on studio";  so.plot.x.label = "true MPJPE (mm)";  so.plot.y.label = "predicted (mm)";
//   so.identity_line = true;
//   POSEWATCH_ASSIGN_OR_RETURN(std::string svg, report::ScatterSvg(true_mpjpe, predicted_mpjpe, so));
//
//   std::vector<report::LineSeries> s = {{"ATOM", cov, risk}, {"oracle", cov, oracle_risk, "", true}};
//   POSEWATCH_ASSIGN_OR_RETURN(std::string rc, report::LinePlotSvg(s, {}));
//
// Thread-safety: pure functions.
#pragma once

#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::report {

inline constexpr double kAuto = std::numeric_limits<double>::quiet_NaN();

/// Escapes & < > " ' for XML/HTML text and attribute values.
std::string EscapeXml(std::string_view text);

/// Axis ticks at "nice" steps (1, 2 or 5 × 10^k) covering [lo, hi].
struct Ticks {
  double lo = 0.0;    ///< first tick (<= the data minimum)
  double hi = 1.0;    ///< last tick (>= the data maximum)
  double step = 0.1;
  std::vector<double> values;  ///< lo, lo + step, ..., hi
};

/// About `target_count` (>= 2) nice ticks covering [lo, hi] (Heckbert's "nice numbers"). lo > hi is swapped;
/// lo == hi is widened to a unit-sized range around the value; non-finite input gives [0, 1].
Ticks NiceTicks(double lo, double hi, int target_count = 5);

/// A tick label with just enough decimals for `step` ("0.25", "150", "1e+06" for huge values).
std::string FormatTick(double value, double step);

/// The i-th colour of the default palette (cycles), "#rrggbb".
std::string PaletteColor(int index);

struct AxisOptions {
  std::string label;
  /// Range of the axis in data units; kAuto (NaN) = from the data, extended to nice ticks.
  double min = kAuto;
  double max = kAuto;
};

struct PlotOptions {
  std::string title;
  AxisOptions x;
  AxisOptions y;
  /// Size of the drawing in CSS pixels. Defaults 480 × 340 (two plots side by side in a report). Valid: [160, 4000].
  int width_px = 480;
  int height_px = 340;

  /// Errors: kInvalidArgument for a size out of range or an axis with min >= max (both given).
  base::Status Validate() const;
};

struct ScatterOptions {
  PlotOptions plot;
  /// Draw the line y = x (predicted vs true). Default false.
  bool identity_line = false;
  /// Point radius in px. Default 2.5. Valid: (0, 20].
  double point_radius_px = 2.5;
  /// Point colour (any CSS colour). Default the first palette colour.
  std::string color = "#1f77b4";
  /// Point opacity, so that dense regions show. Default 0.55. Valid: (0, 1].
  double opacity = 0.55;

  base::Status Validate() const;
};

/// Scatter plot of (x[i], y[i]); one <circle class="pt"> per pair with both values finite and inside the axis
/// ranges. Errors: kInvalidArgument for invalid options or x/y lengths that differ (naming both).
base::StatusOr<std::string> ScatterSvg(const std::vector<double>& x, const std::vector<double>& y,
                                       const ScatterOptions& options);

struct LineSeries {
  std::string label;     ///< legend text ("" = not in the legend)
  std::vector<double> x;
  std::vector<double> y;
  std::string color;     ///< "" = palette colour by series index
  bool dashed = false;   ///< reference curves (oracle, random)
  double width_px = 2.0;
  /// Draw a <circle class="marker"> of this radius (px) at every finite point; 0 = none. Default 0.
  double marker_radius_px = 0.0;
  /// Draw only the markers, no line (operating points). Default false.
  bool markers_only = false;
};

struct LinePlotOptions {
  PlotOptions plot;
  /// Draw a legend for series with a label. Default true.
  bool legend = true;
  /// Put the legend right of the frame (the frame narrows to make room) rather than inside its top-right
  /// corner, so it never hides a curve. Default true.
  bool legend_outside = true;

  base::Status Validate() const;
};

/// Line plot: one <polyline class="series"> per run of consecutive finite points of each series (none for
/// markers_only series), plus the series' markers.
/// Errors: kInvalidArgument for invalid options or a series whose x/y lengths differ (naming the series).
base::StatusOr<std::string> LinePlotSvg(const std::vector<LineSeries>& series, const LinePlotOptions& options);

struct HistogramSeries {
  std::string label;
  std::vector<double> values;
  std::string color;  ///< "" = palette colour by series index
};

struct HistogramOptions {
  PlotOptions plot;
  /// Number of equal-width bins shared by all series. Default 30. Valid: [1, 1000].
  int bins = 30;
  /// Binned range; kAuto = from the finite values of all series. Values outside are not counted.
  double range_min = kAuto;
  double range_max = kAuto;
  /// Plot fractions of each series instead of counts (compares sets of different size, e.g. before/after
  /// rejection). Default false.
  bool density = false;
  bool legend = true;

  base::Status Validate() const;
};

/// Overlaid histograms: one <rect class="bar"> per non-empty bin per series, translucent so overlaps show.
/// Errors: kInvalidArgument for invalid options.
base::StatusOr<std::string> HistogramSvg(const std::vector<HistogramSeries>& series, const HistogramOptions& options);

}  // namespace posewatch::report
