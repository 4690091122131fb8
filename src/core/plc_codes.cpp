#include "core/plc_codes.hpp"

namespace picker {

const std::vector<StopReasonInfo>& allStopReasons() {
  static const std::vector<StopReasonInfo> v = {
      {StopReason::kNone, "none"},
      {StopReason::kStopCommand, "stop commanded"},
      {StopReason::kAbortCommand, "abort commanded"},
      {StopReason::kBinEmpty, "bin empty"},
      {StopReason::kTargetReached, "target count reached"},
      {StopReason::kPlcHeartbeatLost, "PLC heartbeat lost"},
      {StopReason::kEstop, "E-stop"},
      {StopReason::kCameraLost, "camera lost"},
      {StopReason::kCameraTimeout, "camera timeout"},
      {StopReason::kRobotFault, "robot fault"},
      {StopReason::kRobotTimeout, "robot timeout"},
      {StopReason::kGripperFault, "gripper fault"},
      {StopReason::kGripperTimeout, "gripper timeout"},
      {StopReason::kPerceptionFailed, "perception failed"},
      {StopReason::kPerceptionTimeout, "perception timeout"},
      {StopReason::kDeviceCheckFailed, "device check failed at reset"},
      {StopReason::kShutdown, "service shutdown"},
      {StopReason::kHoldCommand, "hold commanded"},
      {StopReason::kSuspendCommand, "suspend commanded"},
      {StopReason::kDioLost, "digital I/O lost"},
      {StopReason::kPartLost, "part lost from the gripper"},
      {StopReason::kNoGraspablePart, "parts seen but none graspable"},
      {StopReason::kRobotLost, "robot lost (no state from the robot)"},
      {StopReason::kContentsNotRecognized, "bin not empty but no part recognized (scan saved; check the part recipe)"},
      {StopReason::kInternalError, "internal error: an exception in the station software (text in the fault log)"},
      {StopReason::kCameraFault, "camera fault: a malformed image (its size, type or intrinsics), or a capture error"},
      {StopReason::kBeltFault, "conveyor belt drive lost or in fault"},
      {StopReason::kBeltEmpty, "no bit on the belt for conveyor.empty_belt_s (conveyor station)"},
      {StopReason::kPlcInterfaceFault,
       "PLC interface fault: the Modbus server threw and restarted, dropping every connection (a request may be lost)"},
  };
  return v;
}

const char* text(StopReason r) {
  for (const auto& i : allStopReasons())
    if (i.code == r) return i.text;
  return "?";
}

const std::vector<WarningInfo>& allWarnings() {
  static const std::vector<WarningInfo> v = {
      {Warning::kNone, "none"},
      {Warning::kGraspFailed, "last grasp attempt failed"},
      {Warning::kPartHeldAtReset, "a part is in the gripper: open it in Idle to remove it"},
      {Warning::kNothingFound, "last scan found no graspable part"},
      {Warning::kPlcHeartbeatLost, "PLC heartbeat lost"},
      {Warning::kEstopActive, "E-stop still open"},
      {Warning::kGripperCommandRefused, "gripper command refused: robot moving"},
      {Warning::kContentsNotRecognized, "last scan saw contents in the bin but recognized no part"},
      {Warning::kBitMissed, "a bit left the robot's reach unpicked (counted in BitsMissed)"},
      {Warning::kBitRejected, "a bit went to the reject slot: no slot for its class, or its class unsure"},
  };
  return v;
}

const char* text(Warning w) {
  for (const auto& i : allWarnings())
    if (i.code == w) return i.text;
  return "?";
}

}  // namespace picker

namespace picker::packml {

const char* name(State s) {
  switch (s) {
    case State::kClearing: return "Clearing";
    case State::kStopped: return "Stopped";
    case State::kStarting: return "Starting";
    case State::kIdle: return "Idle";
    case State::kSuspended: return "Suspended";
    case State::kExecute: return "Execute";
    case State::kStopping: return "Stopping";
    case State::kAborting: return "Aborting";
    case State::kAborted: return "Aborted";
    case State::kHolding: return "Holding";
    case State::kHeld: return "Held";
    case State::kUnholding: return "Unholding";
    case State::kSuspending: return "Suspending";
    case State::kUnsuspending: return "Unsuspending";
    case State::kResetting: return "Resetting";
    case State::kCompleting: return "Completing";
    case State::kComplete: return "Complete";
  }
  return "?";
}

const char* name(Command c) {
  switch (c) {
    case Command::kReset: return "Reset";
    case Command::kStart: return "Start";
    case Command::kStop: return "Stop";
    case Command::kHold: return "Hold";
    case Command::kUnhold: return "Unhold";
    case Command::kSuspend: return "Suspend";
    case Command::kUnsuspend: return "Unsuspend";
    case Command::kAbort: return "Abort";
    case Command::kClear: return "Clear";
  }
  return "?";
}

const char* name(UnitMode m) {
  switch (m) {
    case UnitMode::kProduction: return "Production";
    case UnitMode::kMaintenance: return "Maintenance";
    case UnitMode::kManual: return "Manual";
  }
  return "?";
}

bool validState(int v) { return v >= 1 && v <= kStateCount; }
bool validCommand(int v) { return v >= 1 && v <= kCommandCount; }
bool validUnitMode(int v) { return v >= 1 && v <= 3; }

}  // namespace picker::packml
