#include <cmath>
#include <iterator>
#include <string>

#include "services/web/web_view.hpp"

// The station's state copied on the supervisor's thread, for the web view's threads to read.
namespace picker::web {

const char* name(Command c) {
  switch (c) {
    case Command::kReset: return "reset";
    case Command::kStart: return "start";
    case Command::kStop: return "stop";
    case Command::kGripperOpen: return "gripper_open";
    case Command::kGripperClose: return "gripper_close";
  }
  return "?";
}

StationSnapshot snapshotOf(const Supervisor& sup) {
  StationSnapshot s;
  s.state = sup.state();
  s.unit_mode = sup.unitMode();
  s.stop_reason = sup.stopReason();
  s.warning = sup.warning();
  s.part_id = sup.partId();
  s.step = sup.cycleStep();
  s.counters = sup.counters();
  const auto& r = sup.robotStatus();
  const auto& g = sup.gripperStatus();
  static const char* kGripperStates[] = {"unknown", "open", "closed, empty", "holding a part", "moving", "fault"};
  const int gs = static_cast<int>(g.state);
  s.devices = {
      {"camera", sup.cameraConnected(), sup.cameraConnected() ? "connected" : "not connected"},
      {"robot", r.connected && r.fault.empty(),
       !r.fault.empty() ? r.fault : !r.connected ? "not connected" : r.moving ? "moving" : "still"},
      {"gripper", g.connected && g.fault.empty(),
       !g.fault.empty()  ? g.fault
       : !g.connected    ? "not connected"
       : gs >= 0 && static_cast<size_t>(gs) < std::size(kGripperStates) ? kGripperStates[gs]
                         : "?"},
  };
  if (sup.hasLine()) {
    const BeltStatus& b = sup.beltStatus();
    s.devices.push_back({"belt", b.connected && b.fault.empty(),
                         !b.fault.empty() ? b.fault
                         : !b.connected   ? "not connected"
                         : b.running      ? "running, " + std::to_string(static_cast<int>(std::lround(b.speed_mm_s))) + " mm/s"
                                          : "stopped"});
  }
  s.faults.assign(sup.faults().entries().begin(), sup.faults().entries().end());
  s.last_scan = sup.lastScan();
  s.line_view = sup.lineView();
  return s;
}

}  // namespace picker::web
