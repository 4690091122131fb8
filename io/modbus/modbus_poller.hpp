#pragma once
// A device polled over Modbus TCP on a thread of its own (the remote I/O coupler, the belt drive):
// started once, restarted after an exception with the device reading as lost meanwhile, and
// waited for until its first good exchange.
#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <thread>

#include "core/error.hpp"
#include "core/guarded.hpp"

namespace picker {

// Starts `poll` on `thread` unless it runs already, and waits up to a second for `connected`;
// the error says `who` does not answer.
inline Status startPoller(std::thread& thread, std::atomic<bool>& quit, std::atomic<bool>& connected,
                          const char* component, const char* worker, std::function<void()> poll, const std::string& who) {
  if (!thread.joinable()) {
    quit = false;
    thread = std::thread([&quit, &connected, component, worker, poll = std::move(poll)] {
      while (!quit && !runGuarded(component, worker, poll)) {
        connected = false;
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
      }
    });
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (std::chrono::steady_clock::now() < deadline) {
    if (connected) return success();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return Error{who + " does not answer"};
}

}  // namespace picker
