#include "io/modbus/register_map.hpp"

#include <sstream>

#include "core/plc_codes.hpp"

namespace picker::plc {

const std::vector<Entry>& registerMap() {
  using T = Table;
  using K = Kind;
  static const std::vector<Entry> m = {
      {T::kHoldingRegister, hr::kCntrlCmd, 1, K::kU16, "CntrlCmd", "PackML command 0..9 (0 none)", 0, 9},
      {T::kHoldingRegister, hr::kCmdSeq, 1, K::kU16, "CmdSeq", "the command in 0 (and the mode in 2) is latched when this value changes", 0, 65535},
      {T::kHoldingRegister, hr::kUnitMode, 1, K::kU16, "UnitMode", "1 Production, 2 Maintenance, 3 Manual", 1, 3},
      {T::kHoldingRegister, hr::kPartId, 1, K::kU16, "PartId", "which configured part (recipe) to pick; latched at Start", 0, -1},
      {T::kHoldingRegister, hr::kTargetCount, 1, K::kU16, "TargetCount", "parts to place before Complete; 0 = until the bin is empty; latched at Start", 0, 65535},
      {T::kHoldingRegister, hr::kPlaceSlot, 1, K::kU16, "PlaceSlot", "index into the configured place poses", 0, -1},
      {T::kHoldingRegister, hr::kGripperCmd, 1, K::kU16, "GripperCmd", "0 none, 1 open, 2 close", 0, 2},
      {T::kHoldingRegister, hr::kGripperSeq, 1, K::kU16, "GripperSeq", "latches GripperCmd when it changes; allowed only while the robot is still (Stopped, Idle, Held, Suspended, Complete, Aborted)", 0, 65535},
      {T::kHoldingRegister, hr::kPlcHeartbeat, 1, K::kU16, "PlcHeartbeat", "the PLC changes it at least once per plc.heartbeat_timeout_ms; the watchdog arms on the first change", 0, 65535},

      {T::kInputRegister, ir::kStateCurrent, 1, K::kU16, "StateCurrent", "PackML state number"},
      {T::kInputRegister, ir::kUnitModeCurrent, 1, K::kU16, "UnitModeCurrent", "unit mode in force"},
      {T::kInputRegister, ir::kCmdAck, 1, K::kU16, "CmdAck", "last CmdSeq value handled"},
      {T::kInputRegister, ir::kCmdResult, 1, K::kU16, "CmdResult", "0 accepted, 1 rejected in this state, 2 invalid value"},
      {T::kInputRegister, ir::kStopReason, 1, K::kU16, "StopReason", "reason code of the latest stop, hold, suspend or fault; 0 none"},
      {T::kInputRegister, ir::kWarning, 1, K::kU16, "Warning", "warning code, 0 none"},
      {T::kInputRegister, ir::kHeartbeat, 1, K::kU16, "Heartbeat", "increments every 100 ms"},
      {T::kInputRegister, ir::kPartsPlaced, 2, K::kU32, "PartsPlaced", "parts released at a place pose since pickerd started (counted at the release, before the retreat)"},
      {T::kInputRegister, ir::kPartsFailed, 2, K::kU32, "PartsFailed", "failed grasp attempts: missed, lost, or ended by a stop or fault with the gripper empty"},
      {T::kInputRegister, ir::kCycles, 2, K::kU32, "Cycles",
       "pick cycles finished: a part released at the place pose (conveyor: and the retreat done), or given up"},
      {T::kInputRegister, ir::kPartsSeen, 1, K::kU16, "PartsSeen", "parts found in the last scan"},
      {T::kInputRegister, ir::kCycleTimeMs, 1, K::kU16, "CycleTimeMs",
       "last cycle, ms (station clock); bin: from the last part's release (or the run's first grasp chosen) to "
       "this one's; conveyor: from the bit's plan to the retreat"},
      {T::kInputRegister, ir::kPerceptionTimeMs, 1, K::kU16, "PerceptionTimeMs", "last scan: capture and perception, ms (wall clock)"},
      {T::kInputRegister, ir::kGripperState, 1, K::kU16, "GripperState", "0 unknown, 1 open, 2 closed empty, 3 holding part, 4 moving, 5 fault"},
      {T::kInputRegister, ir::kGripperAck, 1, K::kU16, "GripperAck", "last GripperSeq handled"},
      {T::kInputRegister, ir::kGripperResult, 1, K::kU16, "GripperResult", "as CmdResult"},
      {T::kInputRegister, ir::kPartIdCurrent, 1, K::kU16, "PartIdCurrent", "part (recipe) in force"},
      {T::kInputRegister, ir::kLastGraspPose, 12, K::kF32x6, "LastGraspPose", "float32 x, y, z (mm), rx, ry, rz (degrees, fixed-axis XYZ), robot base frame"},
      {T::kInputRegister, ir::kLastScore, 1, K::kU16, "LastScore", "score of the last grasped part, 0..1000"},
      {T::kInputRegister, ir::kBinsExchanged, 2, K::kU32, "BinsExchanged", "BinExchanged coils taken since pickerd started"},
      {T::kInputRegister, ir::kBeltSpeed, 1, K::kU16, "BeltSpeed", "conveyor: the belt's measured speed, 0.1 mm/s"},
      {T::kInputRegister, ir::kBitsMissed, 2, K::kU32, "BitsMissed", "conveyor: bits that left the robot's reach unpicked, since pickerd started (each logged)"},
      {T::kInputRegister, ir::kBitsRejected, 2, K::kU32, "BitsRejected", "conveyor: bits placed in the reject slot (no slot for the class, or the class unsure)"},
      {T::kInputRegister, ir::kLastClass, 1, K::kU16, "LastClass", "conveyor: class of the last bit picked, class id + 1 (conveyor.detector.classes); 0 none yet"},
      {T::kInputRegister, ir::kLastAngle, 1, K::kU16, "LastAngle", "conveyor: its axis on the belt, 0.01 deg in [0, 18000) (the seed's Eq. 9)"},
      {T::kInputRegister, ir::kLastHeading, 1, K::kU16, "LastHeading", "conveyor: its shank-to-tip direction on the belt, 0.01 deg in [0, 36000)"},
      {T::kInputRegister, ir::kBitsTracked, 1, K::kU16, "BitsTracked", "conveyor: bits followed on the belt now (seen on two frames or more)"},
      {T::kInputRegister, ir::kClassPlaced, ir::kClassPlacedWords, K::kU16List, "ClassPlaced",
       "conveyor: bits placed per class, register 44 + class id (classes 0..15), wrapping at 65536"},
      {T::kInputRegister, ir::kCycleRobotMs, 1, K::kU16, "CycleRobotMs",
       "last cycle: ms the robot was moving (station clock); CycleTimeMs less this and CycleGripperMs is time spent waiting"},
      {T::kInputRegister, ir::kCycleGripperMs, 1, K::kU16, "CycleGripperMs", "last cycle: ms the gripper was closing or opening (station clock)"},
      {T::kInputRegister, ir::kPushes, 2, K::kU32, "Pushes",
       "bin: parts pushed over with the tool when a scan found parts but no grasp, or only grasps that had failed (cycle.push), since pickerd started"},

      {T::kCoil, coil::kReset, 1, K::kBit, "Reset", "write 1: PackML Reset; cleared when handled"},
      {T::kCoil, coil::kStart, 1, K::kBit, "Start", "write 1: Start"},
      {T::kCoil, coil::kStop, 1, K::kBit, "Stop", "write 1: Stop"},
      {T::kCoil, coil::kHold, 1, K::kBit, "Hold", "write 1: Hold"},
      {T::kCoil, coil::kUnhold, 1, K::kBit, "Unhold", "write 1: Unhold"},
      {T::kCoil, coil::kSuspend, 1, K::kBit, "Suspend", "write 1: Suspend"},
      {T::kCoil, coil::kUnsuspend, 1, K::kBit, "Unsuspend", "write 1: Unsuspend"},
      {T::kCoil, coil::kAbort, 1, K::kBit, "Abort", "write 1: Abort"},
      {T::kCoil, coil::kClear, 1, K::kBit, "Clear", "write 1: Clear"},
      {T::kCoil, coil::kBinExchanged, 1, K::kBit, "BinExchanged",
       "write 1 when a full bin is in place: counted in BinsExchanged; in Suspended it also unsuspends. Taken in Suspended, Stopped, Idle, Aborted and Complete, not during a scan; else ignored with a log line"},
      {T::kCoil, coil::kGripperOpen, 1, K::kBit, "GripperOpen", "write 1: open the gripper (robot still only)"},
      {T::kCoil, coil::kGripperClose, 1, K::kBit, "GripperClose", "write 1: close the gripper (robot still only)"},

      {T::kDiscreteInput, di::kReady, 1, K::kBit, "Ready", "state Idle"},
      {T::kDiscreteInput, di::kRunning, 1, K::kBit, "Running", "state Execute"},
      {T::kDiscreteInput, di::kHeld, 1, K::kBit, "Held", "state Held"},
      {T::kDiscreteInput, di::kSuspended, 1, K::kBit, "Suspended", "state Suspended (starved)"},
      {T::kDiscreteInput, di::kComplete, 1, K::kBit, "Complete", "state Complete"},
      {T::kDiscreteInput, di::kStopped, 1, K::kBit, "Stopped", "state Stopped"},
      {T::kDiscreteInput, di::kAborted, 1, K::kBit, "Aborted", "state Aborted"},
      {T::kDiscreteInput, di::kPartInGripper, 1, K::kBit, "PartInGripper", "gripper holds a part"},
      {T::kDiscreteInput, di::kGripperOpen, 1, K::kBit, "GripperOpen", "gripper open"},
      {T::kDiscreteInput, di::kGripperClosed, 1, K::kBit, "GripperClosed", "gripper closed (with or without part)"},
      {T::kDiscreteInput, di::kHeartbeatBit, 1, K::kBit, "HeartbeatBit", "toggles every 500 ms"},
      {T::kDiscreteInput, di::kRobotMoving, 1, K::kBit, "RobotMoving", "robot in motion"},
      {T::kDiscreteInput, di::kCameraOk, 1, K::kBit, "CameraOk", "camera connected, no fault"},
      {T::kDiscreteInput, di::kRobotOk, 1, K::kBit, "RobotOk", "robot connected, no fault"},
      {T::kDiscreteInput, di::kWarningActive, 1, K::kBit, "WarningActive", "Warning register is not 0"},
  };
  return m;
}

const Entry* find(Table table, int address) {
  for (const auto& e : registerMap())
    if (e.table == table && address >= e.address && address < e.address + e.words) return &e;
  return nullptr;
}

bool holdingValueAllowed(int address, uint16_t value, const WriteLimits& limits) {
  const Entry* e = find(Table::kHoldingRegister, address);
  if (!e) return false;
  int max = e->max;
  if (address == hr::kPartId) max = limits.part_count - 1;
  if (address == hr::kPlaceSlot) max = limits.place_slot_count - 1;
  return value >= e->min && value <= max;
}

namespace {
const char* kindName(Kind k) {
  switch (k) {
    case Kind::kBit: return "bit";
    case Kind::kU16: return "u16";
    case Kind::kU32: return "u32";
    case Kind::kF32x6: return "6 x float32";
    case Kind::kU16List: return "u16 list";
  }
  return "?";
}

void table(std::ostringstream& o, Table t, int base, const char* title) {
  o << "### " << title << "\n\n| address (0-based) | number (1-based) | name | type | meaning |"
    << (t == Table::kHoldingRegister ? " allowed |" : "") << "\n|---|---|---|---|---|"
    << (t == Table::kHoldingRegister ? "---|" : "") << "\n";
  for (const auto& e : registerMap()) {
    if (e.table != t) continue;
    o << "| " << e.address;
    if (e.words > 1) o << "-" << e.address + e.words - 1;
    o << " | " << base + e.address + 1;
    if (e.words > 1) o << "-" << base + e.address + e.words;
    o << " | " << e.name << " | " << kindName(e.kind) << " | " << e.meaning << " |";
    if (t == Table::kHoldingRegister) {
      o << " " << e.min << ".." << (e.max < 0 ? std::string("count-1") : std::to_string(e.max))
        << " |";
    }
    o << "\n";
  }
  o << "\n";
}
}  // namespace

std::string interfaceMarkdown() {
  std::ostringstream o;
  o << "# PLC interface\n\n"
    << "Generated by `picker docs plc` from the register table in `io/modbus/register_map.cpp`;\n"
    << "the server mapping and the tests use the same table. Do not edit by hand.\n\n"
    << "Modbus TCP, unit id `plc.unit_id` (default 1) or 0xFF (the Modbus TCP \"non-significant\"\n"
    << "unit for a directly addressed server); requests for other units are ignored. Function codes\n"
    << "1, 2, 3, 4, 5, 6, 15, 16, 23. 32-bit values occupy two registers in\n"
    << "`plc.word_order` (default `abcd`: high word first). A write of a value outside the allowed\n"
    << "range gets exception 03 and changes nothing; an address outside the map gets exception 02;\n"
    << "other function codes get exception 01; a broken frame (protocol id not 0, MBAP length\n"
    << "outside 2..254) closes the connection.\n\n";
  table(o, Table::kHoldingRegister, 40000, "Holding registers (4xxxx), written by the PLC");
  table(o, Table::kInputRegister, 30000, "Input registers (3xxxx), station status");
  table(o, Table::kCoil, 0, "Coils (0xxxx): write 1 to trigger; the station writes 0 back when handled");
  table(o, Table::kDiscreteInput, 10000, "Discrete inputs (1xxxx)");
  o << "### PackML states (StateCurrent)\n\n| value | state |\n|---|---|\n";
  for (int s = 1; s <= packml::kStateCount; ++s)
    o << "| " << s << " | " << packml::name(static_cast<packml::State>(s)) << " |\n";
  o << "\n### PackML commands (CntrlCmd)\n\n| value | command |\n|---|---|\n| 0 | none |\n";
  for (int c = 1; c <= packml::kCommandCount; ++c)
    o << "| " << c << " | " << packml::name(static_cast<packml::Command>(c)) << " |\n";
  o << "\n### StopReason codes\n\n| code | text |\n|---|---|\n";
  for (const auto& r : allStopReasons())
    o << "| " << static_cast<int>(r.code) << " | " << r.text << " |\n";
  o << "\n### Warning codes\n\n| code | text |\n|---|---|\n";
  for (const auto& w : allWarnings())
    o << "| " << static_cast<int>(w.code) << " | " << w.text << " |\n";
  o << R"(
## Sequences

### A normal run
1. After power-up the station is in Stopped (StateCurrent = 2), StopReason 0.
2. Write UnitMode = 1, CntrlCmd = 1 (Reset) and a new CmdSeq in one write (FC16 at 0, 3 words).
   CmdAck becomes the new CmdSeq and CmdResult 0; the station passes Resetting (15) to Idle (4).
3. Write PartId, TargetCount, PlaceSlot, then CntrlCmd = 2 (Start) with a new CmdSeq. The station
   passes Starting (3) to Execute (6) and picks. PartsPlaced, Cycles, CycleTimeMs count up.
4. With TargetCount > 0 the station goes Completing (16) then Complete (17) when it is reached,
   StopReason 4. With TargetCount 0 it runs until the bin is empty: Suspending (13), Suspended (5),
   StopReason 3. Refill, then Unsuspend (7).
5. Stop (3): Stopping (7), Stopped (2).

### A fault and its recovery
1. A camera, robot or gripper fault, or the E-stop input opening, aborts: Aborting (8), Aborted (9).
   StopReason names the fault; a part in the gripper stays held.
2. Remove the cause, then Clear (9): Clearing (1), Stopped (2); then Reset and Start as above.

### The heartbeat
- Heartbeat (input 6) increments every 100 ms and HeartbeatBit (discrete 10) toggles every 500 ms:
  the PLC sees the station alive.
- The PLC changes PlcHeartbeat (holding 8) at least once per `plc.heartbeat_timeout_ms`. The
  watchdog arms on the first change. If it then sees no change in time, the station goes to Held
  (or Stopped or Aborted, `plc.heartbeat_loss_action`) with StopReason 5 and Warning 4.
)";
  return o.str();
}

}  // namespace picker::plc
