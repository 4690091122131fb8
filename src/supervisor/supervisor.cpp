#include "supervisor/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/log.hpp"
#include "supervisor/supervisor_util.hpp"

namespace picker {

using packml::Command;
using packml::State;
using plc::CommandResult;

using detail::liftedBy;
using detail::poseText;

namespace {
const char* kLog = "supervisor";

template <typename T>
bool ready(const std::future<T>& f) {
  return f.valid() && f.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
}

// Why a frame cannot be a depth image, or empty when it can be one.
std::string malformedFrame(const DepthFrame& f) {
  const auto& k = f.intrinsics;
  if (k.width <= 0 || k.height <= 0)
    return "malformed frame: " + std::to_string(k.width) + " x " + std::to_string(k.height) + " pixels";
  const size_t pixels = static_cast<size_t>(k.width) * static_cast<size_t>(k.height);
  if (f.depth.size() != pixels)
    return "malformed frame: " + std::to_string(f.depth.size()) + " depth values for " + std::to_string(k.width) +
           " x " + std::to_string(k.height) + " pixels";
  if (!std::isfinite(k.fx) || !std::isfinite(k.fy) || k.fx <= 0 || k.fy <= 0 || !std::isfinite(k.cx) ||
      !std::isfinite(k.cy))
    return "malformed frame: focal length or principal point not finite and positive";
  if (!f.intensity.empty() && f.intensity.size() != pixels)
    return "malformed frame: " + std::to_string(f.intensity.size()) + " intensity values for " +
           std::to_string(pixels) + " pixels";
  return {};
}

}  // namespace

Supervisor::Supervisor(const StationConfig& config, Devices devices, const Clock& clock,
                       plc::PlcImage* plc, Executor* executor)
    : config_(config),
      devices_(std::move(devices)),
      clock_(clock),
      own_executor_(executor ? nullptr : std::make_unique<ThreadExecutor>()),
      executor_(executor ? *executor : *own_executor_),
      plc_(plc ? std::make_unique<plc::PlcAdapter>(*plc, config.plc) : nullptr),
      fault_log_(static_cast<size_t>(config.diagnostics.fault_log_size)) {
  state_entered_ = clock_.now();
  last_tick_ = state_entered_;
  log::info(kLog, std::string("state ") + packml::name(state_) + " (boot), ready for Reset");
  // The PLC server may answer before the first tick: it must already serve the boot image.
  publish();
}

Supervisor::~Supervisor() {
  // Never leave a worker touching devices we are about to destroy.
  if (scan_job_.valid()) scan_job_.wait();
  if (connect_job_.valid()) connect_job_.wait();
}

void Supervisor::enter(State s) {
  const TimePoint now = clock_.now();
  counters_.state_time_s[static_cast<int>(state_)] += toS(now - state_entered_);
  log::info(kLog, std::string("state ") + packml::name(state_) + " -> " + packml::name(s) +
                      (stop_reason_ != StopReason::kNone && (s == State::kStopped || s == State::kAborted ||
                                                             s == State::kHeld || s == State::kSuspended ||
                                                             s == State::kComplete)
                           ? std::string(" (") + text(stop_reason_) + ")"
                           : std::string()));
  state_ = s;
  state_entered_ = now;
  phase_ = 0;
  if (devices_.line) conveyorEnter(s);
  switch (s) {
    case State::kStarting:
    case State::kResetting:
      warning_ = Warning::kNone;
      break;
    case State::kAborting:
      devices_.robot->stop();  // at once; the gripper is left as it is
      pending_move_.reset();
      break;
    case State::kUnholding:
      step_deadline_ = now + fromMs(config_.cycle.step_timeout_ms);
      break;
    case State::kUnsuspending:  // after a refill: look again
      scan_.reset();
      step_ = devices_.line ? Step::kConvChoose : Step::kScan;
      empty_scans_ = 0;
      break;
    default:
      break;
  }
}

void Supervisor::complete() {
  const auto to = packml::onComplete(state_);
  if (to) enter(*to);
}

CommandResult Supervisor::command(Command c) {
  if (shutdown_requested_ && c != Command::kStop && c != Command::kAbort)
    return CommandResult::kRejectedInState;
  const auto to = packml::next(state_, c);
  if (!to) {
    log::warn(kLog, std::string("command ") + packml::name(c) + " rejected in state " +
                        packml::name(state_));
    return CommandResult::kRejectedInState;
  }
  log::info(kLog, std::string("command ") + packml::name(c));
  switch (c) {
    case Command::kStop: stop_reason_ = StopReason::kStopCommand; break;
    case Command::kAbort:
      stop_reason_ = StopReason::kAbortCommand;
      fault_log_.add({StopReason::kAbortCommand, "abort commanded", "plc", std::chrono::system_clock::now()});
      break;
    case Command::kHold: stop_reason_ = StopReason::kHoldCommand; break;
    case Command::kSuspend: stop_reason_ = StopReason::kSuspendCommand; break;
    case Command::kReset:
    case Command::kClear:
    case Command::kStart:
    case Command::kUnhold:
    case Command::kUnsuspend: stop_reason_ = StopReason::kNone; break;
  }
  enter(*to);
  return CommandResult::kAccepted;
}

CommandResult Supervisor::gripperCommand(int cmd) {
  if (cmd != 1 && cmd != 2) return CommandResult::kInvalidValue;
  if (!packml::robotStill(state_)) {
    warning_ = Warning::kGripperCommandRefused;
    return CommandResult::kRejectedInState;
  }
  const Status s = cmd == 1 ? devices_.gripper->open() : devices_.gripper->close();
  if (!s) {
    log::warn(kLog, "gripper command failed: " + s.error().message);
    return CommandResult::kRejectedInState;
  }
  log::info(kLog, cmd == 1 ? "gripper open (manual)" : "gripper close (manual)");
  return CommandResult::kAccepted;
}

// Taken only outside a cycle (Held is inside one: its grasp would be for the old bin), never
// during a scan; whatever was seen of the old bin is forgotten.
void Supervisor::binExchanged() {
  const bool outside_cycle = state_ == State::kSuspended || state_ == State::kStopped || state_ == State::kIdle ||
                             state_ == State::kAborted || state_ == State::kComplete;
  if (!outside_cycle || scanRunning()) {
    log::warn(kLog, std::string("BinExchanged ignored in ") + packml::name(state_) +
                        (scanRunning() ? " during a scan" : ": a cycle is under way"));
    return;
  }
  scan_.reset();
  if (ready(scan_job_)) scan_job_.get();
  failed_at_.clear();
  ++counters_.bins_exchanged;
  log::info(kLog, "bin exchanged (" + std::to_string(counters_.bins_exchanged) + " so far)");
  if (devices_.bin) devices_.bin->exchanged();
  if (state_ == State::kSuspended) command(Command::kUnsuspend);
}

void Supervisor::requestShutdown() {
  if (shutdown_requested_) return;
  shutdown_requested_ = true;
  log::info(kLog, "shutdown requested");
  if (packml::next(state_, Command::kStop)) {
    command(Command::kStop);
    stop_reason_ = StopReason::kShutdown;
  }
}

bool Supervisor::shutdownComplete() const {
  if (!shutdown_requested_) return false;
  const bool at_rest = state_ == State::kStopped || state_ == State::kAborted;
  return at_rest && !scanRunning() && !(connect_job_.valid() && !ready(connect_job_));
}

void Supervisor::fault(StopReason code, const std::string& component, const std::string& text_) {
  stop_reason_ = code;
  fault_log_.add({code, text_, component, std::chrono::system_clock::now()});
  log::error(component, std::string(text(code)) + ": " + text_);
}

void Supervisor::abortFor(StopReason code, const std::string& component, const std::string& t) {
  fault(code, component, t);
  if (state_ != State::kAborting && state_ != State::kAborted) enter(State::kAborting);
}

void Supervisor::tick() {
  last_tick_ = clock_.now();
  // Nothing a device or a component throws may end the daemon: it stops the station instead.
  // Each step on its own, so that a throwing device read does not also skip the state machine.
  const auto guarded = [this](auto&& step) {
    try {
      step();
    } catch (const std::exception& e) {
      internalError(e.what());
    } catch (...) {
      internalError("unknown exception");
    }
  };
  guarded([this] {
    if (plc_) plc_->take(*this, std::chrono::steady_clock::now());
  });
  guarded([this] { handleDio(); });
  guarded([this] { checkDevices(); });
  guarded([this] { runState(); });
  settleAttempt();
  publish();
}

// An attempt a stop or fault ended is failed unless the gripper reports it holds the part: then
// PartInGripper says so and the attempt stays open until the part leaves the gripper.
void Supervisor::settleAttempt() {
  if (!attempt_open_ || (state_ != State::kAborted && state_ != State::kStopped && state_ != State::kIdle)) return;
  // A close under way may still end holding the part, unless the gripper itself failed (a close
  // that timed out is a failed grasp); an unknown state (the gripper lost) may not.
  const bool gripper_failed = stop_reason_ == StopReason::kGripperTimeout || stop_reason_ == StopReason::kGripperFault;
  if (gripper_status_.state == GripperState::kHolding) return;
  if (gripper_status_.state == GripperState::kMoving && !gripper_failed) return;
  ++counters_.parts_failed;
  attempt_open_ = false;
  log::warn(kLog, "the grasp attempt a stop or fault ended counts as failed: the gripper does not hold the part");
}

void Supervisor::internalError(const std::string& what) {
  const bool repeat = stop_reason_ == StopReason::kInternalError &&
                      (state_ == State::kAborting || state_ == State::kAborted) && what == last_internal_error_;
  last_internal_error_ = what;
  if (repeat) return;  // the same exception every tick is one fault, not a flood
  try {
    abortFor(StopReason::kInternalError, "supervisor", "exception: " + what);
  } catch (const std::exception& e) {  // robot->stop() threw too: Aborting without it
    log::error(kLog, std::string("stopping the robot failed: ") + e.what());
    state_ = State::kAborting;
    phase_ = 0;
  } catch (...) {
    log::error(kLog, "stopping the robot failed: unknown exception");
    state_ = State::kAborting;
    phase_ = 0;
  }
}

CommandResult Supervisor::setUnitMode(packml::UnitMode mode) {
  if (mode == unit_mode_) return CommandResult::kAccepted;
  if (!packml::robotStill(state_)) return CommandResult::kRejectedInState;
  unit_mode_ = mode;
  log::info(kLog, std::string("unit mode ") + packml::name(unit_mode_));
  return CommandResult::kAccepted;
}

void Supervisor::plcHeartbeatSeen() {
  if (warning_ == Warning::kPlcHeartbeatLost) warning_ = Warning::kNone;
}

void Supervisor::plcHeartbeatLost(double timeout_ms) {
  warning_ = Warning::kPlcHeartbeatLost;
  log::error("plc", "PLC heartbeat lost");
  Command action = Command::kHold;
  if (config_.plc.heartbeat_loss_action == HeartbeatLossAction::kStop) action = Command::kStop;
  if (config_.plc.heartbeat_loss_action == HeartbeatLossAction::kAbort) action = Command::kAbort;
  if (packml::next(state_, action)) {
    command(action);
    fault(StopReason::kPlcHeartbeatLost, "plc",
          "no PlcHeartbeat change within " + std::to_string(static_cast<int>(timeout_ms)) + " ms");
  }
}

void Supervisor::handleDio() {
  auto& dio = devices_.dio;
  if (!dio || !dio->connected()) return;
  const auto real_now = std::chrono::steady_clock::now();
  const auto debounce = std::chrono::duration<double, std::milli>(config_.dio.debounce_ms);
  for (const auto& [signal, channel] : config_.dio.inputs) {
    const bool raw = dio->input(channel);
    auto [it, inserted] = inputs_.try_emplace(signal);
    Debounced& d = it->second;
    if (inserted) {  // first read is the baseline: no edge at start-up
      d.stable = d.raw = raw;
      d.since = real_now;
      continue;
    }
    if (raw != d.raw) {
      d.raw = raw;
      d.since = real_now;
    }
    if (d.raw != d.stable && real_now - d.since >= debounce) {
      d.stable = d.raw;
      const bool rising = d.stable;
      if (signal == "estop") continue;  // level-triggered below
      if (!rising) continue;
      if (signal == "start") command(Command::kStart);
      if (signal == "stop") command(Command::kStop);
      if (signal == "reset") command(packml::next(state_, Command::kReset) ? Command::kReset : Command::kClear);
      if (signal == "gripper_open") gripperCommand(1);
      if (signal == "gripper_close") gripperCommand(2);
    }
  }
  // E-stop is normally closed: an open line (false) aborts, and keeps aborting while open.
  const auto e = inputs_.find("estop");
  if (e != inputs_.end() && !e->second.stable && state_ != State::kAborting &&
      state_ != State::kAborted && state_ != State::kClearing) {  // Clearing waits for it
    abortFor(StopReason::kEstop, "dio", "E-stop input open");
  }
  const auto out = [&](const char* name, bool v) {
    const auto it = config_.dio.outputs.find(name);
    if (it != config_.dio.outputs.end()) dio->setOutput(it->second, v);
  };
  out("ready", state_ == State::kIdle);
  out("running", state_ == State::kExecute);
  out("fault", state_ == State::kAborting || state_ == State::kAborted);
  out("part_in_gripper", gripper_status_.state == GripperState::kHolding);
  out("bin_empty", state_ == State::kSuspended && stop_reason_ == StopReason::kBinEmpty);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(real_now - started_real_).count();
  out("heartbeat", (ms / 500) % 2 == 1);
}

void Supervisor::checkDevices() {
  // A status that cannot be read (the call throws) leaves no status: not connected, not moving.
  robot_status_ = RobotStatus{};
  gripper_status_ = GripperStatus{};
  robot_status_ = devices_.robot->status();
  gripper_status_ = devices_.gripper->status();
  camera_ok_ = devices_.line ? devices_.line->cameraConnected() : devices_.camera->connected();
  if (devices_.line) conveyorChecks();
  const bool in_safety_state = state_ == State::kAborting || state_ == State::kAborted ||
                               state_ == State::kClearing || state_ == State::kStopped ||
                               state_ == State::kResetting;
  if (in_safety_state) return;
  // Every state past Resetting needs all devices.
  if (!camera_ok_) abortFor(StopReason::kCameraLost, "camera", "camera disconnected");
  else if (!robot_status_.connected) abortFor(StopReason::kRobotLost, "robot",
                                                   robot_status_.fault.empty() ? "robot disconnected" : robot_status_.fault);
  else if (!robot_status_.fault.empty()) abortFor(StopReason::kRobotFault, "robot", robot_status_.fault);
  else if (!robot_status_.base_T_tcp.matrix().allFinite())
    abortFor(StopReason::kRobotFault, "robot", "the robot reports a non-finite TCP pose");
  else if (!gripper_status_.connected) abortFor(StopReason::kGripperFault, "gripper", "gripper disconnected");
  else if (!gripper_status_.fault.empty()) abortFor(StopReason::kGripperFault, "gripper", gripper_status_.fault);
  else if (devices_.dio && !devices_.dio->connected()) abortFor(StopReason::kDioLost, "dio", "digital I/O disconnected");
  else if (devices_.line && !belt_status_.connected) abortFor(StopReason::kBeltFault, "belt", "belt drive disconnected");
  else if (devices_.line && !belt_status_.fault.empty()) abortFor(StopReason::kBeltFault, "belt", belt_status_.fault);
}

void Supervisor::runState() {
  const TimePoint now = clock_.now();
  switch (state_) {
    case State::kResetting: runResetting(); break;
    case State::kStarting:
      target_count_ = config_.cycle.target_count;
      part_id_ = 0;
      place_slot_ = 0;
      if (plc_) {
        const plc::RunRecipe r = plc_->recipe();
        part_id_ = r.part_id;
        place_slot_ = r.place_slot;
        if (r.target_count != 0) target_count_ = r.target_count;
      }
      placed_this_run_ = 0;
      empty_scans_ = 0;
      failed_at_.clear();
      step_ = Step::kScan;
      cycle_active_ = false;
      scan_.reset();
      // A scan from before the stop or abort is stale: the bin may have changed since.
      if (ready(scan_job_)) scan_job_.get();
      if (devices_.line) {
        if (conveyorStart()) complete();
        break;
      }
      log::info(kLog, "cycle armed: part " + config_.parts[static_cast<size_t>(part_id_)].name +
                          ", target " + (target_count_ ? std::to_string(target_count_) : std::string("until empty")) +
                          ", place slot " + std::to_string(place_slot_));
      complete();
      break;
    case State::kExecute: runExecute(); break;
    case State::kHolding:
    case State::kStopping:
      // Holding: safe stop at the next waypoint; Stopping: finish the current motion.
      if (!robot_status_.moving) {
        if (move_timing_) cycle_robot_ms_ += toMs(now - move_started_);  // Held is not moving
        move_timing_ = false;
        if (state_ == State::kStopping) {
          step_ = Step::kNone;
          pending_move_.reset();
          cycle_active_ = false;
        }
        complete();
      }
      break;
    case State::kSuspending:
    case State::kCompleting:
      // Out of the camera's way and ready for a refill: go home.
      if (phase_ == 0 && !robot_status_.moving) {
        const Status s = devices_.robot->moveTo(config_.robot.home, 1.0);
        if (!s) return abortFor(StopReason::kRobotFault, "robot", s.error().message);
        phase_ = 1;
        phase_deadline_ = now + fromMs(config_.robot.move_timeout_ms);
      } else if (phase_ == 1) {
        if (!robot_status_.moving) {
          if (state_ == State::kCompleting) stop_reason_ = StopReason::kTargetReached;
          complete();
        } else if (now > phase_deadline_) {
          abortFor(StopReason::kRobotTimeout, "robot", "move home timed out");
        }
      }
      break;
    case State::kAborting:
      if (!robot_status_.moving) complete();
      break;
    case State::kClearing: {
      const Status s = devices_.robot->clearFault();
      if (!s) {
        fault(StopReason::kRobotFault, "robot", "fault not cleared: " + s.error().message);
        enter(State::kAborting);
        break;
      }
      const auto e = inputs_.find("estop");
      if (e != inputs_.end() && !e->second.stable) {
        warning_ = Warning::kEstopActive;
        break;  // stays in Clearing until the E-stop closes (or Abort)
      }
      stop_reason_ = StopReason::kNone;
      complete();
      break;
    }
    case State::kUnholding:
    case State::kUnsuspending:
      complete();
      break;
    default:
      break;
  }
}

Status Supervisor::checkAllDevices() {
  if (devices_.line) {
    if (auto s = devices_.line->connect(); !s) return s;
  } else if (auto s = devices_.camera->connected() ? success() : devices_.camera->connect(); !s) {
    return Error{"camera: " + s.error().message};
  }
  if (auto s = devices_.robot->connect(); !s) return Error{"robot: " + s.error().message};
  if (auto s = devices_.gripper->connect(); !s) return Error{"gripper: " + s.error().message};
  if (devices_.dio)
    if (auto s = devices_.dio->connect(); !s) return Error{"dio: " + s.error().message};
  return success();
}

void Supervisor::runResetting() {
  const TimePoint now = clock_.now();
  switch (phase_) {
    case 0:
      if (connect_job_.valid() && !ready(connect_job_)) return;  // an earlier check still runs
      if (scanRunning()) return;
      connect_job_ = submit<Status>(executor_, [this]() -> Status {
        try {
          return checkAllDevices();
        } catch (const std::exception& e) {
          return Error{std::string("exception: ") + e.what()};
        } catch (...) {
          return Error{"unknown exception"};
        }
      });
      phase_ = 1;
      phase_deadline_ = now + fromMs(config_.cycle.step_timeout_ms);
      break;
    case 1: {
      if (!ready(connect_job_)) {
        if (now > phase_deadline_) abortFor(StopReason::kDeviceCheckFailed, "supervisor", "device check timed out");
        return;
      }
      const Status s = connect_job_.get();
      if (!s) return abortFor(StopReason::kDeviceCheckFailed, "supervisor", s.error().message);
      if (auto c = devices_.robot->clearFault(); !c)
        return abortFor(StopReason::kRobotFault, "robot", c.error().message);
      const Status m = devices_.robot->moveTo(config_.robot.home, 1.0);
      if (!m) return abortFor(StopReason::kRobotFault, "robot", m.error().message);
      phase_ = 2;
      phase_deadline_ = now + fromMs(config_.robot.move_timeout_ms);
      break;
    }
    case 2:
      if (robot_status_.moving) {
        if (now > phase_deadline_) abortFor(StopReason::kRobotTimeout, "robot", "homing timed out");
        return;
      }
      if (gripper_status_.state == GripperState::kHolding) {
        warning_ = Warning::kPartHeldAtReset;  // never dropped: the operator decides
        log::warn(kLog, text(warning_));
        phase_ = 4;
        return;
      }
      if (const Status g = devices_.gripper->open(); !g)
        return abortFor(StopReason::kGripperFault, "gripper", g.error().message);
      phase_ = 3;
      phase_deadline_ = now + fromMs(config_.gripper.command_timeout_ms);
      break;
    case 3:
      if (gripper_status_.state == GripperState::kOpen) {
        phase_ = 4;
      } else if (now > phase_deadline_) {
        abortFor(StopReason::kGripperTimeout, "gripper", "open timed out at reset");
      }
      break;
    case 4:
      complete();
      break;
  }
}

bool Supervisor::scanRunning() const { return scan_job_.valid() && !ready(scan_job_); }

void Supervisor::startScan() {
  if (scan_job_.valid()) return;  // one at a time
  const Pose base_T_camera = config_.camera.base_T_camera;
  const int part = part_id_;
  *scan_capturing_ = true;
  scan_job_ = submit<ScanOutcome>(executor_, [this, base_T_camera, part, capturing = scan_capturing_]() {
    ScanOutcome out;
    out.part_index = part;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      auto frame = devices_.camera->capture();
      *capturing = false;
      if (!frame) {
        out.capture_error = frame.error().message;
        return out;
      }
      out.frame = std::move(frame.value());
      if (const std::string bad = malformedFrame(out.frame); !bad.empty()) {
        out.capture_error = "camera: " + bad;
        out.camera_fault = true;
        return out;
      }
    } catch (const std::exception& e) {
      out.capture_error = std::string("camera: exception in capture: ") + e.what();
      out.camera_fault = true;
      return out;
    } catch (...) {
      out.capture_error = "camera: unknown exception in capture";
      out.camera_fault = true;
      return out;
    }
    try {
      out.result = devices_.perception->perceive(out.frame, base_T_camera, part);
    } catch (const std::exception& e) {
      out.result = Error{std::string("exception: ") + e.what()};
    } catch (...) {
      out.result = Error{"unknown exception"};
    }
    out.wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out;
  });
  // On the wall clock: capture and perception take CPU time, which the simulator's time_scale
  // does not shorten.
  scan_deadline_ = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double, std::milli>(
                       config_.perception.timeout_ms + config_.camera.capture_timeout_ms));
}

void Supervisor::startMove(const Pose& target, double speed, Step next) {
  pending_move_ = target;
  pending_speed_ = speed;
  step_ = next;
  move_issued_ = false;
}

bool Supervisor::moveDone(StopReason timeout_reason) {
  const TimePoint now = clock_.now();
  if (!move_issued_) {
    if (robot_status_.moving) return false;
    const Status s = devices_.robot->moveTo(*pending_move_, pending_speed_);
    if (!s) {
      abortFor(StopReason::kRobotFault, "robot", s.error().message);
      return false;
    }
    move_issued_ = true;
    move_started_ = now;
    move_timing_ = true;
    step_deadline_ = now + fromMs(config_.robot.move_timeout_ms);
    // The status read this tick predates the move.
    robot_status_.moving = true;
    return false;
  }
  if (robot_status_.moving) {
    if (now > step_deadline_) abortFor(timeout_reason, "robot", "move timed out");
    return false;
  }
  if (move_timing_) cycle_robot_ms_ += toMs(now - move_started_);
  move_timing_ = false;  // a step may ask again once its move is done: counted once
  return true;
}

Pose Supervisor::withOffsetAlongApproach(const Pose& grasp, double mm) const {
  Pose p = grasp;
  p.translation() -= grasp.linear().col(2) * mm;  // back along the approach (grasp z)
  return p;
}

void Supervisor::recordScan(const ScanOutcome& s) {
  auto r = std::make_shared<ScanRecord>();
  r->id = last_scan_ ? last_scan_->id + 1 : 1;
  r->time = std::chrono::system_clock::now();
  r->part_index = s.part_index;
  r->wall_ms = s.wall_ms;
  if (!s.capture_error.empty()) {
    r->error = s.capture_error;
  } else {
    r->frame = s.frame;
    if (s.result)
      r->result = s.result.value();
    else
      r->error = s.result.error().message;
  }
  last_scan_ = std::move(r);
}

void Supervisor::saveScan(const std::string& reason) {
  if (!devices_.archive || !scan_) return;
  const PerceptionResult* r = scan_->result ? &scan_->result.value() : nullptr;
  auto folder = devices_.archive->save(reason, scan_->frame, r, scan_->part_index);
  if (folder)
    log::warn(kLog, reason + ": scan saved in " + folder.value());
  else
    log::warn(kLog, reason + ": scan not saved: " + folder.error().message);
}

void Supervisor::failedAttempt(const std::string& why) {
  ++counters_.parts_failed;
  attempt_open_ = false;
  warning_ = Warning::kGraspFailed;
  log::warn(kLog, "grasp failed (" + why + ") at " + poseText(current_grasp_.base_T_grasp));
  saveScan("grasp failed: " + why);
}

void Supervisor::beginCycle(TimePoint now) {
  cycle_active_ = true;
  cycle_start_ = now;
  cycle_robot_ms_ = cycle_gripper_ms_ = 0;
}

void Supervisor::finishCycle(bool placed) {
  const TimePoint now = clock_.now();
  ++counters_.cycles;
  counters_.last_cycle_ms = toMs(now - cycle_start_);
  counters_.last_cycle_robot_ms = cycle_robot_ms_;
  counters_.last_cycle_gripper_ms = cycle_gripper_ms_;
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "cycle " << counters_.cycles << ": " << (placed ? "placed" : "gave up") << " in "
    << counters_.last_cycle_ms / 1000.0 << " s (robot moving " << cycle_robot_ms_ / 1000.0 << " s, gripper "
    << cycle_gripper_ms_ / 1000.0 << " s), perception " << counters_.last_perception_ms
    << " ms, placed " << counters_.parts_placed << ", failed " << counters_.parts_failed;
  log::info(kLog, s.str());
  cycle_active_ = false;
  step_ = Step::kChoose;
  if (placed && target_count_ > 0 && placed_this_run_ >= target_count_) complete();
}

bool Supervisor::gripperTo(bool close, Step next) {
  if (const Status s = close ? devices_.gripper->close() : devices_.gripper->open(); !s) {
    abortFor(StopReason::kGripperFault, "gripper", s.error().message);
    return false;
  }
  gripper_status_.state = GripperState::kMoving;  // the status read this tick predates the command
  gripper_started_ = clock_.now();
  step_ = next;
  step_deadline_ = clock_.now() + fromMs(config_.gripper.command_timeout_ms);
  return false;
}

bool Supervisor::gripperOpened(const char* timeout_text) {
  if (gripper_status_.state == GripperState::kOpen) {
    cycle_gripper_ms_ += toMs(clock_.now() - gripper_started_);
    return true;
  }
  if (clock_.now() > step_deadline_) abortFor(StopReason::kGripperTimeout, "gripper", timeout_text);
  return false;
}

void Supervisor::runExecute() {
  // Several steps may finish in one tick when nothing has to wait.
  for (int guard = 0; guard < 8 && state_ == State::kExecute; ++guard)
    if (!(devices_.line ? runConveyorStep() : runCycleStep())) break;
}

bool Supervisor::runCycleStep() {
  const TimePoint now = clock_.now();
  switch (step_) {
    case Step::kNone:
    case Step::kScan:
      startScan();
      step_ = Step::kWaitScan;
      return true;
    case Step::kWaitScan:
    case Step::kChoose: {
      if (!scan_) {
        if (!scan_job_.valid()) {
          startScan();
          return false;
        }
        if (!ready(scan_job_)) {
          if (std::chrono::steady_clock::now() > scan_deadline_) {
            if (*scan_capturing_)
              abortFor(StopReason::kCameraTimeout, "camera", "capture did not return");
            else
              abortFor(StopReason::kPerceptionTimeout, "perception", "scan timed out");
          }
          return false;
        }
        scan_ = scan_job_.get();
        recordScan(*scan_);
        candidate_ = 0;
        attempts_this_cycle_ = 0;
        if (!scan_->capture_error.empty()) {
          const bool lost = !devices_.camera->connected();
          abortFor(scan_->camera_fault ? StopReason::kCameraFault
                   : lost           ? StopReason::kCameraLost
                                    : StopReason::kCameraTimeout,
                   "camera", scan_->capture_error);
          return false;
        }
        counters_.last_perception_ms = scan_->wall_ms;
        if (!scan_->result) {
          saveScan("perception failed");
          abortFor(StopReason::kPerceptionFailed, "perception", scan_->result.error().message);
          return false;
        }
        counters_.parts_seen = static_cast<int>(scan_->result->objects.size());
      }
      const auto& grasps = scan_->result->grasps;
      // Candidates where a grasp already failed are passed over (the part is still there, as it was).
      const double radius = config_.cycle.failed_grasp_radius_mm;
      while (radius > 0 && candidate_ < grasps.size() &&
             std::any_of(failed_at_.begin(), failed_at_.end(), [&](const Eigen::Vector3d& at) {
               return (grasps[candidate_].base_T_grasp.translation() - at).norm() < radius;
             }))
        ++candidate_;
      if (candidate_ >= grasps.size() ||
          attempts_this_cycle_ > config_.cycle.max_retries) {
        if (cycle_active_) {
          finishCycle(false);  // every candidate of this scan failed
          scan_.reset();
          return true;
        }
        // Empty is what the bin's depths say; recognition finding nothing in an occupied bin is
        // its own reason, never "empty".
        struct NothingToPick {
          StopReason why;
          Warning warning;
          const char* saved_as;
          const char* said;
        };
        static const NothingToPick kNoneGraspable{StopReason::kNoGraspablePart, Warning::kNothingFound,
                                                  "no graspable part", "scan found parts but no graspable one"};
        static const NothingToPick kUnrecognized{StopReason::kContentsNotRecognized, Warning::kContentsNotRecognized,
                                                 "contents not recognized",
                                                 "scan saw contents in the bin but recognized no part"};
        static const NothingToPick kEmpty{StopReason::kBinEmpty, Warning::kNothingFound, "no parts found",
                                          "scan found no parts"};
        const PerceptionResult& r = *scan_->result;
        const bool unrecognized = r.objects.empty() && r.contents == BinContents::kOccupied;
        const NothingToPick& nothing = !r.objects.empty() ? kNoneGraspable : unrecognized ? kUnrecognized : kEmpty;
        ++empty_scans_;
        warning_ = nothing.warning;
        saveScan(nothing.saved_as);
        log::info(kLog, std::string(nothing.said) +
                            (unrecognized ? " (" + std::to_string(static_cast<int>(r.occupied_area_mm2)) + " mm2 covered, up to " +
                                                std::to_string(static_cast<int>(r.heap_height_mm)) + " mm above the floor)"
                                          : "") +
                            (r.reason.empty() ? "" : ": " + r.reason));
        scan_.reset();
        if (empty_scans_ >= config_.cycle.empty_scans_before_suspend) {
          empty_scans_ = 0;
          stop_reason_ = nothing.why;
          log::info(kLog, std::string("suspending: ") + text(stop_reason_));
          enter(State::kSuspending);
          return false;
        }
        startScan();
        step_ = Step::kWaitScan;
        return false;
      }
      empty_scans_ = 0;
      if (!cycle_active_) beginCycle(now);
      current_grasp_ = grasps[candidate_];
      startMove(withOffsetAlongApproach(current_grasp_.base_T_grasp, config_.cycle.approach_mm), 1.0,
                Step::kApproach);
      return true;
    }
    case Step::kApproach:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      startMove(current_grasp_.base_T_grasp, 0.3, Step::kDescend);
      return true;
    case Step::kDescend:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      if (attempt_open_) {  // a part held since before a Reset: it was never placed by the station
        ++counters_.parts_failed;
        log::warn(kLog, "a grasp attempt left open since before the last Reset counts as failed");
      }
      ++counters_.grasp_attempts;
      attempt_open_ = true;
      return gripperTo(true, Step::kClose);
    case Step::kClose:
      if (gripper_status_.state == GripperState::kMoving || gripper_status_.state == GripperState::kUnknown) {
        if (now > step_deadline_) abortFor(StopReason::kGripperTimeout, "gripper", "close timed out");
        return false;
      }
      cycle_gripper_ms_ += toMs(now - gripper_started_);
      step_ = Step::kVerify;
      return true;
    case Step::kVerify:
      if (gripper_status_.state == GripperState::kHolding) {
        counters_.last_grasp = current_grasp_.base_T_grasp;
        counters_.last_score = current_grasp_.score;
        failed_at_.clear();  // the bin has changed
        startMove(liftedBy(current_grasp_.base_T_grasp, config_.cycle.lift_mm), 1.0, Step::kLift);
        return true;
      }
      failedAttempt("no part between the fingers");
      return gripperTo(false, Step::kMissOpen);
    case Step::kMissOpen:
      if (!gripperOpened("open timed out")) return false;
      startMove(withOffsetAlongApproach(current_grasp_.base_T_grasp, config_.cycle.approach_mm), 1.0,
                Step::kMissRetreat);
      return true;
    case Step::kMissRetreat:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      failed_at_.push_back(current_grasp_.base_T_grasp.translation());
      ++candidate_;
      ++attempts_this_cycle_;
      step_ = Step::kChoose;
      return true;
    case Step::kLift: {
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      if (gripper_status_.state != GripperState::kHolding) {
        ++counters_.parts_failed;
        attempt_open_ = false;
        abortFor(StopReason::kPartLost, "gripper", "part lost while lifting");
        return false;
      }
      // The arm is out of the camera's view: scan the next part while this one is placed.
      scan_.reset();
      startScan();
      const Pose& place = config_.cycle.place_poses[static_cast<size_t>(place_slot_)];
      startMove(liftedBy(place, config_.cycle.approach_mm), 1.0, Step::kPlaceAbove);
      return true;
    }
    case Step::kPlaceAbove:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      startMove(config_.cycle.place_poses[static_cast<size_t>(place_slot_)], 0.5, Step::kPlace);
      return true;
    case Step::kPlace:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      // Not placed unless it arrived: it may have slipped, or the PLC opened the gripper in Held.
      if (gripper_status_.state != GripperState::kHolding) {
        ++counters_.parts_failed;
        attempt_open_ = false;
        abortFor(StopReason::kPartLost, "gripper", "part lost while carrying it to the place pose");
        return false;
      }
      return gripperTo(false, Step::kRelease);
    case Step::kRelease:
      if (!gripperOpened("release timed out")) return false;
      // Placed once it is out of the gripper at the place pose, whatever happens on the way back.
      ++counters_.parts_placed;
      ++placed_this_run_;
      attempt_open_ = false;
      startMove(liftedBy(config_.cycle.place_poses[static_cast<size_t>(place_slot_)], config_.cycle.approach_mm),
                1.0, Step::kRetreat);
      return true;
    case Step::kRetreat:
      if (!moveDone(StopReason::kRobotTimeout)) return false;
      finishCycle(true);
      return state_ == State::kExecute;
    default:  // a conveyor station's steps (runConveyorStep)
      break;
  }
  return false;
}

void Supervisor::publish() {
  if (plc_) plc_->publish(plcStatus(), std::chrono::steady_clock::now());
}

plc::StationStatus Supervisor::plcStatus() const {
  plc::StationStatus s;
  s.state = state_;
  s.unit_mode = unit_mode_;
  s.stop_reason = stop_reason_;
  s.warning = warning_;
  s.part_id = part_id_;
  s.parts_placed = counters_.parts_placed;
  s.parts_failed = counters_.parts_failed;
  s.bins_exchanged = counters_.bins_exchanged;
  s.cycles = counters_.cycles;
  s.parts_seen = counters_.parts_seen;
  s.last_cycle_ms = counters_.last_cycle_ms;
  s.last_perception_ms = counters_.last_perception_ms;
  s.last_cycle_robot_ms = counters_.last_cycle_robot_ms;
  s.last_cycle_gripper_ms = counters_.last_cycle_gripper_ms;
  s.gripper = gripper_status_.state;
  s.last_grasp = counters_.last_grasp;
  s.last_score = counters_.last_score;
  s.robot_moving = robot_status_.moving;
  s.robot_ok = robot_status_.connected && robot_status_.fault.empty();
  s.camera_ok = camera_ok_;
  s.belt_speed_mm_s = counters_.belt_speed_mm_s;
  s.bits_missed = counters_.bits_missed;
  s.bits_rejected = counters_.bits_rejected;
  s.last_class = counters_.last_class;
  s.last_angle_deg = counters_.last_angle_deg;
  s.last_heading_deg = counters_.last_heading_deg;
  s.bits_tracked = counters_.bits_tracked;
  for (size_t i = 0; i < s.class_placed.size() && i < counters_.class_placed.size(); ++i)
    s.class_placed[i] = counters_.class_placed[i];
  return s;
}

}  // namespace picker
