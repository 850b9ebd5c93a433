#include "video/thread_priority.h"

#if defined(__linux__)
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

#include <cerrno>
#include <cstring>

#include "posewatch/base/logging.h"

namespace posewatch::video {

void LowerThisThreadsPriority(const char* what) {
#if defined(__linux__)
  const id_t tid = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int now = getpriority(PRIO_PROCESS, tid);
  if ((now == -1 && errno != 0) || setpriority(PRIO_PROCESS, tid, now + kHelperThreadNice) != 0) {
    POSEWATCH_LOG(kDebug) << "watch: the " << what << " thread keeps its priority (" << std::strerror(errno) << ")";
  }
#else
  (void)what;
#endif
}

}  // namespace posewatch::video
