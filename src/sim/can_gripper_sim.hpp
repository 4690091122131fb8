#pragma once
// A simulated CANopen gripper node (io/gripper/canopen_protocol.hpp) on the device end of a
// CanBus: NMT, SDO downloads into its object dictionary, fingers that move at a constant speed,
// heartbeat and TPDO1. Every close meets a part of `part_width_mm` (0: none) and stops on it.
// Used by gripper backend `can` with interface `sim`, and by the tests.
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "io/can/can_bus.hpp"

namespace picker::sim {

struct CanGripperSimOptions {
  int node_id = 12;
  double stroke_mm = 140.0;
  double full_stroke_time_ms = 300.0;
  double part_width_mm = 60.0;
  double pdo_period_ms = 50.0;
};

// The simulated node for the station's gripper configuration (gripper.can.sim_part_width_mm).
CanGripperSimOptions canGripperSimOptions(const GripperConfig& g);

class CanGripperSim {
 public:
  CanGripperSim(const CanGripperSimOptions& options, std::unique_ptr<CanBus> bus);
  ~CanGripperSim();
  void start();
  void stop();

  // Field faults, for tests and commissioning.
  void setSilent(bool silent);  // stops answering and sending (cable pulled)
  void sendBusOff();            // an error frame with CAN_ERR_BUSOFF
  void setPartWidthMm(double w);
  void setError(uint8_t code);  // TPDO fault bit with this code; 0 clears
  int nmtState() const;
  double positionMm() const;

 private:
  void loop();
  void handle(const CanFrame& f, TimePoint now);
  void step(TimePoint now);
  void sendStatus();
  void sendHeartbeat();

  CanGripperSimOptions o_;
  std::unique_ptr<CanBus> bus_;
  SteadyClock clock_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  mutable std::mutex mutex_;
  bool silent_ = false;
  uint8_t state_ = 0x7F;
  uint16_t heartbeat_ms_ = 0;
  double position_mm_;
  double target_mm_;
  bool moving_ = false;
  bool gripped_ = false;
  uint8_t error_ = 0;
  double force_n_ = 40.0;
  TimePoint last_step_{}, last_heartbeat_{}, last_pdo_{};
  bool pending_bus_off_ = false;
};

}  // namespace picker::sim
