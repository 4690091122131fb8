#include "sim/sim_devices.hpp"

#include <cmath>

#include "motion/move_estimate.hpp"

#include "core/log.hpp"

namespace picker::sim {

SimRobot::SimRobot(const RobotConfig& config, const Clock& clock)
    : config_(config), clock_(clock), faults_(config.fault), profile_(config.home) {
  start_ = clock.now();
}

Status SimRobot::connect() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto s = faults_.onConnect("robot"); !s) return s;
  connected_ = true;
  return success();
}

void SimRobot::disconnect() {
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
}

double SimRobot::moveDurationS(const Pose& a, const Pose& b, double v, double acc) {
  return motion::profileSeconds(motion::travelMm(a, b), v, acc);
}

motion::PathProfile::Sample SimRobot::sampleAt(TimePoint t) const {
  const double elapsed = toS(t - start_) - faults_.latencyMs() / 1000.0;
  return profile_.at(elapsed <= 0 ? 0.0 : elapsed);
}

Status SimRobot::moveAlong(const motion::Path& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_) return Error{"robot: not connected", ErrorCode::kDisconnected};
  if (!fault_.empty()) return Error{"robot: in fault: " + fault_};
  if (path.points.empty()) return Error{"robot: a path needs at least one point"};
  bool vanish = false;
  if (auto s = faults_.onOperation("robot", &vanish); !s) {
    if (vanish) connected_ = false;
    else fault_ = s.error().message;
    return s;
  }
  const TimePoint now = clock_.now();
  const Pose from = sampleAt(now).pose;
  profile_ = motion::PathProfile(from, path, {config_.max_speed_mm_s, config_.max_accel_mm_s2});
  start_ = now;
  duration_s_ = profile_.durationS() + faults_.latencyMs() / 1000.0;
  contact_path_.clear();
  if (path.contact && contact_world_) {
    contact_path_.push_back(from);
    for (const auto& p : path.points) contact_path_.push_back(p.pose);
    contact_speed_mm_s_ = config_.max_speed_mm_s * path.points.back().speed_fraction;
  }
  return success();
}

void SimRobot::stop() {
  std::lock_guard<std::mutex> lock(mutex_);
  const TimePoint now = clock_.now();
  profile_ = motion::PathProfile(sampleAt(now).pose);  // a kinematic robot stops where it is
  start_ = now;
  duration_s_ = 0;
  // A push stopped part-way moves no part: the cell is pushed only by a whole path.
  contact_path_.clear();
}

RobotStatus SimRobot::status() {
  RobotStatus s;
  std::vector<Pose> pushed;
  double speed = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const TimePoint now = clock_.now();
    s.connected = connected_;
    s.moving = connected_ && toS(now - start_) < duration_s_;
    const motion::PathProfile::Sample at = sampleAt(now);
    s.base_T_tcp = at.pose;
    s.waypoints_passed = at.passed;
    s.fault = fault_;
    // Done when the path's time is over with the robot there (a disconnect ends it unfinished).
    if (connected_ && !s.moving && !contact_path_.empty()) {
      pushed.swap(contact_path_);
      speed = contact_speed_mm_s_;
    }
    if (!connected_) contact_path_.clear();
  }
  // Outside the lock: the cell takes its own, and nothing here needs this robot held meanwhile.
  if (!pushed.empty()) contact_world_->pushed(pushed, speed);
  return s;
}

Status SimRobot::clearFault() {
  std::lock_guard<std::mutex> lock(mutex_);
  fault_.clear();
  return success();
}

Pose SimRobot::tcp() {
  std::lock_guard<std::mutex> lock(mutex_);
  return sampleAt(clock_.now()).pose;
}

Pose SimRobot::tcpAt(TimePoint t) {
  std::lock_guard<std::mutex> lock(mutex_);
  return sampleAt(t).pose;
}

SimGripper::SimGripper(const GripperConfig& config, const CycleConfig& cycle, const Clock& clock,
                       std::shared_ptr<GraspWorld> world, SimRobot* robot)
    : config_(config), approach_mm_(cycle.approach_mm), clock_(clock), world_(std::move(world)), robot_(robot),
      faults_(config.fault) {}

Status SimGripper::connect() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto s = faults_.onConnect("gripper"); !s) return s;
  connected_ = true;
  fault_.clear();
  if (state_ == GripperState::kUnknown) state_ = world_->holding() ? GripperState::kHolding : GripperState::kOpen;
  return success();
}

void SimGripper::disconnect() {
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
}

Status SimGripper::open() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_) return Error{"gripper: not connected"};
  bool vanish = false;
  if (auto s = faults_.onOperation("gripper", &vanish); !s) {
    if (vanish) connected_ = false;
    else fault_ = s.error().message;
    return s;
  }
  if (state_ == GripperState::kOpen) return success();
  target_ = GripperState::kOpen;
  state_ = GripperState::kMoving;
  done_at_ = clock_.now() + fromMs(config_.close_time_ms + faults_.latencyMs());
  return success();
}

Status SimGripper::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_) return Error{"gripper: not connected"};
  bool vanish = false;
  if (auto s = faults_.onOperation("gripper", &vanish); !s) {
    if (vanish) connected_ = false;
    else fault_ = s.error().message;
    return s;
  }
  target_ = GripperState::kHolding;  // decided when the fingers meet
  state_ = GripperState::kMoving;
  done_at_ = clock_.now() + fromMs(config_.close_time_ms + faults_.latencyMs());
  return success();
}

GripperStatus SimGripper::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (state_ == GripperState::kMoving && clock_.now() >= done_at_) {
    // Decided as the fingers meet (a belt's bits move on while the status waits to be read).
    if (target_ == GripperState::kOpen) {
      world_->release(robot_->tcpAt(done_at_));
      state_ = GripperState::kOpen;
    } else {
      last_ = world_->close(robot_->tcpAt(done_at_), approach_mm_, done_at_);
      state_ = last_.outcome == GraspOutcome::kHolding ? GripperState::kHolding : GripperState::kClosedEmpty;
      if (state_ != GripperState::kHolding)  // the simulated physics' reason, for commissioning
        log::info("sim", std::string("gripper closed empty: ") + name(last_.outcome) +
                             (last_.detail.empty() ? "" : " (" + last_.detail + ")"));
    }
  }
  GripperStatus s;
  s.connected = connected_;
  s.state = fault_.empty() ? state_ : GripperState::kFault;
  s.fault = fault_;
  return s;
}

void SimBinExchange::exchanged() {
  ++exchanges_;
  const uint64_t seed = config_.seed + 7919ull * static_cast<uint64_t>(exchanges_);
  const SceneReport r = cell_->generate(config_.scenario, config_.part_count, config_.part_index, seed);
  log::info("sim", "bin exchanged: " + std::to_string(cell_->partsInBin()) + " parts, seed " + std::to_string(seed) +
                       ", settled in " + std::to_string(static_cast<int>(r.settle_wall_ms)) + " ms");
}

SimCamera::SimCamera(const CameraConfig& config, const Clock& clock, std::shared_ptr<SimCell> cell)
    : config_(config), clock_(clock), cell_(std::move(cell)), faults_(config.fault) {}

Status SimCamera::connect() {
  if (auto s = faults_.onConnect("camera"); !s) return s;
  connected_ = true;
  return success();
}

void SimCamera::disconnect() { connected_ = false; }

Expected<DepthFrame> SimCamera::capture() {
  if (!connected_) return Error{"camera: not connected", ErrorCode::kDisconnected};
  bool vanish = false;
  if (auto s = faults_.onOperation("camera", &vanish); !s) {
    if (vanish) connected_ = false;
    return s.error();
  }
  faults_.sleepLatency();
  DepthFrame f;
  f.intrinsics = config_.intrinsics;
  f.sequence = ++sequence_;
  RenderOutput r = cell_->render(true, f.sequence);
  f.depth = std::move(r.depth);
  f.intensity = std::move(r.intensity);
  f.stamp = clock_.now();
  return f;
}

SimDigitalIo::SimDigitalIo(const DioConfig& config) : faults_(config.fault) {
  const auto e = config.inputs.find("estop");
  if (e != config.inputs.end()) inputs_[e->second] = true;  // normally closed: healthy
}

Status SimDigitalIo::connect() {
  if (auto s = faults_.onConnect("dio"); !s) return s;
  connected_ = true;
  return success();
}

bool SimDigitalIo::input(int channel) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = inputs_.find(channel);
  return it != inputs_.end() && it->second;
}

void SimDigitalIo::setOutput(int channel, bool value) {
  std::lock_guard<std::mutex> lock(mutex_);
  outputs_[channel] = value;
}

bool SimDigitalIo::output(int channel) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = outputs_.find(channel);
  return it != outputs_.end() && it->second;
}

void SimDigitalIo::setInput(int channel, bool value) {
  std::lock_guard<std::mutex> lock(mutex_);
  inputs_[channel] = value;
}

}  // namespace picker::sim
