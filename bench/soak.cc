// bench_soak — memory soak test: is posewatch's memory flat over a long run?
//
//   build/bin/bench_soak [--frames 100000] [--ids 2000] [--score-samples 20000] [--csv FILE] [--png FILE]
//
// Part 1, online: one MonitorSuite (canny + time) shared by 4 camera streams, --frames frames in all, on
// synthetic square-model frames. Person ids are drawn from --ids ids that appear and disappear: each stream
// keeps a crowd whose size drifts between 20 and 400, people leave and others (new or returning) enter, so
// TimeM's id cap (256 per stream) evicts and its idle limit (300 frames) forgets. Part 2, offline:
// pipeline::ScoreDataset (feature, canny, time; 2 threads) over a dataset of --score-samples samples whose
// predictions are a folder of 200-sample batches (read lazily through the batch cache).
// The resident set size (VmRSS) is sampled every 1 000 frames; the program prints the least-squares slope after
// warm-up (the first 10 % of samples), in KiB per 1 000 frames, writes the samples as CSV and draws the curve
// as a PNG. Exit status 1 when a slope exceeds --max-slope-kib (default 4 KiB per 1 000 frames).
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <malloc.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "monitors/monitors_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/npy.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/monitors/suite.h"

namespace fs = std::filesystem;
using namespace posewatch;

namespace {

/// Bytes the heap has handed out and not taken back (glibc mallinfo2: arena chunks in use plus mmapped blocks),
/// malloc's per-chunk overhead included.
double HeapBytesInUse() {
  const struct mallinfo2 m = mallinfo2();
  return static_cast<double>(m.uordblks) + static_cast<double>(m.hblkhd);
}

double RssKib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atof(line.c_str() + 6);
  }
  return NAN;
}

struct Sample {
  std::string phase;
  int64_t frame;
  double rss_kib;
  double net_kib = NAN;  ///< score phase: RSS minus the result table's rows so far (the table grows by design)
};

/// Least-squares slope of RSS (or of net_kib) over frames, in KiB per 1 000 frames, after the first 10 % of the
/// samples.
double Slope(const std::vector<Sample>& s, const std::string& phase, bool net = false) {
  std::vector<const Sample*> p;
  for (const Sample& x : s) {
    if (x.phase == phase) p.push_back(&x);
  }
  const size_t start = p.size() / 10;
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = start; i < p.size(); ++i) {
    const double x = static_cast<double>(p[i]->frame) / 1000.0, y = net ? p[i]->net_kib : p[i]->rss_kib;
    n += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double d = n * sxx - sx * sx;
  return d > 0 ? (n * sxy - sx * sy) / d : NAN;
}

/// The online part: returns the number of first sightings TimeM reported (score 0 and valid).
int64_t RunOnline(int64_t frames, int ids, std::vector<Sample>* samples) {
  monitors::MonitorSuite::Options o;
  o.body_model = monitors::testing::SquareModel();
  o.monitors = {"canny", "time"};
  auto suite = monitors::MonitorSuite::Create(o);
  if (!suite.ok()) throw std::runtime_error(suite.status().ToString());
  constexpr int kStreams = 4;
  std::vector<monitors::StreamState> streams(kStreams);
  std::vector<std::vector<int>> crowd(kStreams);
  std::vector<int> target(kStreams, 50);
  std::mt19937_64 rng(15);
  std::uniform_int_distribution<int> any_id(0, ids - 1);
  monitors::Frame frame = monitors::testing::SquareFrame();
  monitors::PreparedFrame prepared;
  int64_t first_sightings = 0;
  for (int64_t t = 0; t < frames; ++t) {
    const int s = static_cast<int>(t % kStreams);
    std::vector<int>& c = crowd[static_cast<size_t>(s)];
    if (t % 500 == 0) target[static_cast<size_t>(s)] = 20 + static_cast<int>(rng() % 381);  // the crowd drifts
    while (static_cast<int>(c.size()) < target[static_cast<size_t>(s)]) c.push_back(any_id(rng));
    if (static_cast<int>(c.size()) > target[static_cast<size_t>(s)] || rng() % 4 == 0) {
      c[rng() % c.size()] = c.back();  // someone leaves
      c.pop_back();
      if (c.empty()) c.push_back(any_id(rng));
    }
    frame.person_id = c[rng() % c.size()] + 100000 * s;
    frame.index = t;
    frame.pred_betas = std::vector<float>{0.1f * static_cast<float>(t % 7), -0.2f};
    const monitors::FrameVerdict v = suite->Evaluate(frame, &streams[static_cast<size_t>(s)], &prepared);
    const monitors::MonitorOutput* time = v.Find("time");
    if (time != nullptr && time->valid && time->score == 0.0) ++first_sightings;
    if ((t + 1) % 1000 == 0) {
      samples->push_back({"online", t + 1, RssKib()});
      // Progress on stderr (stdout is the report), so that a run stopped early still says how far it got.
      if ((t + 1) % 10000 == 0) {
        std::fprintf(stderr, "online: %lld frames, RSS %.0f KiB\n", static_cast<long long>(t + 1), RssKib());
      }
    }
  }
  return first_sightings;
}

/// Writes the offline dataset: dataset.npz (N samples, 2 000 sequences), 8 images, a predictions folder.
void WriteScoreDataset(const std::string& dir, int64_t n) {
  fs::create_directories(dir + "/images");
  fs::create_directories(dir + "/preds");
  const monitors::Frame proto = monitors::testing::SquareFrame();
  for (int k = 0; k < 8; ++k) {
    cv::Mat img = proto.image.clone();
    cv::circle(img, cv::Point(20 + 20 * k, 30), 8, cv::Scalar(90 + 10 * k, 60, 30), cv::FILLED);
    cv::imwrite(dir + "/images/" + std::to_string(k) + ".png", img);
  }
  std::vector<std::string> names;
  std::vector<double> center, scale;
  std::vector<int64_t> seq, frame;
  for (int64_t i = 0; i < n; ++i) {
    names.push_back("images/" + std::to_string(i % 8) + ".png");
    center.insert(center.end(), {112.0, 112.0});
    scale.push_back(224.0 / 200.0);
    seq.push_back(i % 2000);
    frame.push_back(i / 2000);
  }
  io::NpzWriter ds;
  ds.Add("imgname", io::NpyArray::FromStrings(names));
  ds.Add("center", io::NpyArray::FromFloat64({n, 2}, center.data()));
  ds.Add("scale", io::NpyArray::FromFloat64({n}, scale.data()));
  ds.Add("seq_id", io::NpyArray::FromInt64({n}, seq.data()));
  ds.Add("frame", io::NpyArray::FromInt64({n}, frame.data()));
  if (!ds.Write(dir + "/dataset.npz").ok()) throw std::runtime_error("dataset.npz");
  if (!monitors::testing::SquareModel()->SaveNpz(dir + "/body.npz").ok()) throw std::runtime_error("body.npz");
  constexpr int64_t kBatch = 200;
  const int v = monitors::testing::kSquareModelVertices;
  for (int64_t b = 0; b * kBatch < n; ++b) {
    const int64_t rows = std::min(kBatch, n - b * kBatch);
    std::vector<float> verts, cams, betas;
    for (int64_t r = 0; r < rows; ++r) {
      const float wobble = 0.01f * static_cast<float>((b * kBatch + r) % 13);
      const geometry::Points3f p = monitors::testing::SquareVertices(0.5f + wobble);
      for (int i = 0; i < v; ++i) {
        for (int c = 0; c < 3; ++c) verts.push_back(p(i, c));
      }
      cams.insert(cams.end(), {1.0f, 0.0f, 0.0f});
      betas.insert(betas.end(), {wobble, -0.2f});
    }
    io::NpzWriter w;
    w.Add("pred_vertices", io::NpyArray::FromFloat32({rows, v, 3}, verts.data()));
    w.Add("pred_camera", io::NpyArray::FromFloat32({rows, 3}, cams.data()));
    w.Add("pred_betas", io::NpyArray::FromFloat32({rows, 2}, betas.data()));
    if (!w.Write(dir + "/preds/batch_" + std::to_string(b) + ".npz").ok()) throw std::runtime_error("batch");
  }
}

void RunScore(const std::string& dir, int64_t n, std::vector<Sample>* samples) {
  data::DatasetSpec spec;
  spec.name = "soak";
  spec.dataset_npz = dir + "/dataset.npz";
  spec.predictions = dir + "/preds";
  spec.image_root = dir;
  spec.mask_root = dir;
  spec.body_model = dir + "/body.npz";
  auto ds = data::Dataset::Open(spec);
  if (!ds.ok()) throw std::runtime_error(ds.status().ToString());
  monitors::MonitorSuite::Options o;
  o.body_model = ds->body_model_ptr();
  o.monitors = {"feature", "canny", "time"};
  auto suite = monitors::MonitorSuite::Create(o);
  if (!suite.ok()) throw std::runtime_error(suite.status().ToString());
  pipeline::ScoreOptions options;
  options.threads = 2;
  int64_t next = 1000;
  options.progress = [&](const base::ProgressUpdate& u) {
    if (u.done >= next) {
      samples->push_back({"score", u.done, RssKib()});
      if (u.done % 5000 < 1000) {
        std::fprintf(stderr, "score: %lld samples, RSS %.0f KiB\n", static_cast<long long>(u.done), RssKib());
      }
      next += 1000;
    }
    return true;
  };
  const double heap_before = HeapBytesInUse();
  auto table = pipeline::ScoreDataset(*ds, *suite, options);
  if (!table.ok()) throw std::runtime_error(table.status().ToString());
  if (static_cast<int64_t>(table->rows.size()) != n) throw std::runtime_error("score: wrong row count");
  // The result table grows by design (one row per sample): its heap bytes per row, so that the curve can be
  // judged net of it. Measured as the heap in use with the table alive minus after freeing it (malloc's
  // per-chunk overhead and the row array included).
  auto result = std::make_unique<pipeline::ScoreTable>(std::move(*table));
  const double heap_with_table = HeapBytesInUse();
  result.reset();
  const double heap_after = HeapBytesInUse();
  const double per_row_kib = (heap_with_table - heap_after) / static_cast<double>(n) / 1024.0;
  std::printf("score:  the result table holds %.3f KiB per row (%.0f KiB per 1000 rows), part of the raw slope; "
              "heap in use %+.0f KiB over the run with the table freed\n",
              per_row_kib, per_row_kib * 1000, (heap_after - heap_before) / 1024.0);
  for (Sample& x : *samples) {
    if (x.phase == "score") x.net_kib = x.rss_kib - static_cast<double>(x.frame) * per_row_kib;
  }
  // A second identical run, its table freed too: a leak per sample would show as heap (and RSS) above the first.
  const double rss_after_first = RssKib();
  options.progress = nullptr;
  auto again = pipeline::ScoreDataset(*ds, *suite, options);
  if (!again.ok()) throw std::runtime_error(again.status().ToString());
  *again = pipeline::ScoreTable{};
  std::printf("score:  a second identical run: heap in use %+.0f KiB, RSS %+.0f KiB against the first's end "
              "(both tables freed)\n", (HeapBytesInUse() - heap_after) / 1024.0, RssKib() - rss_after_first);
}

/// Two panels (online, score): RSS in MiB against frames, with the fitted slope in the title.
void DrawPng(const std::vector<Sample>& s, const std::string& path, double slope_online, double slope_score) {
  constexpr int kW = 900, kH = 360, kPanel = 430, kLeft = 60, kTop = 40, kPlotH = 260;
  cv::Mat img(kH, kW, CV_8UC3, cv::Scalar(255, 255, 255));
  const char* phases[] = {"online", "score"};
  const double slopes[] = {slope_online, slope_score};
  const char* titles[] = {"MonitorSuite, 4 streams, 2 000 ids", "ScoreDataset, 2 threads, batch folder"};
  for (int p = 0; p < 2; ++p) {
    std::vector<cv::Point2d> pts;
    for (const Sample& x : s) {
      if (x.phase == phases[p]) pts.emplace_back(static_cast<double>(x.frame), x.rss_kib / 1024.0);
    }
    if (pts.empty()) continue;
    double xmax = 0, ymin = 1e18, ymax = -1e18;
    for (const auto& q : pts) {
      xmax = std::max(xmax, q.x);
      ymin = std::min(ymin, q.y);
      ymax = std::max(ymax, q.y);
    }
    const double lo = std::floor(ymin / 10.0) * 10.0, hi = std::max(lo + 10.0, std::ceil((ymax + 1) / 10.0) * 10.0);
    const int x0 = p * (kW / 2) + kLeft, w = kPanel - kLeft - 10;
    const auto map = [&](const cv::Point2d& q) {
      return cv::Point(x0 + static_cast<int>(q.x / xmax * w), kTop + kPlotH - static_cast<int>((q.y - lo) / (hi - lo) * kPlotH));
    };
    cv::rectangle(img, cv::Rect(x0, kTop, w, kPlotH), cv::Scalar(200, 200, 200));
    for (size_t i = 1; i < pts.size(); ++i) cv::line(img, map(pts[i - 1]), map(pts[i]), cv::Scalar(180, 90, 20), 2, cv::LINE_AA);
    char buf[160];
    std::snprintf(buf, sizeof(buf), "%s", titles[p]);
    cv::putText(img, buf, cv::Point(x0, 18), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    std::snprintf(buf, sizeof(buf), p == 0 ? "slope after warm-up: %+.2f KiB / 1000 frames"
                                           : "slope net of the result table: %+.2f KiB / 1000 frames", slopes[p]);
    cv::putText(img, buf, cv::Point(x0, 34), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    for (int k = 0; k <= 2; ++k) {
      const double y = lo + (hi - lo) * k / 2.0;
      std::snprintf(buf, sizeof(buf), "%.0f", y);
      cv::putText(img, buf, cv::Point(x0 - 40, map({0, y}).y + 4), cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
      std::snprintf(buf, sizeof(buf), "%.0fk", xmax * k / 2.0 / 1000.0);
      cv::putText(img, buf, cv::Point(map({xmax * k / 2.0, lo}).x - 10, kTop + kPlotH + 16), cv::FONT_HERSHEY_SIMPLEX, 0.38,
                  cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
    cv::putText(img, "RSS MiB", cv::Point(x0 - 55, kTop - 4), cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, "frames", cv::Point(x0 + w - 40, kTop + kPlotH + 32), cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  }
  cv::imwrite(path, img);
}

}  // namespace

int main(int argc, char** argv) {
  int64_t frames = 100000, score_samples = 20000;
  int ids = 2000;
  double max_slope = 4.0;
  std::string csv, png;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i], value = argv[i + 1];
    if (flag == "--frames") frames = std::atoll(value.c_str());
    else if (flag == "--ids") ids = std::atoi(value.c_str());
    else if (flag == "--score-samples") score_samples = std::atoll(value.c_str());
    else if (flag == "--csv") csv = value;
    else if (flag == "--png") png = value;
    else if (flag == "--max-slope-kib") max_slope = std::atof(value.c_str());
    else {
      std::fprintf(stderr, "bench_soak: unknown flag %s\n", flag.c_str());
      return 2;
    }
  }
  if (frames < 1000 || ids < 1 || score_samples < 1000) {
    std::fprintf(stderr, "bench_soak: need --frames >= 1000, --ids >= 1, --score-samples >= 1000\n");
    return 2;
  }
  base::ConfigureThreads(2);
  std::vector<Sample> samples;
  samples.push_back({"online", 0, RssKib()});
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t first = RunOnline(frames, ids, &samples);
  const auto t1 = std::chrono::steady_clock::now();
  const std::string dir = (fs::temp_directory_path() / ("posewatch_soak_" + std::to_string(::getpid()))).string();
  WriteScoreDataset(dir, score_samples);
  samples.push_back({"score", 0, RssKib()});
  const auto t2 = std::chrono::steady_clock::now();
  RunScore(dir, score_samples, &samples);
  const auto t3 = std::chrono::steady_clock::now();
  fs::remove_all(dir);

  const double s_online = Slope(samples, "online"), s_score_raw = Slope(samples, "score"),
               s_score = Slope(samples, "score", /*net=*/true);
  const auto secs = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
  const auto range = [&](const std::string& phase) {
    double lo = 1e18, hi = 0;
    for (const Sample& x : samples) {
      if (x.phase == phase && x.frame > 0) {
        lo = std::min(lo, x.rss_kib);
        hi = std::max(hi, x.rss_kib);
      }
    }
    return std::make_pair(lo / 1024.0, hi / 1024.0);
  };
  const auto [on_lo, on_hi] = range("online");
  const auto [sc_lo, sc_hi] = range("score");
  std::printf("online: %lld frames, %d ids, 4 streams, %.1f s (%.0f frames/s); TimeM first sightings %lld\n",
              static_cast<long long>(frames), ids, secs(t0, t1), static_cast<double>(frames) / secs(t0, t1),
              static_cast<long long>(first));
  std::printf("online: RSS %.1f..%.1f MiB, slope after warm-up %+.3f KiB per 1000 frames\n", on_lo, on_hi, s_online);
  std::printf("score:  %lld samples in %lld batch files, %.1f s (%.0f samples/s)\n", static_cast<long long>(score_samples),
              static_cast<long long>((score_samples + 199) / 200), secs(t2, t3),
              static_cast<double>(score_samples) / secs(t2, t3));
  std::printf("score:  RSS %.1f..%.1f MiB, slope after warm-up %+.3f KiB per 1000 frames raw, %+.3f net of the "
              "result table\n", sc_lo, sc_hi, s_score_raw, s_score);
  if (!csv.empty()) {
    std::ofstream out(csv);
    out << "phase,frame,rss_kib,net_kib\n";
    for (const Sample& x : samples) out << x.phase << "," << x.frame << "," << x.rss_kib << "," << x.net_kib << "\n";
  }
  if (!png.empty()) DrawPng(samples, png, s_online, s_score);
  // Growth is what a leak looks like; memory that falls after warm-up (the allocator returning pages, the score
  // slope net of the table's own bytes estimated from its heap size) is not a failure.
  const bool flat = s_online <= max_slope && s_score <= max_slope;
  std::printf("%s (limit: a slope of at most %+.1f KiB per 1000 frames)\n", flat ? "NOT GROWING" : "GROWING",
              max_slope);
  return flat ? 0 : 1;
}
