#include "supervisor/fault_matrix.hpp"

#include <iterator>
#include <sstream>

namespace picker {

const std::vector<FaultCase>& faultMatrix() {
  using packml::State;
  using B = FaultBound;
  using R = StopReason;
  static const char* kClearReset = "Clear (Aborted to Stopped), then Reset: the device check connects again";
  static const std::vector<FaultCase> m = {
      {"camera.connect", "camera", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"camera.timeout", "camera", "stops answering: a capture never returns", "during a scan", State::kAborted,
       R::kCameraTimeout, B::kScanTimeout, "once the capture returns: Clear, then Reset"},
      {"camera.drop", "camera", "drops mid-operation", "during a scan", State::kAborted, R::kCameraLost, B::kTick,
       kClearReset},
      {"camera.garbage", "camera", "answers garbage: a depth image of the wrong size", "during a scan",
       State::kAborted, R::kCameraFault, B::kTick, "Clear, then Reset"},
      {"camera.throw", "camera", "throws an exception inside the capture (on the scan's thread)", "during a scan",
       State::kAborted, R::kCameraFault, B::kTick, "Clear, then Reset; pickerd stays up"},
      {"perception.throw", "perception", "throws an exception inside the pipeline (on the scan's thread)",
       "during a scan", State::kAborted, R::kPerceptionFailed, B::kTick,
       "the scan is saved; Clear, then Reset; pickerd stays up"},
      {"robot.connect", "robot", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"robot.timeout", "robot", "stops answering: a move never ends", "during a move", State::kAborted,
       R::kRobotTimeout, B::kMoveTimeout, "Clear (the robot is told to stop), then Reset homes it"},
      {"robot.drop", "robot", "drops mid-operation", "during a move", State::kAborted, R::kRobotLost, B::kTick,
       kClearReset},
      {"robot.fault", "robot", "reports a fault (protective stop)", "during a move", State::kAborted,
       R::kRobotFault, B::kTick, "Clear asks the robot to clear its fault, then Reset"},
      {"robot.garbage", "robot", "answers garbage: a NaN pose", "in Execute", State::kAborted, R::kRobotFault,
       B::kTick, "once the robot reports a finite pose: Clear, then Reset"},
      {"robot.throw", "robot", "throws an exception from its status (on the supervisor's tick)", "in Execute",
       State::kAborted, R::kRobotFault, B::kTick,
       "logged once, however often it throws; once it stops: Clear, then Reset; pickerd stays up"},
      {"robot.part_in_gripper", "robot", "drops mid-operation while the gripper holds a part",
       "carrying a part", State::kAborted, R::kRobotLost, B::kTick,
       "PartInGripper stays 1 and the gripper stays closed; Clear, then Reset (Warning 2, part held) keeps "
       "it closed until the PLC opens it with GripperCmd"},
      {"gripper.connect", "gripper", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"gripper.timeout", "gripper", "stops answering: a close never ends", "during a grasp", State::kAborted,
       R::kGripperTimeout, B::kGripperTimeout, "Clear, then Reset opens it"},
      {"gripper.drop", "gripper", "drops mid-operation", "during a grasp", State::kAborted, R::kGripperFault,
       B::kTick, kClearReset},
      {"gripper.throw", "gripper", "throws an exception from its close (on the supervisor's tick)", "during a grasp",
       State::kAborted, R::kGripperFault, B::kTick, "Clear, then Reset opens it; pickerd stays up"},
      {"dio.connect", "DIO coupler", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"dio.drop", "DIO coupler", "drops mid-operation", "in Execute", State::kAborted, R::kDioLost, B::kTick,
       kClearReset},
      {"plc.heartbeat", "PLC link", "stops answering: the heartbeat stops", "in Execute", State::kHeld,
       R::kPlcHeartbeatLost, B::kHeartbeatTimeout,
       "plc.heartbeat_loss_action (hold, the default; stop or abort): the heartbeat again, then Unhold"},
      {"plc.garbage", "PLC link", "answers garbage: a corrupt Modbus frame", "in Execute", State::kExecute,
       R::kNone, B::kTick, "none needed: that connection is closed and the station runs on"},
      {"plc.throw", "PLC link", "throws an exception inside the Modbus server (on its thread)", "in Execute",
       State::kHeld, R::kPlcInterfaceFault, B::kTick,
       "the server serves again at once, and the PLC reconnects; as for a lost heartbeat, "
       "plc.heartbeat_loss_action (hold, the default; stop or abort) decides: then Unhold; pickerd stays up"},
      {"dds.connect", "DDS robot link", "fails to connect: no robot answers", "at Reset", State::kAborted,
       R::kDeviceCheckFailed, B::kStepTimeout, kClearReset},
      {"dds.silence", "DDS robot link", "stops answering: no robot state within the deadline", "in Execute",
       State::kAborted, R::kRobotLost, B::kRobotDeadline, "once the robot publishes again: Clear, then Reset"},
      {"dds.garbage", "DDS robot link", "answers garbage: a robot state with a NaN pose", "in Execute", State::kAborted,
       R::kRobotFault, B::kTick,
       "Clear (later good states alone do not clear it), then Reset"},
      {"dds.throw", "DDS robot link", "throws an exception inside the robot's link server (its robot driver, on the "
       "server's thread)", "in Execute", State::kAborted, R::kRobotFault, B::kTick,
       "the robot stops and its link reports the fault; Clear clears it, then Reset"},
  };
  return m;
}

const std::vector<FaultCase>& conveyorFaultMatrix() {
  using packml::State;
  using B = FaultBound;
  using R = StopReason;
  static const char* kClearReset = "Clear (Aborted to Stopped), then Reset: the device check connects again";
  static const std::vector<FaultCase> m = {
      {"camera2d.connect", "2D camera", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"camera2d.timeout", "2D camera", "stops answering: a capture never returns", "in Execute", State::kAborted,
       R::kCameraTimeout, B::kFrameTimeout,
       "once the capture returns: Clear, then Reset (Start is refused with the same reason until it has)"},
      {"camera2d.drop", "2D camera", "drops mid-operation", "in Execute", State::kAborted, R::kCameraLost, B::kTick,
       kClearReset},
      {"camera2d.garbage", "2D camera", "answers garbage: an image of another size than conveyor.camera.image_size",
       "in Execute", State::kAborted, R::kCameraFault, B::kTick, "once the images are right: Clear, then Reset"},
      {"camera2d.throw", "2D camera", "throws an exception inside the vision worker", "in Execute", State::kAborted,
       R::kPerceptionFailed, B::kTick, "Clear, then Reset: pickerd stays up and a new worker starts"},
      {"belt.connect", "belt drive", "fails to connect", "at Reset", State::kAborted, R::kDeviceCheckFailed,
       B::kStepTimeout, kClearReset},
      {"belt.drop", "belt drive", "drops mid-operation", "in Execute", State::kAborted, R::kBeltFault, B::kTick,
       kClearReset},
      {"belt.fault", "belt drive", "reports a fault (a drive trip)", "in Execute", State::kAborted, R::kBeltFault,
       B::kTick, "Clear, then Reset: the device check connects the drive again, which clears its fault"},
      {"belt.stall", "belt drive", "stops answering: the drive runs but the encoder counts no travel", "in Execute",
       State::kAborted, R::kBeltFault, B::kBeltStall, "once the encoder counts again: Clear, then Reset"},
      {"belt.throw", "belt drive", "throws an exception in its driver", "in Execute", State::kAborted, R::kBeltFault,
       B::kTick, kClearReset},
  };
  return m;
}

const char* name(Component c) {
  switch (c) {
    case Component::kCamera: return "camera";
    case Component::kPerception: return "perception";
    case Component::kRobot: return "robot";
    case Component::kGripper: return "gripper";
    case Component::kDio: return "dio";
    case Component::kBelt: return "belt";
    case Component::kPlc: return "plc";
  }
  return "?";
}

StopReason stopReasonFor(Component c, ErrorCode code) {
  using R = StopReason;
  using E = ErrorCode;
  switch (c) {
    case Component::kCamera:
      return code == E::kDisconnected ? R::kCameraLost : code == E::kTimeout ? R::kCameraTimeout : R::kCameraFault;
    case Component::kPerception: return code == E::kTimeout ? R::kPerceptionTimeout : R::kPerceptionFailed;
    case Component::kRobot:
      return code == E::kDisconnected ? R::kRobotLost : code == E::kTimeout ? R::kRobotTimeout : R::kRobotFault;
    case Component::kGripper: return code == E::kTimeout ? R::kGripperTimeout : R::kGripperFault;
    case Component::kDio: return R::kDioLost;
    case Component::kBelt: return R::kBeltFault;
    case Component::kPlc: return R::kPlcInterfaceFault;
  }
  return R::kInternalError;
}

const char* text(FaultBound b) {
  switch (b) {
    case FaultBound::kTick: return "the next tick";
    case FaultBound::kStepTimeout: return "`cycle.step_timeout_ms`";
    case FaultBound::kScanTimeout: return "`perception.timeout_ms` + `camera.capture_timeout_ms` (wall clock)";
    case FaultBound::kMoveTimeout: return "`robot.move_timeout_ms`";
    case FaultBound::kGripperTimeout: return "`gripper.command_timeout_ms`";
    case FaultBound::kHeartbeatTimeout: return "`plc.heartbeat_timeout_ms`";
    case FaultBound::kRobotDeadline: return "`robot.dds.deadline_ms`";
    case FaultBound::kFrameTimeout: return "`conveyor.camera.capture_timeout_ms` + 1 s of the vision's own (wall clock)";
    case FaultBound::kBeltStall: return "`conveyor.belt.stall_timeout_ms`";
  }
  return "?";
}

double boundMs(FaultBound b, const StationConfig& c, const conveyor::ConveyorConfig* conveyor) {
  switch (b) {
    case FaultBound::kTick: return c.tick_ms;
    case FaultBound::kStepTimeout: return c.cycle.step_timeout_ms;
    case FaultBound::kScanTimeout: return c.perception.timeout_ms + c.camera.capture_timeout_ms;
    case FaultBound::kMoveTimeout: return c.robot.move_timeout_ms;
    case FaultBound::kGripperTimeout: return c.gripper.command_timeout_ms;
    case FaultBound::kHeartbeatTimeout: return c.plc.heartbeat_timeout_ms;
    case FaultBound::kRobotDeadline: return c.robot.dds.deadline_ms;
    case FaultBound::kFrameTimeout: return conveyor ? conveyor->camera.capture_timeout_ms + 1000 * c.sim.time_scale : 0;
    case FaultBound::kBeltStall: return conveyor ? conveyor->belt.stall_timeout_ms : 0;
  }
  return 0;
}

std::string faultMatrixMarkdown() {
  std::ostringstream o;
  const auto table = [&](const std::vector<FaultCase>& rows) {
    o << "| id | device | fault | when | state | StopReason | within | recovery |\n|---|---|---|---|---|---|---|---|\n";
    for (const auto& f : rows)
      o << "| `" << f.id << "` | " << f.device << " | " << f.fault << " | " << f.when << " | "
        << packml::name(f.state) << " | " << static_cast<int>(f.reason) << " " << text(f.reason) << " | "
        << text(f.within) << " | " << f.recovery << " |\n";
  };
  o << "# Fault matrix\n\nGenerated by `picker docs faults` from the table in `src/supervisor/fault_matrix.cpp`;\n"
    << "`tests/unit/supervisor/fault_matrix_test.cpp` injects every row and checks it. Do not edit by hand.\n\n"
    << "Every row also holds, and is checked: no crash; the StopReason with its fault-log entry;\n"
    << "recovery without restarting pickerd, placing parts again; the counters consistent\n"
    << "(PartsPlaced + PartsFailed = grasp attempts, plus one while PartInGripper is 1); a part in the\n"
    << "gripper is never released by the fault (PartInGripper stays 1 until the PLC opens the gripper).\n"
    << "Times are in station time (`sim.time_scale` shortens them in the simulator), except the scan's,\n"
    << "the PLC heartbeat's and the DDS deadline's, which are wall clock.\n\n";
  table(faultMatrix());
  o << "\n## Conveyor station\n\n"
    << "A conveyor station (`station.kind: conveyor`) has the robot, gripper, DIO and PLC rows above,\n"
    << "handled by the same supervisor code. Its own devices, the 2D camera and the belt, are these\n"
    << "(`tests/unit/conveyor/conveyor_station_test.cpp` injects each into the station as pickerd builds\n"
    << "it from firmware_cfg/conveyor.yaml and checks it as above; the belt also stops with the fault):\n\n";
  table(conveyorFaultMatrix());
  o << "\n## From a device's error to the StopReason\n\n"
    << "A device or stage that fails says what kind of failure it saw (`ErrorCode` in\n"
    << "`src/core/error.hpp`); `stopReasonFor` in `src/supervisor/fault_matrix.cpp` turns it into the\n"
    << "StopReason. An exception thrown inside a device call or a worker thread is caught there and is\n"
    << "the `exception` kind, named with its component in the fault log.\n\n| component |";
  const ErrorCode codes[] = {ErrorCode::kFailed, ErrorCode::kDisconnected, ErrorCode::kTimeout, ErrorCode::kRefused,
                             ErrorCode::kBadData, ErrorCode::kException};
  for (const ErrorCode e : codes) o << " " << name(e) << " |";
  o << "\n|---|";
  for (size_t i = 0; i < std::size(codes); ++i) o << "---|";
  o << "\n";
  for (const Component c : {Component::kCamera, Component::kPerception, Component::kRobot, Component::kGripper,
                            Component::kDio, Component::kBelt, Component::kPlc}) {
    o << "| " << name(c) << " |";
    for (const ErrorCode e : codes) o << " " << static_cast<int>(stopReasonFor(c, e)) << " |";
    o << "\n";
  }
  o << "\nThe numbers are StopReason codes (docs/plc-interface.md). A failure at Reset's device check\n"
    << "is 15 (device check failed) whatever its kind, with the device's text.\n";
  o << "\nThe Modbus server's own answers to bad frames (exception codes, dropped connections, byte and\n"
    << "idle timeouts) are in docs/plc-interface.md.\n";
  return o.str();
}

}  // namespace picker
