#pragma once
// Expected failures are returned, never thrown across component boundaries (STYLE.md).
#include <cassert>
#include <cstdint>
#include <string>
#include <utility>
#include <variant>

namespace picker {

// What kind of failure an Error is, for whoever decides what to do about it: the supervisor maps
// a device's code to the StopReason the PLC reads (stopReasonFor, supervisor/fault_matrix.cpp), so that a lost
// device, a timeout and a fault are told apart by the device that saw them, not guessed later.
enum class ErrorCode : uint8_t {
  kFailed = 0,        // failed; nothing more is known
  kDisconnected = 1,  // the device or its link is gone
  kTimeout = 2,       // no answer in time
  kRefused = 3,       // the device refused the connection or the command
  kBadData = 4,       // the device answered, with data that cannot be used
  kException = 5,     // code threw: caught at a device call or a thread's entry
};
struct Error {
  std::string message;
  ErrorCode code = ErrorCode::kFailed;
};

template <typename T>
class Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Expected(Error error) : v_(std::move(error)) {}  // NOLINT
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() {
    assert(ok());
    return std::get<0>(v_);
  }
  const T& value() const {
    assert(ok());
    return std::get<0>(v_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() { return value(); }
  const Error& error() const {
    assert(!ok());
    return std::get<1>(v_);
  }

 private:
  std::variant<T, Error> v_;
};

// For operations that return nothing but may fail.
struct Ok {};
using Status = Expected<Ok>;
inline Status success() { return Ok{}; }

// `e` with `context` before its message and its code kept, for a caller that says where.
inline Error prefixed(const std::string& context, const Error& e) { return Error{context + e.message, e.code}; }

inline const char* name(ErrorCode c) {
  switch (c) {
    case ErrorCode::kFailed: return "failed";
    case ErrorCode::kDisconnected: return "disconnected";
    case ErrorCode::kTimeout: return "timeout";
    case ErrorCode::kRefused: return "refused";
    case ErrorCode::kBadData: return "bad data";
    case ErrorCode::kException: return "exception";
  }
  return "failed";
}

}  // namespace picker
