#include "posewatch/base/progress.h"

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>

namespace posewatch::base {
namespace {
std::atomic<int> g_cancel{0};

void OnSigint(int) {
  if (g_cancel.fetch_add(1) >= 1) std::_Exit(130);
}
}  // namespace

bool CancellationRequested() { return g_cancel.load() > 0; }
void RequestCancellation() { g_cancel.store(1); }
void ResetCancellation() { g_cancel.store(0); }
void InstallInterruptHandler() { std::signal(SIGINT, OnSigint); }

std::string FormatDuration(double seconds) {
  if (!(seconds >= 0) || seconds > 1e7) return "--:--";
  long s = static_cast<long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld", s / 60, s % 60);
  }
  return buf;
}

ConsoleProgressBar::ConsoleProgressBar(Options options) : options_(options) {
  active_ = !options_.quiet && isatty(STDERR_FILENO);
}

ConsoleProgressBar::~ConsoleProgressBar() { Finish(); }

ProgressCallback ConsoleProgressBar::Callback() {
  return [this](const ProgressUpdate& u) { return Update(u); };
}

bool ConsoleProgressBar::Update(const ProgressUpdate& u) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto now = std::chrono::steady_clock::now();
  if (u.stage != stage_) {
    if (drawn_ && active_) std::fputc('\n', stderr);
    drawn_ = false;
    stage_ = u.stage;
    stage_start_ = now;
    last_draw_ = now - std::chrono::hours(1);
  }
  if (!active_) return !CancellationRequested();
  const bool final = u.total > 0 && u.done >= u.total;
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if (!final && since < options_.min_interval_s) return !CancellationRequested();
  last_draw_ = now;
  const double elapsed = std::chrono::duration<double>(now - stage_start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(u.done) / elapsed : 0.0;
  std::string bar;
  if (u.total > 0) {
    const int filled = static_cast<int>(options_.width * std::min<double>(1.0, double(u.done) / u.total));
    bar = "[" + std::string(filled, '#') + std::string(options_.width - filled, '.') + "] ";
  }
  char counts[160];
  if (u.total > 0) {
    const double eta = rate > 0 ? (u.total - u.done) / rate : -1;
    std::snprintf(counts, sizeof(counts), "%lld/%lld %.1f/s %s %s", static_cast<long long>(u.done),
                  static_cast<long long>(u.total), rate, final ? "in" : "ETA",
                  FormatDuration(final ? elapsed : eta).c_str());
  } else {
    std::snprintf(counts, sizeof(counts), "%lld %.1f/s %s", static_cast<long long>(u.done), rate,
                  FormatDuration(elapsed).c_str());
  }
  std::fprintf(stderr, "\r\033[K%s %s%s %s", u.stage.c_str(), bar.c_str(), counts, u.detail.c_str());
  std::fflush(stderr);
  drawn_ = true;
  return !CancellationRequested();
}

void ConsoleProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (drawn_ && active_) {
    std::fputc('\n', stderr);
    std::fflush(stderr);
  }
  drawn_ = false;
  stage_.clear();
}

}  // namespace posewatch::base
