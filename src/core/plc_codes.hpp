#pragma once
// The codes a PLC reads: PackML state, command and unit mode numbers, StopReason, Warning,
// GripperState and CmdResult. Both sides include this one header: the supervisor that sets them and
// the register map (io/modbus) that publishes and documents them. The numbers are the PLC interface
// (docs/plc-interface.md is generated from these lists): never renumber one.
#include <cstdint>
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
  kPlcInterfaceFault = 28,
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

// The gripper as the GripperState input register reports it.
enum class GripperState : int {
  kUnknown = 0, kOpen = 1, kClosedEmpty = 2, kHolding = 3, kMoving = 4, kFault = 5,
};

}  // namespace picker

namespace picker::packml {

enum class State : int {
  kClearing = 1, kStopped = 2, kStarting = 3, kIdle = 4, kSuspended = 5, kExecute = 6,
  kStopping = 7, kAborting = 8, kAborted = 9, kHolding = 10, kHeld = 11, kUnholding = 12,
  kSuspending = 13, kUnsuspending = 14, kResetting = 15, kCompleting = 16, kComplete = 17,
};
constexpr int kStateCount = 17;

enum class Command : int {
  kReset = 1, kStart = 2, kStop = 3, kHold = 4, kUnhold = 5, kSuspend = 6, kUnsuspend = 7,
  kAbort = 8, kClear = 9,
};
constexpr int kCommandCount = 9;

enum class UnitMode : int { kProduction = 1, kMaintenance = 2, kManual = 3 };

const char* name(State s);
const char* name(Command c);
const char* name(UnitMode m);
bool validState(int v);
bool validCommand(int v);
bool validUnitMode(int v);

}  // namespace picker::packml

namespace picker::plc {

// CmdResult / GripperResult values.
enum class CommandResult : uint16_t { kAccepted = 0, kRejectedInState = 1, kInvalidValue = 2 };

}  // namespace picker::plc
