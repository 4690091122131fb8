#pragma once
// The fault log: each stop or fault with its code, component and time. The codes are in
// core/plc_codes.hpp.
#include <chrono>
#include <deque>
#include <string>

#include "core/error.hpp"
#include "core/plc_codes.hpp"

namespace picker {

// Who returned an Error, for the StopReason it maps to.
enum class Component { kCamera, kPerception, kRobot, kGripper, kDio, kBelt, kPlc };
const char* name(Component c);
// The StopReason a component's Error stops the station with: the device that saw the failure says
// what kind it was (core/error.hpp), and this one table (fault_matrix.cpp, documented in docs/faults.md) turns that into the code the PLC reads.
StopReason stopReasonFor(Component c, ErrorCode code);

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
