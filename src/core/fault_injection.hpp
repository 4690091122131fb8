#pragma once
// Applies a device's named fault-injection flags (config `fault:` block) to its operations.
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include "core/config.hpp"
#include "core/error.hpp"

namespace picker {

class FaultInjector {
 public:
  explicit FaultInjector(FaultInjection f) : f_(f) {}

  Status onConnect(const std::string& device) const {
    if (f_.fail_on_connect)
      return Error{device + ": connection refused (fault injection fail_on_connect)", ErrorCode::kRefused};
    return success();
  }
  // Counts one operation. Sets `disconnect` when this operation is the one to vanish in. Throws in
  // operation throw_after_ops, as a driver's defect would: the station must survive it.
  Status onOperation(const std::string& device, bool* disconnect) {
    ++ops_;
    if (f_.throw_after_ops > 0 && ops_ == f_.throw_after_ops)
      throw std::runtime_error(device + ": operation " + std::to_string(ops_) +
                               " threw (fault injection throw_after_ops)");
    if (f_.disconnect_after_ops > 0 && ops_ == f_.disconnect_after_ops) {
      *disconnect = true;
      return Error{device + ": disconnected during operation " + std::to_string(ops_) +
                       " (fault injection disconnect_after_ops)",
                   ErrorCode::kDisconnected};
    }
    if (f_.fail_after_ops > 0 && ops_ >= f_.fail_after_ops)
      return Error{device + ": operation " + std::to_string(ops_) + " failed (fault injection fail_after_ops)"};
    return success();
  }
  // Blocking latency, for backends whose operation runs on a worker thread.
  void sleepLatency() const {
    if (f_.latency_ms > 0)
      std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(f_.latency_ms));
  }
  double latencyMs() const { return f_.latency_ms; }
  int operations() const { return ops_; }

 private:
  FaultInjection f_;
  int ops_ = 0;
};

}  // namespace picker
