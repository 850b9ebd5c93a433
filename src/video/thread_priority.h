// src/video/thread_priority.h (private) — the watch loop's helper threads (decode + detect ahead, drawing behind)
// run below the loop's own priority.
//
//   worker_ = std::thread([this] { LowerThisThreadsPriority("drawing"); Run(); });
//
// Why: on a machine with as many busy threads as cores, the networks' OpenMP teams stall at every barrier while
// one of their threads waits behind a helper thread. The helpers only have to keep up on average — each works
// through a bounded queue, so the loop waits for it when it falls behind — and at a lower priority they fill the
// gaps the networks leave instead of interrupting them.
// Contract: Linux gives each thread its own nice value; elsewhere, or when the system refuses, the thread keeps its
// priority (a debug line says why). Never fails.
#pragma once

namespace posewatch::video {

/// Raises the calling thread's nice value by `kHelperThreadNice`; `what` names the thread in the debug line.
void LowerThisThreadsPriority(const char* what);

/// Nice value added to the helper threads: low enough that a network thread always wins a core from them.
inline constexpr int kHelperThreadNice = 10;

}  // namespace posewatch::video
