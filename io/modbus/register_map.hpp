#pragma once
// The PLC register map: the station's public interface. This one table generates the server's
// mapping sizes and write checks, the tests, and docs/plc-interface.md.
#include <cstdint>
#include <string>
#include <vector>

#include "core/plc_codes.hpp"

namespace picker::plc {

enum class Table { kCoil, kDiscreteInput, kInputRegister, kHoldingRegister };
enum class Kind { kBit, kU16, kU32, kF32x6, kU16List };

struct Entry {
  Table table;
  int address;  // 0-based
  int words;    // registers (or bits) occupied
  Kind kind;
  const char* name;
  const char* meaning;
  int min = 0;      // writable holding registers: allowed range; -1 max = set at run time
  int max = 65535;
};

// Holding registers (PLC writes).
namespace hr {
constexpr int kCntrlCmd = 0, kCmdSeq = 1, kUnitMode = 2, kPartId = 3, kTargetCount = 4,
              kPlaceSlot = 5, kGripperCmd = 6, kGripperSeq = 7, kPlcHeartbeat = 8;
constexpr int kCount = 9;
}  // namespace hr

// Input registers (station status).
namespace ir {
constexpr int kStateCurrent = 0, kUnitModeCurrent = 1, kCmdAck = 2, kCmdResult = 3,
              kStopReason = 4, kWarning = 5, kHeartbeat = 6, kPartsPlaced = 7, kPartsFailed = 9,
              kCycles = 11, kPartsSeen = 13, kCycleTimeMs = 14, kPerceptionTimeMs = 15,
              kGripperState = 16, kGripperAck = 17, kGripperResult = 18, kPartIdCurrent = 19,
              kLastGraspPose = 20, kLastScore = 32, kBinsExchanged = 33,
              // Conveyor stations (0 on a bin station).
              kBeltSpeed = 35, kBitsMissed = 36, kBitsRejected = 38, kLastClass = 40, kLastAngle = 41,
              kLastHeading = 42, kBitsTracked = 43, kClassPlaced = 44,
              // Both kinds.
              kCycleRobotMs = 60, kCycleGripperMs = 61,
              // Bin stations (0 on a conveyor).
              kPushes = 62;
constexpr int kClassPlacedWords = 16;
constexpr int kCount = 64;
}  // namespace ir

namespace coil {
constexpr int kReset = 0, kStart = 1, kStop = 2, kHold = 3, kUnhold = 4, kSuspend = 5,
              kUnsuspend = 6, kAbort = 7, kClear = 8, kBinExchanged = 9, kGripperOpen = 16, kGripperClose = 17;
constexpr int kCount = 18;
}  // namespace coil

namespace di {
constexpr int kReady = 0, kRunning = 1, kHeld = 2, kSuspended = 3, kComplete = 4, kStopped = 5,
              kAborted = 6, kPartInGripper = 7, kGripperOpen = 8, kGripperClosed = 9,
              kHeartbeatBit = 10, kRobotMoving = 11, kCameraOk = 12, kRobotOk = 13,
              kWarningActive = 14;
constexpr int kCount = 15;
}  // namespace di


const std::vector<Entry>& registerMap();
const Entry* find(Table table, int address);

// Writable value limits that depend on the station (number of parts, place poses).
struct WriteLimits {
  int part_count = 1;
  int place_slot_count = 1;
};
// True when `value` may be written to holding register `address`.
bool holdingValueAllowed(int address, uint16_t value, const WriteLimits& limits);

// Markdown for docs/plc-interface.md, from the table and the code lists.
std::string interfaceMarkdown();

}  // namespace picker::plc
