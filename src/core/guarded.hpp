#pragma once
// Exceptions stopped where they would otherwise escape: a worker thread's body (an exception that
// leaves a std::thread's function ends the process), and every call into a device (a driver's
// defect becomes that device's error, with its component, instead of the supervisor's).
#include <exception>
#include <mutex>
#include <string>

#include "core/error.hpp"
#include "core/log.hpp"

namespace picker {

// True when `body` returned, false when it threw (and the exception was logged, and its text put
// in `what` where given).
template <class F>
bool runGuarded(const std::string& component, const std::string& worker, F&& body, std::string* what = nullptr) noexcept {
  std::string text;
  try {
    body();
    return true;
  } catch (const std::exception& e) {
    text = e.what();
  } catch (...) {
    text = "unknown exception";
  }
  log::error(component, worker + ": exception: " + text);
  if (what) *what = text;
  return false;
}

// Calls into one device, each behind a catch. A call that throws gives back what `on_exception`
// makes of the text "<component>: exception in <call>: <what>"; the text is logged when it differs
// from the last one logged, so a status read that throws every tick logs once. Any thread.
class ExceptionGuard {
 public:
  explicit ExceptionGuard(std::string component) : component_(std::move(component)) {}

  template <class F, class OnException>
  auto call(const char* what, F&& body, OnException&& on_exception) noexcept -> decltype(body()) {
    try {
      return body();
    } catch (const std::exception& e) {
      return on_exception(noted(what, e.what()));
    } catch (...) {
      return on_exception(noted(what, "unknown exception"));
    }
  }
  // For calls that return Status or Expected<T>: the exception is an Error of code kException.
  template <class F>
  auto call(const char* what, F&& body) noexcept -> decltype(body()) {
    return call(what, std::forward<F>(body), [](std::string text) { return Error{std::move(text), ErrorCode::kException}; });
  }
  // For calls that return nothing.
  template <class F>
  void run(const char* what, F&& body) noexcept {
    call(what, std::forward<F>(body), [](const std::string&) {});
  }

 private:
  std::string noted(const char* what, const std::string& exception) {
    std::string text = std::string("exception in ") + what + ": " + exception;
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      if (text != last_) log::error(component_, text);
      last_ = text;
    } catch (...) {  // logging must not throw out of the catch
    }
    return component_ + ": " + text;
  }
  const std::string component_;
  std::mutex mutex_;
  std::string last_;
};

}  // namespace picker
