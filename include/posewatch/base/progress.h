// posewatch/base/progress.h — progress reporting for long work.
//
// Long-running library calls take a `ProgressCallback` in their Options. They call it with the stage name and
// counts; returning false asks the work to stop, which it does cleanly and reports as StatusCode::kCancelled.
// The CLI turns the callback into a console bar with rate and ETA:
//
//   base::ConsoleProgressBar bar({.quiet = flags.quiet});
//   options.progress = bar.Callback();
//
// Thread-safety: ConsoleProgressBar::Callback() may be invoked from several threads; updates are serialized.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

namespace posewatch::base {

struct ProgressUpdate {
  std::string stage;   ///< short name of the work, e.g. "synth studio" or "train epoch 3/10"
  int64_t done = 0;    ///< units finished so far
  int64_t total = 0;   ///< units in total; 0 when unknown
  std::string detail;  ///< free text shown after the counts, e.g. "loss 0.31 val r 0.62"
};

/// Returns false to request cancellation.
using ProgressCallback = std::function<bool(const ProgressUpdate&)>;

/// Calls `cb` if set; returns true (continue) when no callback is installed.
inline bool ReportProgress(const ProgressCallback& cb, const ProgressUpdate& u) { return cb ? cb(u) : true; }

/// Process-wide cancellation flag set by the CLI's SIGINT handler; long work also checks it.
bool CancellationRequested();
void RequestCancellation();
void ResetCancellation();
/// Installs a SIGINT handler that sets the cancellation flag (a second Ctrl-C exits immediately).
void InstallInterruptHandler();

/// A one-line progress bar on stderr: "stage [#####.....] 45/100 12.3/s ETA 0:04 detail".
class ConsoleProgressBar {
 public:
  struct Options {
    /// Print nothing. Default false; the bar is also silent when stderr is not a terminal.
    bool quiet = false;
    /// Minimum seconds between redraws, to keep terminal traffic low. Default 0.1 s.
    double min_interval_s = 0.1;
    /// Width of the bar in characters. Default 30.
    int width = 30;
  };
  ConsoleProgressBar() : ConsoleProgressBar(Options{}) {}
  explicit ConsoleProgressBar(Options options);
  ~ConsoleProgressBar();

  /// A callback that draws this bar and returns !CancellationRequested().
  ProgressCallback Callback();
  /// Draws an update now (subject to the redraw interval, except when done == total).
  bool Update(const ProgressUpdate& u);
  /// Ends the current line if something was drawn.
  void Finish();
  /// Whether the bar draws at all (terminal and not quiet).
  bool active() const { return active_; }

 private:
  Options options_;
  bool active_ = false;
  bool drawn_ = false;
  std::mutex mutex_;
  std::string stage_;
  std::chrono::steady_clock::time_point stage_start_;
  std::chrono::steady_clock::time_point last_draw_;
};

/// Formats seconds as "m:ss" or "h:mm:ss".
std::string FormatDuration(double seconds);

}  // namespace posewatch::base
