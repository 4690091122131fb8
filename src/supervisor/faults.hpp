#pragma once
// Fault and stop-reason codes. The numbers are part of the PLC interface (StopReason and
// Warning input registers) and listed in docs/plc-interface.md.
#include <chrono>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

namespace picker {

enum class StopReason : uint16_t {
  kNone = 0,
  kStopCommand = 1,
  kAbortCommand = 2,
  kBinEmpty = 3,
  kTargetReached = 4,
  kPlcHeartbeatLost = 5,
  kEstop = 6,
  kCameraLost = 7,
  kCameraTimeout = 8,
  kRobotFault = 9,
  kRobotTimeout = 10,
  kGripperFault = 11,
  kGripperTimeout = 12,
  kPerceptionFailed = 13,
  kPerceptionTimeout = 14,
  kDeviceCheckFailed = 15,
  kShutdown = 16,
  kHoldCommand = 17,
  kSuspendCommand = 18,
  kDioLost = 19,
  kPartLost = 20,
  kNoGraspablePart = 21,
  kRobotLost = 22,
  kContentsNotRecognized = 23,
  kInternalError = 24,
  kCameraFault = 25,
  kBeltFault = 26,
  kBeltEmpty = 27,
};

enum class Warning : uint16_t {
  kNone = 0,
  kGraspFailed = 1,
  kPartHeldAtReset = 2,
  kNothingFound = 3,
  kPlcHeartbeatLost = 4,
  kEstopActive = 5,
  kGripperCommandRefused = 6,
  kContentsNotRecognized = 7,
  kBitMissed = 8,
  kBitRejected = 9,
};

struct StopReasonInfo {
  StopReason code;
  const char* text;
};
const std::vector<StopReasonInfo>& allStopReasons();
const char* text(StopReason r);

struct WarningInfo {
  Warning code;
  const char* text;
};
const std::vector<WarningInfo>& allWarnings();
const char* text(Warning w);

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
