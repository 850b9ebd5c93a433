// posewatch/base/logging.h — a small logging facade with levels and a replaceable sink.
//
// Library code never prints to stdout (stdout belongs to the CLI's results). Messages go to the sink,
// stderr by default; a host application can redirect them:
//
//   base::SetLogSink([](base::LogLevel lvl, const std::string& msg) { my_logger(lvl, msg); });
//   POSEWATCH_LOG(kInfo) << "loaded " << n << " samples from " << path;
//
// Thread-safety: logging from several threads is safe; each message reaches the sink whole.
// SetLogSink / SetLogLevel are safe to call at any time.
#pragma once

#include <functional>
#include <sstream>
#include <string>
#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::base {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3, kSilent = 4 };

std::string_view ToString(LogLevel level);
/// Parses "debug", "info", "warning", "error", "silent" (case-insensitive).
StatusOr<LogLevel> LogLevelFromString(std::string_view name);

using LogSink = std::function<void(LogLevel, const std::string&)>;

/// Replaces the sink; an empty function restores the default (stderr, "[posewatch LEVEL] msg").
void SetLogSink(LogSink sink);
/// Messages below `level` are dropped before they are formatted. Default: kInfo.
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
/// True when a message at `level` would be delivered.
bool LogEnabled(LogLevel level);
/// Delivers one message to the sink.
void LogMessageRaw(LogLevel level, const std::string& message);

namespace internal {
class LogMessage {
 public:
  explicit LogMessage(LogLevel level) : level_(level) {}
  ~LogMessage() { LogMessageRaw(level_, stream_.str()); }
  std::ostringstream& stream() { return stream_; }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};
}  // namespace internal

}  // namespace posewatch::base

/// POSEWATCH_LOG(kWarning) << "text"; — formatted only when the level is enabled.
#define POSEWATCH_LOG(level)                                                        \
  if (!::posewatch::base::LogEnabled(::posewatch::base::LogLevel::level)) {         \
  } else                                                                            \
    ::posewatch::base::internal::LogMessage(::posewatch::base::LogLevel::level).stream()
