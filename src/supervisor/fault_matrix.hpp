#pragma once
// The station's documented answer to each device fault: the state it reaches, the StopReason it
// reports, how soon, and what brings it back. docs/faults.md is generated from this table
// (`picker docs faults`), and tests/unit/supervisor/fault_matrix_test.cpp injects every row.
#include <string>
#include <vector>

#include "conveyor/conveyor_config.hpp"
#include "core/config.hpp"
#include "supervisor/faults.hpp"
#include "supervisor/packml.hpp"

namespace picker {

// How soon the state is reached, from the moment the fault shows, in station time.
enum class FaultBound {
  kTick,              // the next tick
  kStepTimeout,       // cycle.step_timeout_ms (the Reset device check)
  kScanTimeout,       // perception.timeout_ms + camera.capture_timeout_ms
  kMoveTimeout,       // robot.move_timeout_ms
  kGripperTimeout,    // gripper.command_timeout_ms
  kHeartbeatTimeout,  // plc.heartbeat_timeout_ms (wall clock)
  kRobotDeadline,     // robot.dds.deadline_ms (wall clock)
  kFrameTimeout,      // conveyor.camera.capture_timeout_ms + a second of vision
  kBeltStall,         // conveyor.belt.stall_timeout_ms
};

struct FaultCase {
  const char* id;      // device.fault, for tests and the docs' anchors
  const char* device;
  const char* fault;
  const char* when;
  packml::State state;  // reached, and held until the recovery
  StopReason reason;
  FaultBound within;
  const char* recovery;
};

const std::vector<FaultCase>& faultMatrix();
// The conveyor station's own devices (tests/unit/conveyor/conveyor_station_test.cpp injects them);
// its robot, gripper, DIO and PLC link are the bin station's, handled by the same code.
const std::vector<FaultCase>& conveyorFaultMatrix();
const char* text(FaultBound b);
// `conveyor`: the conveyor section, for its bounds.
double boundMs(FaultBound b, const StationConfig& c, const conveyor::ConveyorConfig* conveyor = nullptr);
std::string faultMatrixMarkdown();

}  // namespace picker
