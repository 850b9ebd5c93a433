#include "posewatch/monitors/feature_monitor.h"

#include <opencv2/imgproc.hpp>

#include <cstring>
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "monitors/monitor_util.h"

namespace posewatch::monitors {
namespace {

// The Hamming kernel is built twice on x86-64 Linux with GCC: with the POPCNT instruction and without, chosen
// at load time (ifunc). Without POPCNT, __builtin_popcountll is a libgcc call, 6x slower on ORB descriptors.
// Not under ThreadSanitizer: GCC instruments the generated ifunc resolver, which the dynamic loader runs while
// relocating the program, before TSan's runtime is set up: monitors_test died with SIGSEGV before main under
// TSan, and so would any program linking this file under TSan. A 3-line target_clones
// program does the same with gcc 12 -fsanitize=thread and runs with -fsanitize=address or undefined.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(__SANITIZE_THREAD__)
#define POSEWATCH_POPCNT_CLONES __attribute__((target_clones("popcnt", "default")))
#else
#define POSEWATCH_POPCNT_CLONES
#endif

/// The two smallest Hamming distances from descriptor `q` to the `n` rows of `rows` (`bytes` each, row stride
/// `step`), and the row of the smallest (ties: the lower row). best/second stay INT_MAX when n < 1 / n < 2.
POSEWATCH_POPCNT_CLONES
void BestTwoHamming(const uint8_t* q, const uint8_t* rows, int n, size_t step, int bytes, int* best_out,
                    int* second_out, int* best_row_out) {
  int best = std::numeric_limits<int>::max(), second = std::numeric_limits<int>::max(), best_row = -1;
  for (int j = 0; j < n; ++j) {
    const uint8_t* r = rows + static_cast<size_t>(j) * step;
    int d = 0;
    int k = 0;
    for (; k + 8 <= bytes; k += 8) {
      uint64_t x, y;
      std::memcpy(&x, q + k, 8);
      std::memcpy(&y, r + k, 8);
      d += __builtin_popcountll(x ^ y);
    }
    for (; k < bytes; ++k) d += __builtin_popcount(static_cast<unsigned>(q[k] ^ r[k]));
    if (d < best) {
      second = best;
      best = d;
      best_row = j;
    } else if (d < second) {
      second = d;
    }
  }
  *best_out = best;
  *second_out = second;
  *best_row_out = best_row;
}

#if defined(__GNUC__) && defined(__x86_64__)
#define POSEWATCH_HAVE_AVX512_HAMMING 1
/// BestTwoHamming for ORB's 32-byte descriptors with AVX-512 VPOPCNTDQ: one XOR and one vector popcount per row
/// instead of four 64-bit ones. Integer arithmetic: the same distances, rows and ties as the portable loop.
__attribute__((target("avx512f,avx512vl,avx512vpopcntdq"))) void BestTwoHamming32Avx512(
    const uint8_t* q, const uint8_t* rows, int n, size_t step, int* best_out, int* second_out, int* best_row_out) {
  int best = std::numeric_limits<int>::max(), second = std::numeric_limits<int>::max(), best_row = -1;
  const __m256i qv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q));
  for (int j = 0; j < n; ++j) {
    const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rows + static_cast<size_t>(j) * step));
    const __m256i c = _mm256_popcnt_epi64(_mm256_xor_si256(qv, r));
    const __m128i h = _mm_add_epi64(_mm256_castsi256_si128(c), _mm256_extracti128_si256(c, 1));
    const int d = static_cast<int>(_mm_cvtsi128_si64(h) + _mm_extract_epi64(h, 1));
    if (d < best) {
      second = best;
      best = d;
      best_row = j;
    } else if (d < second) {
      second = d;
    }
  }
  *best_out = best;
  *second_out = second;
  *best_row_out = best_row;
}

bool CpuHasAvx512Popcount() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512vpopcntdq");
  return has;
}
#endif

}  // namespace

double FeatureMatchCounts::fraction() const {
  return silhouette_keypoints == 0 ? kNaN
                                   : static_cast<double>(inliers) / static_cast<double>(silhouette_keypoints);
}

base::Status FeatureMonitor::Options::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(canny.Validate().WithContext("FeatureMonitor::Options.canny"));
  auto bad = [](const std::string& field, const std::string& expected, double found) {
    std::ostringstream msg;
    msg << "FeatureMonitor::Options." << field << ": expected " << expected << ", found " << found;
    return base::InvalidArgumentError(msg.str());
  };
  if (!(ratio > 0.0 && ratio <= 1.0)) return bad("ratio", "a value in (0, 1]", ratio);
  if (!(max_distance_px > 0.0 && max_distance_px <= 10000.0)) {
    return bad("max_distance_px", "a value in (0, 10000]", max_distance_px);
  }
  if (orb_features < 1 || orb_features > 100000) return bad("orb_features", "an integer in [1, 100000]", orb_features);
  if (!(orb_scale_factor > 1.0 && orb_scale_factor <= 4.0)) {
    return bad("orb_scale_factor", "a value in (1, 4]", orb_scale_factor);
  }
  if (orb_levels < 1 || orb_levels > 16) return bad("orb_levels", "an integer in [1, 16]", orb_levels);
  if (orb_patch_size < 3 || orb_patch_size > 255) return bad("orb_patch_size", "an integer in [3, 255]", orb_patch_size);
  if (orb_fast_threshold < 1 || orb_fast_threshold > 255) {
    return bad("orb_fast_threshold", "an integer in [1, 255]", orb_fast_threshold);
  }
  if (border_pad_px < 0 || border_pad_px > 255) return bad("border_pad_px", "an integer in [0, 255]", border_pad_px);
  if (name.empty()) return base::InvalidArgumentError("FeatureMonitor::Options.name: expected a non-empty name");
  return base::Status::Ok();
}

FeatureMonitor::FeatureMonitor(Options options) : options_(std::move(options)) {
  const base::Status s = options_.Validate();
  if (!s.ok()) throw std::invalid_argument(s.ToString());
}

base::StatusOr<FeatureMonitor> FeatureMonitor::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return FeatureMonitor(std::move(options));
}

FeatureMatchCounts FeatureMonitor::CountInliers(const std::vector<cv::KeyPoint>& silhouette_keypoints,
                                                const cv::Mat& silhouette_descriptors,
                                                const std::vector<cv::KeyPoint>& image_keypoints,
                                                const cv::Mat& image_descriptors, double ratio,
                                                double max_distance_px) {
  FeatureMatchCounts counts;
  counts.silhouette_keypoints = static_cast<int64_t>(silhouette_keypoints.size());
  counts.image_keypoints = static_cast<int64_t>(image_keypoints.size());
  if (silhouette_keypoints.empty() || image_keypoints.empty()) return counts;
  const bool sil_ok = silhouette_descriptors.depth() == CV_8U && silhouette_descriptors.channels() == 1 &&
                      silhouette_descriptors.rows == counts.silhouette_keypoints;
  const bool img_ok = image_descriptors.depth() == CV_8U && image_descriptors.channels() == 1 &&
                      image_descriptors.rows == counts.image_keypoints;
  if (!sil_ok || !img_ok || silhouette_descriptors.cols != image_descriptors.cols) {
    std::ostringstream msg;
    msg << "FeatureMonitor::CountInliers: expected CV_8UC1 descriptors with one row per keypoint and equal width, "
        << "found silhouette " << silhouette_descriptors.rows << "x" << silhouette_descriptors.cols << " for "
        << counts.silhouette_keypoints << " keypoints, image " << image_descriptors.rows << "x"
        << image_descriptors.cols << " for " << counts.image_keypoints << " keypoints";
    throw std::invalid_argument(msg.str());
  }
  const int bytes = silhouette_descriptors.cols;
  const double max_d2 = max_distance_px * max_distance_px;
  for (int i = 0; i < silhouette_descriptors.rows; ++i) {
    int best = 0, second = 0, best_j = -1;
#ifdef POSEWATCH_HAVE_AVX512_HAMMING
    if (bytes == 32 && CpuHasAvx512Popcount()) {
      BestTwoHamming32Avx512(silhouette_descriptors.ptr<uint8_t>(i), image_descriptors.ptr<uint8_t>(0),
                             image_descriptors.rows, image_descriptors.step[0], &best, &second, &best_j);
    } else
#endif
    {
      BestTwoHamming(silhouette_descriptors.ptr<uint8_t>(i), image_descriptors.ptr<uint8_t>(0),
                     image_descriptors.rows, image_descriptors.step[0], bytes, &best, &second, &best_j);
    }
    const bool ratio_ok = image_descriptors.rows == 1 || static_cast<double>(best) < ratio * second;
    if (!ratio_ok) continue;
    const cv::Point2f dp = silhouette_keypoints[static_cast<size_t>(i)].pt - image_keypoints[static_cast<size_t>(best_j)].pt;
    if (static_cast<double>(dp.x) * dp.x + static_cast<double>(dp.y) * dp.y < max_d2) ++counts.inliers;
  }
  return counts;
}

FeatureMatchCounts FeatureMonitor::Match(const cv::Mat& grey, const cv::Mat& silhouette) const {
  if (grey.type() != CV_8UC1 || silhouette.type() != CV_8UC1 || grey.size() != silhouette.size() || grey.empty()) {
    std::ostringstream msg;
    msg << "FeatureMonitor::Match: expected two non-empty CV_8UC1 images of the same size, found grey " << grey.cols
        << "x" << grey.rows << " and silhouette " << silhouette.cols << "x" << silhouette.rows;
    throw std::invalid_argument(msg.str());
  }
  // Canny straight into the middle of a zero buffer: the padding ORB needs, without a copy.
  thread_local EdgeImages edges;
  ComputeEdges(grey, silhouette, options_.canny, options_.border_pad_px, &edges);
  return Match(edges);
}

FeatureMatchCounts FeatureMonitor::Match(const EdgeImages& edges) const {
  const int pad = options_.border_pad_px;
  // The ORB detector of these parameters, made once per thread (not per call); remade when another monitor with
  // other parameters runs on the thread.
  struct CachedOrb {
    int features = -1, levels = -1, patch = -1, fast = -1;
    double scale = 0.0;
    cv::Ptr<cv::ORB> orb;
  };
  thread_local CachedOrb cached;
  if (cached.orb.empty() || cached.features != options_.orb_features || cached.levels != options_.orb_levels ||
      cached.patch != options_.orb_patch_size || cached.fast != options_.orb_fast_threshold ||
      cached.scale != options_.orb_scale_factor) {
    cached.orb = cv::ORB::create(options_.orb_features, static_cast<float>(options_.orb_scale_factor),
                                 options_.orb_levels, options_.orb_patch_size, 0, 2, cv::ORB::HARRIS_SCORE,
                                 options_.orb_patch_size, options_.orb_fast_threshold);
    cached.features = options_.orb_features;
    cached.levels = options_.orb_levels;
    cached.patch = options_.orb_patch_size;
    cached.fast = options_.orb_fast_threshold;
    cached.scale = options_.orb_scale_factor;
  }
  thread_local cv::Mat padded, sil_desc, img_desc;
  thread_local std::vector<cv::KeyPoint> sil_kps, img_kps;
  auto detect = [&](const cv::Mat& view, std::vector<cv::KeyPoint>& kps, cv::Mat& desc) {
    // ORB must see exactly the view plus `pad` zero pixels and nothing around them (it extends its input by
    // reflection, and a view inside a larger buffer would show it the buffer instead): the whole buffer when the
    // edges were made with this border, else a copy.
    // (`padded` is this thread's own buffer and is never made to share the edges' data: writing into it must not
    // touch a prepared frame.)
    cv::Mat input;
    if (edges.border_px == pad) {
      input = EdgeImages::Padded(view, pad);
    } else {
      cv::copyMakeBorder(view, padded, pad, pad, pad, pad, cv::BORDER_CONSTANT | cv::BORDER_ISOLATED, cv::Scalar(0));
      input = padded;
    }
    kps.clear();
    cached.orb->detectAndCompute(input, cv::noArray(), kps, desc);
    for (cv::KeyPoint& kp : kps) kp.pt -= cv::Point2f(static_cast<float>(pad), static_cast<float>(pad));
  };
  detect(edges.silhouette, sil_kps, sil_desc);
  detect(edges.image, img_kps, img_desc);
  return CountInliers(sil_kps, sil_desc, img_kps, img_desc, options_.ratio, options_.max_distance_px);
}

MonitorOutput FeatureMonitor::Evaluate(const PreparedFrame& frame, StreamState*) const noexcept {
  return internal::Fenced(options_.name, [&]() -> MonitorOutput {
    const std::string missing = internal::MissingInputs(frame, true, true, false, false);
    if (!missing.empty()) return internal::InvalidOutput(options_.name, missing);
    // The preparer's shared edges when they were made with these parameters (same bytes as computing them here).
    const FeatureMatchCounts counts =
        frame.edges.Has(options_.canny) ? Match(frame.edges) : Match(frame.crop_grey, frame.silhouette);
    if (counts.silhouette_keypoints == 0) {
      return internal::InvalidOutput(options_.name, "no ORB keypoint on the silhouette's contours");
    }
    MonitorOutput out;
    out.valid = true;
    out.score = counts.fraction();
    out.badness = 1.0 - out.score;
    return out;
  });
}

}  // namespace posewatch::monitors
