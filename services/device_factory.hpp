#pragma once
// The one place that turns the station configuration into backends. The supervisor sees only
// interfaces.
#include <memory>
#include <string>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "perception/pipeline.hpp"
#include "sim/can_gripper_sim.hpp"
#include "sim/conveyor_cell.hpp"
#include "sim/sim_cell.hpp"
#include "supervisor/supervisor.hpp"

namespace picker {

struct Station {
  std::unique_ptr<Clock> clock;
  std::shared_ptr<sim::SimCell> cell;  // a bin station's, set when any backend is simulated
  std::shared_ptr<sim::ConveyorCell> conveyor_cell;  // a conveyor station's, the same
  // gripper can on interface sim: the simulated node on the far end of the in-process bus. It
  // must outlive the devices (declared before them, destroyed after).
  std::unique_ptr<sim::CanGripperSim> can_gripper_sim;
  Devices devices;
  perception::Pipeline* pipeline = nullptr;  // owned by devices.perception
};

// station.yaml as the station runs it: validated, with camera.calibration_file's hand-eye result
// (and intrinsics) applied where one is configured.
Expected<StationConfig> loadStation(const std::string& path);

// Builds every backend. Errors name the device and the reason.
Expected<Station> buildStation(const StationConfig& config);

}  // namespace picker
