#include "posewatch/report/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace posewatch::report {
namespace {

constexpr double kMarginLeft = 62, kMarginRight = 16, kMarginTop = 32, kMarginBottom = 46;

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

double NiceNumber(double x, bool round) {
  const double exp = std::floor(std::log10(x));
  const double f = x / std::pow(10.0, exp);
  double nf;
  if (round) nf = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
  else nf = f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10;
  return nf * std::pow(10.0, exp);
}

base::Status ValidateAxis(const AxisOptions& a, const char* name) {
  if (!std::isnan(a.min) && !std::isnan(a.max) && !(a.min < a.max)) {
    return base::InvalidArgumentError(std::string("PlotOptions.") + name + ": min must be < max, found min " +
                                      std::to_string(a.min) + ", max " + std::to_string(a.max));
  }
  if (std::isinf(a.min) || std::isinf(a.max)) {
    return base::InvalidArgumentError(std::string("PlotOptions.") + name + ": min/max must be finite or kAuto");
  }
  return base::Status::Ok();
}

// Data range over finite values; {NaN, NaN} when there is none.
struct Range {
  double lo = kAuto, hi = kAuto;
  void Add(double v) {
    if (!std::isfinite(v)) return;
    if (std::isnan(lo) || v < lo) lo = v;
    if (std::isnan(hi) || v > hi) hi = v;
  }
  bool empty() const { return std::isnan(lo); }
};

// The axis actually drawn: the frame range and the ticks inside it.
struct Axis {
  double lo = 0, hi = 1;
  Ticks ticks;
};

Axis MakeAxis(const AxisOptions& o, Range data) {
  Axis a;
  const bool fixed_lo = !std::isnan(o.min), fixed_hi = !std::isnan(o.max);
  double lo = fixed_lo ? o.min : data.lo, hi = fixed_hi ? o.max : data.hi;
  if (std::isnan(lo) && std::isnan(hi)) {
    lo = 0;
    hi = 1;
  } else if (std::isnan(lo)) {
    lo = std::min(hi - 1.0, 0.0);
  } else if (std::isnan(hi)) {
    hi = std::max(lo + 1.0, 0.0);
  }
  a.ticks = NiceTicks(lo, hi, 6);
  a.lo = fixed_lo ? lo : a.ticks.lo;
  a.hi = fixed_hi ? hi : a.ticks.hi;
  if (!(a.lo < a.hi)) a.hi = a.lo + 1;
  std::vector<double> inside;
  for (double t : a.ticks.values) {
    if (t >= a.lo - 1e-9 * (a.hi - a.lo) && t <= a.hi + 1e-9 * (a.hi - a.lo)) inside.push_back(t);
  }
  a.ticks.values = inside;
  return a;
}

class Canvas {
 public:
  // `reserve_right_px`: room kept free right of the frame (a legend drawn outside it).
  Canvas(const PlotOptions& o, Axis x, Axis y, double reserve_right_px = 0)
      : o_(o), x_(std::move(x)), y_(std::move(y)) {
    left_ = kMarginLeft;
    right_ = std::max(left_ + 60.0, o.width_px - kMarginRight - reserve_right_px);
    top_ = kMarginTop;
    bottom_ = o.height_px - kMarginBottom;
  }

  double X(double v) const { return left_ + (v - x_.lo) / (x_.hi - x_.lo) * (right_ - left_); }
  double Y(double v) const { return bottom_ - (v - y_.lo) / (y_.hi - y_.lo) * (bottom_ - top_); }
  bool InX(double v) const { return v >= x_.lo && v <= x_.hi; }
  bool InY(double v) const { return v >= y_.lo && v <= y_.hi; }
  double ClampY(double v) const { return std::clamp(v, y_.lo, y_.hi); }
  double ClampX(double v) const { return std::clamp(v, x_.lo, x_.hi); }
  const Axis& x() const { return x_; }
  const Axis& y() const { return y_; }

  void Begin() {
    const std::string w = std::to_string(o_.width_px), h = std::to_string(o_.height_px);
    out_ += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + w + "\" height=\"" + h + "\" viewBox=\"0 0 " +
            w + " " + h + "\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"11\" role=\"img\">\n";
    out_ += "<title>" + EscapeXml(o_.title.empty() ? "plot" : o_.title) + "</title>\n";
    out_ += "<rect x=\"0\" y=\"0\" width=\"" + w + "\" height=\"" + h + "\" fill=\"#ffffff\"/>\n";
    if (!o_.title.empty()) {
      out_ += "<text x=\"" + Fmt(o_.width_px / 2.0) + "\" y=\"18\" text-anchor=\"middle\" font-size=\"13\" "
              "font-weight=\"bold\">" + EscapeXml(o_.title) + "</text>\n";
    }
    // Grid and ticks.
    out_ += "<g stroke=\"#e3e3e3\" stroke-width=\"1\">\n";
    for (double t : x_.ticks.values) Line(X(t), top_, X(t), bottom_);
    for (double t : y_.ticks.values) Line(left_, Y(t), right_, Y(t));
    out_ += "</g>\n<g fill=\"#333333\">\n";
    for (double t : x_.ticks.values) {
      out_ += "<text x=\"" + Fmt(X(t)) + "\" y=\"" + Fmt(bottom_ + 15) + "\" text-anchor=\"middle\">" +
              EscapeXml(FormatTick(t, x_.ticks.step)) + "</text>\n";
    }
    for (double t : y_.ticks.values) {
      out_ += "<text x=\"" + Fmt(left_ - 6) + "\" y=\"" + Fmt(Y(t) + 4) + "\" text-anchor=\"end\">" +
              EscapeXml(FormatTick(t, y_.ticks.step)) + "</text>\n";
    }
    out_ += "</g>\n";
    out_ += "<rect x=\"" + Fmt(left_) + "\" y=\"" + Fmt(top_) + "\" width=\"" + Fmt(right_ - left_) + "\" height=\"" +
            Fmt(bottom_ - top_) + "\" fill=\"none\" stroke=\"#555555\" stroke-width=\"1\"/>\n";
    if (!o_.x.label.empty()) {
      out_ += "<text x=\"" + Fmt((left_ + right_) / 2) + "\" y=\"" + Fmt(o_.height_px - 10.0) +
              "\" text-anchor=\"middle\" font-size=\"12\">" + EscapeXml(o_.x.label) + "</text>\n";
    }
    if (!o_.y.label.empty()) {
      out_ += "<text transform=\"rotate(-90)\" x=\"" + Fmt(-(top_ + bottom_) / 2) +
              "\" y=\"14\" text-anchor=\"middle\" font-size=\"12\">" + EscapeXml(o_.y.label) + "</text>\n";
    }
  }

  void Line(double x1, double y1, double x2, double y2, const std::string& extra = "") {
    out_ += "<line x1=\"" + Fmt(x1) + "\" y1=\"" + Fmt(y1) + "\" x2=\"" + Fmt(x2) + "\" y2=\"" + Fmt(y2) + "\"" +
            extra + "/>\n";
  }

  void Raw(const std::string& s) { out_ += s; }

  void NoData() {
    out_ += "<text x=\"" + Fmt((left_ + right_) / 2) + "\" y=\"" + Fmt((top_ + bottom_) / 2) +
            "\" text-anchor=\"middle\" fill=\"#888888\" font-size=\"13\">no data</text>\n";
  }

  struct LegendEntry {
    std::string label, color;
    bool dashed = false;
    bool box = false;  // a filled swatch (histograms) instead of a line
  };
  static double LegendWidth(const std::vector<LegendEntry>& entries) {
    size_t chars = 0;
    for (const auto& e : entries) chars = std::max(chars, e.label.size());
    return 34 + 6.5 * static_cast<double>(chars);
  }
  // Inside the frame at its top right, or (outside) in the reserved room right of it.
  void Legend(const std::vector<LegendEntry>& entries, bool outside = false) {
    if (entries.empty()) return;
    const double w = LegendWidth(entries), h = 8 + 16 * static_cast<double>(entries.size());
    const double x0 = outside ? right_ + 8 : right_ - w - 6, y0 = outside ? top_ : top_ + 6;
    out_ += "<g class=\"legend\">\n<rect x=\"" + Fmt(x0) + "\" y=\"" + Fmt(y0) + "\" width=\"" + Fmt(w) +
            "\" height=\"" + Fmt(h) + "\" fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#bbbbbb\"/>\n";
    for (size_t i = 0; i < entries.size(); ++i) {
      const double cy = y0 + 12 + 16 * static_cast<double>(i);
      const std::string color = EscapeXml(entries[i].color);
      if (entries[i].box) {
        out_ += "<rect x=\"" + Fmt(x0 + 6) + "\" y=\"" + Fmt(cy - 5) + "\" width=\"18\" height=\"10\" fill=\"" +
                color + "\" fill-opacity=\"0.5\" stroke=\"" + color + "\"/>\n";
      } else {
        Line(x0 + 6, cy, x0 + 24, cy,
             " stroke=\"" + color + "\" stroke-width=\"2\"" +
                 (entries[i].dashed ? std::string(" stroke-dasharray=\"5,3\"") : std::string()));
      }
      out_ += "<text x=\"" + Fmt(x0 + 30) + "\" y=\"" + Fmt(cy + 4) + "\">" + EscapeXml(entries[i].label) +
              "</text>\n";
    }
    out_ += "</g>\n";
  }

  std::string Finish() {
    out_ += "</svg>\n";
    return std::move(out_);
  }

 private:
  const PlotOptions& o_;
  Axis x_, y_;
  double left_, right_, top_, bottom_;
  std::string out_;
};

std::string ColorFor(const std::string& given, int index) { return given.empty() ? PaletteColor(index) : given; }

}  // namespace

std::string EscapeXml(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

Ticks NiceTicks(double lo, double hi, int target_count) {
  Ticks t;
  if (!std::isfinite(lo) || !std::isfinite(hi)) {
    lo = 0;
    hi = 1;
  }
  if (lo > hi) std::swap(lo, hi);
  if (lo == hi) {
    const double half = lo == 0.0 ? 0.5 : std::abs(lo) * 0.1;
    lo -= half;
    hi += half;
  }
  const int n = std::max(2, target_count);
  const double range = NiceNumber(hi - lo, false);
  t.step = NiceNumber(range / (n - 1), true);
  t.lo = std::floor(lo / t.step + 1e-9) * t.step;
  t.hi = std::ceil(hi / t.step - 1e-9) * t.step;
  const int count = static_cast<int>(std::llround((t.hi - t.lo) / t.step));
  for (int i = 0; i <= count; ++i) {
    double v = t.lo + i * t.step;
    if (std::abs(v) < 1e-12 * t.step) v = 0.0;  // no "-0"
    t.values.push_back(v);
  }
  return t;
}

std::string FormatTick(double value, double step) {
  char buf[32];
  const double mag = std::max(std::abs(value), std::abs(step));
  if (mag >= 1e6 || (mag > 0 && mag < 1e-4)) {
    std::snprintf(buf, sizeof buf, "%.3g", value);
    return buf;
  }
  int decimals = 0;
  while (decimals < 6) {
    const double scaled = step * std::pow(10.0, decimals);
    if (std::abs(scaled - std::round(scaled)) < 1e-6 * std::max(1.0, scaled)) break;
    ++decimals;
  }
  std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  std::string s = buf;
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

std::string PaletteColor(int index) {
  static const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                   "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};
  const int n = static_cast<int>(sizeof(kPalette) / sizeof(kPalette[0]));
  return kPalette[((index % n) + n) % n];
}

base::Status PlotOptions::Validate() const {
  if (width_px < 160 || width_px > 4000 || height_px < 160 || height_px > 4000) {
    return base::InvalidArgumentError("PlotOptions: width_px and height_px must be in [160, 4000], found " +
                                      std::to_string(width_px) + " x " + std::to_string(height_px));
  }
  POSEWATCH_RETURN_IF_ERROR(ValidateAxis(x, "x"));
  return ValidateAxis(y, "y");
}

base::Status ScatterOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(plot.Validate());
  if (!(point_radius_px > 0 && point_radius_px <= 20)) {
    return base::InvalidArgumentError("ScatterOptions.point_radius_px must be in (0, 20], found " +
                                      std::to_string(point_radius_px));
  }
  if (!(opacity > 0 && opacity <= 1)) {
    return base::InvalidArgumentError("ScatterOptions.opacity must be in (0, 1], found " + std::to_string(opacity));
  }
  return base::Status::Ok();
}

base::Status LinePlotOptions::Validate() const { return plot.Validate(); }

base::Status HistogramOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(plot.Validate());
  if (bins < 1 || bins > 1000) {
    return base::InvalidArgumentError("HistogramOptions.bins must be in [1, 1000], found " + std::to_string(bins));
  }
  if (!std::isnan(range_min) && !std::isnan(range_max) && !(range_min < range_max)) {
    return base::InvalidArgumentError("HistogramOptions: range_min must be < range_max, found " +
                                      std::to_string(range_min) + " and " + std::to_string(range_max));
  }
  if (std::isinf(range_min) || std::isinf(range_max)) {
    return base::InvalidArgumentError("HistogramOptions: range_min/range_max must be finite or kAuto");
  }
  return base::Status::Ok();
}

base::StatusOr<std::string> ScatterSvg(const std::vector<double>& x, const std::vector<double>& y,
                                       const ScatterOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (x.size() != y.size()) {
    return base::InvalidArgumentError("ScatterSvg: x has " + std::to_string(x.size()) + " values but y has " +
                                      std::to_string(y.size()));
  }
  Range rx, ry;
  size_t finite = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    rx.Add(x[i]);
    ry.Add(y[i]);
    ++finite;
  }
  if (options.identity_line && finite > 0) {  // the same range on both axes, so y = x is the diagonal
    rx.Add(ry.lo);
    rx.Add(ry.hi);
    ry = rx;
  }
  Canvas c(options.plot, MakeAxis(options.plot.x, rx), MakeAxis(options.plot.y, ry));
  c.Begin();
  if (finite == 0) c.NoData();
  if (options.identity_line) {
    const double lo = std::max(c.x().lo, c.y().lo), hi = std::min(c.x().hi, c.y().hi);
    if (lo < hi) c.Line(c.X(lo), c.Y(lo), c.X(hi), c.Y(hi), " stroke=\"#777777\" stroke-dasharray=\"4,3\"");
  }
  const std::string color = EscapeXml(options.color);
  char attrs[128];
  std::snprintf(attrs, sizeof attrs, "\" r=\"%.2f\"/>\n", options.point_radius_px);
  char head[160];
  std::snprintf(head, sizeof head, "<g fill=\"%s\" fill-opacity=\"%.2f\" stroke=\"none\">\n", color.c_str(),
                options.opacity);
  c.Raw(head);
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]) || !c.InX(x[i]) || !c.InY(y[i])) continue;
    c.Raw("<circle class=\"pt\" cx=\"" + Fmt(c.X(x[i])) + "\" cy=\"" + Fmt(c.Y(y[i])) + attrs);
  }
  c.Raw("</g>\n");
  return c.Finish();
}

base::StatusOr<std::string> LinePlotSvg(const std::vector<LineSeries>& series, const LinePlotOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  Range rx, ry;
  for (const LineSeries& s : series) {
    if (s.x.size() != s.y.size()) {
      return base::InvalidArgumentError("LinePlotSvg: series '" + s.label + "' has " + std::to_string(s.x.size()) +
                                        " x values but " + std::to_string(s.y.size()) + " y values");
    }
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      rx.Add(s.x[i]);
      ry.Add(s.y[i]);
    }
  }
  std::vector<Canvas::LegendEntry> legend;
  for (size_t k = 0; k < series.size(); ++k) {
    if (options.legend && !series[k].label.empty()) {
      legend.push_back({series[k].label, ColorFor(series[k].color, static_cast<int>(k)), series[k].dashed, false});
    }
  }
  const bool outside = options.legend_outside && !legend.empty();
  Canvas c(options.plot, MakeAxis(options.plot.x, rx), MakeAxis(options.plot.y, ry),
           outside ? Canvas::LegendWidth(legend) + 12 : 0);
  c.Begin();
  if (rx.empty()) c.NoData();
  for (size_t k = 0; k < series.size(); ++k) {
    const LineSeries& s = series[k];
    const std::string color = ColorFor(s.color, static_cast<int>(k));
    char style[160];
    std::snprintf(style, sizeof style, "\" fill=\"none\" stroke=\"%s\" stroke-width=\"%.2f\"%s/>\n",
                  EscapeXml(color).c_str(), s.width_px, s.dashed ? " stroke-dasharray=\"5,3\"" : "");
    std::string points;
    int run = 0;
    auto flush = [&]() {
      if (run >= 1 && !s.markers_only) c.Raw("<polyline class=\"series\" points=\"" + points + style);
      points.clear();
      run = 0;
    };
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
        flush();
        continue;
      }
      if (run > 0) points += ' ';
      points += Fmt(c.X(c.ClampX(s.x[i]))) + "," + Fmt(c.Y(c.ClampY(s.y[i])));
      ++run;
      if (s.marker_radius_px > 0.0) {
        c.Raw("<circle class=\"marker\" cx=\"" + Fmt(c.X(c.ClampX(s.x[i]))) + "\" cy=\"" +
              Fmt(c.Y(c.ClampY(s.y[i]))) + "\" r=\"" + Fmt(s.marker_radius_px) + "\" fill=\"" + EscapeXml(color) +
              "\" stroke=\"#000\" stroke-width=\"0.8\"/>\n");
      }
    }
    flush();
  }
  c.Legend(legend, outside);
  return c.Finish();
}

base::StatusOr<std::string> HistogramSvg(const std::vector<HistogramSeries>& series,
                                         const HistogramOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  Range data;
  for (const HistogramSeries& s : series) {
    for (double v : s.values) data.Add(v);
  }
  double lo = std::isnan(options.range_min) ? data.lo : options.range_min;
  double hi = std::isnan(options.range_max) ? data.hi : options.range_max;
  if (std::isnan(lo) || std::isnan(hi)) {
    lo = 0;
    hi = 1;
  }
  if (!(lo < hi)) hi = lo + 1;
  const int bins = options.bins;
  const double width = (hi - lo) / bins;
  std::vector<std::vector<double>> heights(series.size(), std::vector<double>(static_cast<size_t>(bins), 0.0));
  double top = 0;
  for (size_t k = 0; k < series.size(); ++k) {
    double total = 0;
    for (double v : series[k].values) {
      if (!std::isfinite(v) || v < lo || v > hi) continue;
      const int b = std::min(bins - 1, static_cast<int>((v - lo) / width));
      heights[k][static_cast<size_t>(b)] += 1;
      total += 1;
    }
    if (options.density && total > 0) {
      for (double& h : heights[k]) h /= total;
    }
    for (double h : heights[k]) top = std::max(top, h);
  }
  PlotOptions plot = options.plot;
  if (std::isnan(plot.x.min)) plot.x.min = lo;
  if (std::isnan(plot.x.max)) plot.x.max = hi;
  Range ry;
  ry.Add(0);
  ry.Add(top > 0 ? top : 1);
  AxisOptions yaxis = plot.y;
  if (std::isnan(yaxis.min)) yaxis.min = 0;
  Canvas c(plot, MakeAxis(plot.x, data), MakeAxis(yaxis, ry));
  c.Begin();
  if (data.empty()) c.NoData();
  std::vector<Canvas::LegendEntry> legend;
  for (size_t k = 0; k < series.size(); ++k) {
    const std::string color = EscapeXml(ColorFor(series[k].color, static_cast<int>(k)));
    c.Raw("<g fill=\"" + color + "\" fill-opacity=\"0.45\" stroke=\"" + color + "\" stroke-width=\"1\">\n");
    for (int b = 0; b < bins; ++b) {
      const double h = heights[k][static_cast<size_t>(b)];
      if (h <= 0) continue;
      const double x0 = c.X(lo + b * width), x1 = c.X(lo + (b + 1) * width);
      const double y0 = c.Y(c.ClampY(h)), y1 = c.Y(c.ClampY(0));
      c.Raw("<rect class=\"bar\" x=\"" + Fmt(x0) + "\" y=\"" + Fmt(y0) + "\" width=\"" + Fmt(x1 - x0) +
            "\" height=\"" + Fmt(y1 - y0) + "\"/>\n");
    }
    c.Raw("</g>\n");
    if (options.legend && !series[k].label.empty()) {
      legend.push_back({series[k].label, ColorFor(series[k].color, static_cast<int>(k)), false, true});
    }
  }
  c.Legend(legend);
  return c.Finish();
}

}  // namespace posewatch::report
