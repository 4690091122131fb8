#pragma once
// Simulated backends of the device interfaces, over one SimCell and one station clock.
#include <atomic>
#include <map>
#include <memory>
#include <mutex>

#include "camera/camera.hpp"
#include "core/clock.hpp"
#include "core/fault_injection.hpp"
#include "io/bin/bin_exchange.hpp"
#include "io/dio/digital_io.hpp"
#include "io/gripper/gripper.hpp"
#include "motion/path_profile.hpp"
#include "motion/robot.hpp"
#include "sim/sim_cell.hpp"

namespace picker::sim {

// Cartesian paths under trapezoidal profiles (motion/path_profile.hpp).
class SimRobot final : public Robot {
 public:
  SimRobot(const RobotConfig& config, const Clock& clock);
  Status connect() override;
  void disconnect() override;
  Status moveAlong(const motion::Path& path) override;
  void stop() override;
  RobotStatus status() override;
  Status clearFault() override;
  // What the tool pushes on a path that touches parts (Path::contact): the cell, told when the
  // path is done. None: such a path only moves the robot.
  void touches(std::shared_ptr<ContactWorld> world) { contact_world_ = std::move(world); }
  Pose tcp();  // current pose, for the sim gripper
  Pose tcpAt(TimePoint t);  // as the current path's profile has it then
  // Duration of a move from a to b at a speed fraction, from the profile alone.
  static double moveDurationS(const Pose& a, const Pose& b, double v_mm_s, double a_mm_s2);

 private:
  motion::PathProfile::Sample sampleAt(TimePoint t) const;
  RobotConfig config_;
  const Clock& clock_;
  std::mutex mutex_;
  FaultInjector faults_;
  bool connected_ = false;
  std::string fault_;
  motion::PathProfile profile_;
  TimePoint start_{};
  double duration_s_ = 0;
  std::shared_ptr<ContactWorld> contact_world_;
  std::vector<Pose> contact_path_;  // the contact path under way, from where it started
  double contact_speed_mm_s_ = 0;
};

class SimGripper final : public Gripper {
 public:
  SimGripper(const GripperConfig& config, const CycleConfig& cycle, const Clock& clock,
             std::shared_ptr<GraspWorld> world, SimRobot* robot);
  Status connect() override;
  void disconnect() override;
  Status open() override;
  Status close() override;
  GripperStatus status() override;
  GraspReport lastGrasp() const { return last_; }

 private:
  GripperConfig config_;
  double approach_mm_;
  const Clock& clock_;
  std::shared_ptr<GraspWorld> world_;
  SimRobot* robot_;
  std::mutex mutex_;
  FaultInjector faults_;
  bool connected_ = false;
  std::string fault_;
  GripperState state_ = GripperState::kUnknown;
  GripperState target_ = GripperState::kUnknown;
  TimePoint done_at_{};
  GraspReport last_;
};

class SimCamera final : public Camera {
 public:
  SimCamera(const CameraConfig& config, const Clock& clock, std::shared_ptr<SimCell> cell);
  Status connect() override;
  void disconnect() override;
  bool connected() const override { return connected_; }
  Expected<DepthFrame> capture() override;

 private:
  CameraConfig config_;
  const Clock& clock_;
  std::shared_ptr<SimCell> cell_;
  FaultInjector faults_;
  std::atomic<bool> connected_{false};
  uint64_t sequence_ = 0;
};

// The bin exchange the PLC reports, done in the simulated cell: a new bin of `sim.part_count`
// parts as `sim.scenario` drops them, each exchange from its own seed.
class SimBinExchange final : public BinExchange {
 public:
  SimBinExchange(const SimCellConfig& config, std::shared_ptr<SimCell> cell) : config_(config), cell_(std::move(cell)) {}
  void exchanged() override;
  int exchanges() const { return exchanges_; }

 private:
  SimCellConfig config_;
  std::shared_ptr<SimCell> cell_;
  int exchanges_ = 0;
};

// In-memory lines. E-stop (normally closed) reads closed until a test or operator opens it.
class SimDigitalIo final : public DigitalIo {
 public:
  explicit SimDigitalIo(const DioConfig& config);
  Status connect() override;
  void disconnect() override { connected_ = false; }
  bool connected() const override { return connected_; }
  bool input(int channel) const override;
  void setOutput(int channel, bool value) override;
  bool output(int channel) const override;
  void setInput(int channel, bool value);  // the simulated field side

 private:
  FaultInjector faults_;
  std::atomic<bool> connected_{false};
  mutable std::mutex mutex_;
  std::map<int, bool> inputs_, outputs_;
};

}  // namespace picker::sim
