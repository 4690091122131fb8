#pragma once
// The PLC's side of the station. Each tick it turns the register image into typed requests, handed
// to the station in the register map's order, and the station's typed status back into registers.
// The handshakes (CmdSeq/CmdAck, GripperSeq/GripperAck, coils cleared once taken) and the
// PlcHeartbeat watchdog live here. The station never sees an address, a word order or a bit.
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "core/config.hpp"
#include "core/plc_codes.hpp"
#include "core/pose.hpp"
#include "io/modbus/plc_image.hpp"

namespace picker::plc {

// What the PLC may ask of the station; the supervisor implements it.
class PlcStation {
 public:
  // A CmdSeq change, with the UnitMode written (a valid one, maybe the current one).
  virtual CommandResult setUnitMode(packml::UnitMode mode) = 0;
  virtual CommandResult command(packml::Command c) = 0;
  virtual CommandResult gripperCommand(int cmd) = 0;  // 1 open, 2 close, anything else invalid
  virtual void binExchanged() = 0;
  // PlcHeartbeat changed (after a loss too), and the first tick it has not for `timeout_ms`.
  virtual void plcHeartbeatSeen() = 0;
  virtual void plcHeartbeatLost(double timeout_ms) = 0;
  // The PLC server threw and restarted, dropping the PLC's connection: a request may be lost.
  virtual void plcInterfaceFault(const std::string& text) = 0;

 protected:
  ~PlcStation() = default;
};

// What the PLC reads, as the station knows it.
struct StationStatus {
  packml::State state = packml::State::kStopped;
  packml::UnitMode unit_mode = packml::UnitMode::kProduction;
  StopReason stop_reason = StopReason::kNone;
  Warning warning = Warning::kNone;
  int part_id = 0;
  uint32_t parts_placed = 0, parts_failed = 0, bins_exchanged = 0, cycles = 0, pushes = 0;
  int parts_seen = 0;
  double last_cycle_ms = 0, last_perception_ms = 0;
  double last_cycle_robot_ms = 0, last_cycle_gripper_ms = 0;  // of last_cycle_ms, moving and gripping
  GripperState gripper = GripperState::kUnknown;
  Pose last_grasp = Pose::Identity();
  double last_score = 0;  // 0..1
  bool robot_moving = false, robot_ok = false, camera_ok = false;
  // Conveyor stations (zeros on a bin station).
  double belt_speed_mm_s = 0;
  uint32_t bits_missed = 0, bits_rejected = 0;
  int last_class = -1;  // class id, -1 none
  double last_angle_deg = 0, last_heading_deg = 0;
  int bits_tracked = 0;
  std::array<uint32_t, ir::kClassPlacedWords> class_placed{};
};

// What the PLC chose for the next run, as Start finds it.
struct RunRecipe {
  int part_id = 0;
  int place_slot = 0;
  int target_count = 0;  // 0: the config's
};

class PlcAdapter {
 public:
  // The image as it is now (before the PLC server serves it) is the baseline: whatever the PLC
  // writes after this, even before the first take, is a request.
  PlcAdapter(PlcImage& image, const PlcConfig& config);
  PlcAdapter(const PlcAdapter&) = delete;
  PlcAdapter& operator=(const PlcAdapter&) = delete;

  // Both on the wall clock (`now`, steady): the PLC lives in real time, whatever the simulator's
  // time scale. The PLC's requests since the last call, each handed to `station` as it comes:
  void take(PlcStation& station, std::chrono::steady_clock::time_point now);
  // the status out, with the coils taken since the last publish cleared.
  void publish(const StationStatus& status, std::chrono::steady_clock::time_point now);
  RunRecipe recipe() const;

 private:
  void takeCommandSequence(const ControlImage& c, PlcStation& station);
  void watchHeartbeat(const ControlImage& c, PlcStation& station, std::chrono::steady_clock::time_point now);

  PlcImage& image_;
  const WordOrder word_order_;
  const double heartbeat_timeout_ms_;
  uint16_t last_cmd_seq_ = 0, last_gripper_seq_ = 0;
  uint16_t cmd_ack_ = 0, gripper_ack_ = 0;
  CommandResult cmd_result_ = CommandResult::kAccepted;
  CommandResult gripper_result_ = CommandResult::kAccepted;
  uint32_t coils_handled_ = 0;
  uint64_t heartbeat_changes_seen_ = 0;
  uint64_t server_faults_seen_ = 0;
  bool heartbeat_armed_ = false;
  std::chrono::steady_clock::time_point heartbeat_last_change_{};
  std::optional<std::chrono::steady_clock::time_point> started_;  // the first publish: Heartbeat 0
};

}  // namespace picker::plc
