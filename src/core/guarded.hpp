#pragma once
// A worker thread's body behind one catch. An exception that leaves a std::thread's function ends
// the process (std::terminate); here it is logged with the worker's name and ends only that call,
// so the worker can mark its device lost and start again.
#include <exception>
#include <string>

#include "core/log.hpp"

namespace picker {

// True when `body` returned, false when it threw (and the exception was logged).
template <class F>
bool runGuarded(const std::string& component, const std::string& worker, F&& body) noexcept {
  try {
    body();
    return true;
  } catch (const std::exception& e) {
    log::error(component, worker + ": exception: " + e.what());
  } catch (...) {
    log::error(component, worker + ": unknown exception");
  }
  return false;
}

}  // namespace picker
