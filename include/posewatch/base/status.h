// posewatch/base/status.h — error values for data, file and configuration failures.
//
// Failures that a user can cause (a bad file, a wrong flag, a missing key) are returned as a Status with a
// specific code and a message that names the file, the field, what was expected and what was found.
// Broken internal invariants throw; nothing here aborts.
//
//   base::StatusOr<Array> a = ReadNpy("joints.npy");
//   if (!a.ok()) return a.status();
//   POSEWATCH_ASSIGN_OR_RETURN(Array b, ReadNpy("b.npy"));
//   POSEWATCH_RETURN_IF_ERROR(WriteNpy("c.npy", b));
//
// Thread-safety: Status and StatusOr are values; distinct objects may be used from distinct threads.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace posewatch::base {

/// Error codes, modelled on absl::StatusCode. Tests assert the specific code.
enum class StatusCode {
  kOk = 0,
  kCancelled,           ///< the caller asked to stop (progress callback returned false, Ctrl-C)
  kInvalidArgument,     ///< a value, flag or option is out of its documented range
  kNotFound,            ///< a file, key or id does not exist
  kAlreadyExists,       ///< refusing to overwrite
  kFailedPrecondition,  ///< the system is not in a state where the call makes sense
  kOutOfRange,          ///< an index or size exceeds what the data holds
  kUnimplemented,       ///< a valid request this build does not support
  kDataLoss,            ///< a file is truncated, corrupt, or lies about its content
  kInternal,            ///< a dependency (LibTorch, OpenCV, libzip) failed unexpectedly
  kUnavailable,         ///< a resource (device, optional package) is not present on this machine
  kResourceExhausted,   ///< the disk is full or a file-size limit was reached while writing an output
};

/// "OK", "INVALID_ARGUMENT", ...
std::string_view ToString(StatusCode code);

class [[nodiscard]] Status {
 public:
  /// OK status.
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {
    if (code_ == StatusCode::kOk) message_.clear();
  }
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "INVALID_ARGUMENT: message" or "OK".
  std::string ToString() const;

  /// Returns a copy whose message is "context: message" (no-op on OK). Used to add the file name or stage.
  Status WithContext(std::string_view context) const;

  /// Explicitly ignores a status (documents intent at call sites that cannot act on failure).
  void IgnoreError() const {}

  friend bool operator==(const Status& a, const Status& b) {
    return a.code_ == b.code_ && a.message_ == b.message_;
  }

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

Status CancelledError(std::string message);
Status InvalidArgumentError(std::string message);
Status NotFoundError(std::string message);
Status AlreadyExistsError(std::string message);
Status FailedPreconditionError(std::string message);
Status OutOfRangeError(std::string message);
Status UnimplementedError(std::string message);
Status DataLossError(std::string message);
Status InternalError(std::string message);
Status UnavailableError(std::string message);
Status ResourceExhaustedError(std::string message);

/// Thrown by StatusOr::value() on a non-OK status: a programming error at the call site, not a data error.
class BadStatusOrAccess : public std::logic_error {
 public:
  explicit BadStatusOrAccess(const Status& s) : std::logic_error("StatusOr has no value: " + s.ToString()) {}
};

/// Either a value of T or a non-OK Status.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(const Status& status) : status_(status) {  // NOLINT(implicit)
    if (status_.ok()) status_ = InternalError("StatusOr constructed from OK status without a value");
  }
  StatusOr(Status&& status) : status_(std::move(status)) {  // NOLINT(implicit)
    if (status_.ok()) status_ = InternalError("StatusOr constructed from OK status without a value");
  }
  StatusOr(const T& value) : value_(value) {}        // NOLINT(implicit)
  StatusOr(T&& value) : value_(std::move(value)) {}  // NOLINT(implicit)

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  const T& value() const& {
    if (!ok()) throw BadStatusOrAccess(status_);
    return *value_;
  }
  T& value() & {
    if (!ok()) throw BadStatusOrAccess(status_);
    return *value_;
  }
  T&& value() && {
    if (!ok()) throw BadStatusOrAccess(status_);
    return std::move(*value_);
  }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }
  T value_or(T fallback) const { return ok() ? *value_ : std::move(fallback); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace posewatch::base

#define POSEWATCH_STATUS_CONCAT_INNER_(a, b) a##b
#define POSEWATCH_STATUS_CONCAT_(a, b) POSEWATCH_STATUS_CONCAT_INNER_(a, b)

/// Returns the status from the enclosing function when `expr` is not OK.
#define POSEWATCH_RETURN_IF_ERROR(expr)                               \
  do {                                                                \
    ::posewatch::base::Status posewatch_status_tmp_ = (expr);         \
    if (!posewatch_status_tmp_.ok()) return posewatch_status_tmp_;    \
  } while (false)

/// `POSEWATCH_ASSIGN_OR_RETURN(T x, MakeX());` declares/assigns x or returns the error.
#define POSEWATCH_ASSIGN_OR_RETURN(lhs, expr) \
  POSEWATCH_ASSIGN_OR_RETURN_IMPL_(POSEWATCH_STATUS_CONCAT_(posewatch_statusor_, __LINE__), lhs, expr)
#define POSEWATCH_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                                     \
  if (!tmp.ok()) return tmp.status();                    \
  lhs = std::move(tmp).value()
