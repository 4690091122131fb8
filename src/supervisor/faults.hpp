#pragma once
// The fault log: each stop or fault with its code, component and time. The codes are in
// core/plc_codes.hpp.
#include <chrono>
#include <deque>
#include <string>

#include "core/plc_codes.hpp"

namespace picker {

struct Fault {
  StopReason code = StopReason::kNone;
  std::string text;
  std::string component;
  std::chrono::system_clock::time_point time;
};

// Bounded: the oldest fault goes first.
class FaultLog {
 public:
  explicit FaultLog(size_t capacity) : capacity_(capacity) {}
  void add(Fault f) {
    if (faults_.size() == capacity_) faults_.pop_front();
    faults_.push_back(std::move(f));
  }
  const std::deque<Fault>& entries() const { return faults_; }

 private:
  size_t capacity_;
  std::deque<Fault> faults_;
};

}  // namespace picker
