// Expected failures as values: a Status (code + one-line message) and StatusOr<T>.
//
// No exception crosses a public nrt API. Messages are complete sentences fragments that a tool
// can print as "nrt-track: <message>"; they name the file and the problem, e.g.
// "clip.mp4: no video stream".
#pragma once

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>

namespace nrt {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // Bad options or bad user input (points, sizes, flags).
  kNotFound,         // A file or stream that does not exist.
  kIoError,          // Reading or writing failed (permissions, disk, codec I/O).
  kCorruptData,      // A file exists but its content is malformed.
  kUnsupported,      // A valid input that nrt does not handle (codec, pixel format).
  kOutOfRange,       // An index past the end (a frame number, a texton).
  kCancelled,        // A progress callback asked to stop.
  kInternal,         // A library call failed in a way that is not the input's fault.
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // "kind: message", for logs; tools print message() alone.
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) {
  return Status(StatusCode::kInvalidArgument, std::move(m));
}
inline Status NotFound(std::string m) { return Status(StatusCode::kNotFound, std::move(m)); }
inline Status IoError(std::string m) { return Status(StatusCode::kIoError, std::move(m)); }
inline Status CorruptData(std::string m) { return Status(StatusCode::kCorruptData, std::move(m)); }
inline Status Unsupported(std::string m) { return Status(StatusCode::kUnsupported, std::move(m)); }
inline Status OutOfRange(std::string m) { return Status(StatusCode::kOutOfRange, std::move(m)); }
inline Status Cancelled(std::string m) { return Status(StatusCode::kCancelled, std::move(m)); }
inline Status Internal(std::string m) { return Status(StatusCode::kInternal, std::move(m)); }

// Either a value or a non-OK Status. Accessing the value of an error is a broken invariant.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design.
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design.
    if (status_.ok()) status_ = Internal("StatusOr constructed from an OK Status without a value");
  }

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  T& value() & {
    CheckHasValue();
    return *value_;
  }
  const T& value() const& {
    CheckHasValue();
    return *value_;
  }
  T&& value() && {
    CheckHasValue();
    return std::move(*value_);
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  void CheckHasValue() const {
    if (!value_) {
      std::fprintf(stderr, "nrt: StatusOr accessed without a value: %s\n", status_.message().c_str());
      std::abort();
    }
  }

  Status status_;
  std::optional<T> value_;
};

}  // namespace nrt

// Returns early from the enclosing function when `expr` yields a non-OK Status.
#define NRT_RETURN_IF_ERROR(expr)              \
  do {                                         \
    ::nrt::Status nrt_status_ = (expr);        \
    if (!nrt_status_.ok()) return nrt_status_; \
  } while (false)

#define NRT_CONCAT_INNER_(a, b) a##b
#define NRT_CONCAT_(a, b) NRT_CONCAT_INNER_(a, b)
// `NRT_ASSIGN_OR_RETURN(auto x, MakeX());` binds the value or returns the error.
#define NRT_ASSIGN_OR_RETURN(lhs, expr) \
  NRT_ASSIGN_OR_RETURN_IMPL_(NRT_CONCAT_(nrt_status_or_, __LINE__), lhs, expr)
#define NRT_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return tmp.status();              \
  lhs = std::move(tmp).value()
