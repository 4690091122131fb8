#include "supervisor/supervisor.hpp"

#include "core/log.hpp"
#include "supervisor/supervisor_util.hpp"

namespace picker {

using packml::Command;
using packml::State;
using plc::CommandResult;

using detail::ready;

namespace {
const char* kLog = "supervisor";

// A bin's cycle, or a belt's, with the line's approach and descent speeds.
std::vector<motion::SequenceStep> pickSteps(const StationConfig& c, const conveyor::ConveyorLine* line) {
  motion::SequenceOptions o;
  o.move_timeout = std::chrono::milliseconds(static_cast<int64_t>(c.robot.move_timeout_ms));
  o.gripper_timeout = std::chrono::milliseconds(static_cast<int64_t>(c.gripper.command_timeout_ms));
  o.push_speed = c.cycle.push.speed;
  if (!line) return motion::standardPickSteps(o);
  o.approach_speed = line->config().pick.approach_speed;
  o.descend_speed = line->config().pick.descend_speed;
  return motion::conveyorPickSteps(o);
}

// Every device behind a catch: a driver's exception is that device's fault, never the tick's.
template <class Guarded, class Device>
void guard(std::unique_ptr<Device>& d) {
  if (d) d = std::make_unique<Guarded>(std::move(d));
}

Devices guarded(Devices d) {
  guard<GuardedCamera>(d.camera);
  guard<GuardedRobot>(d.robot);
  guard<GuardedGripper>(d.gripper);
  guard<GuardedDigitalIo>(d.dio);
  return d;
}

}  // namespace

Supervisor::Supervisor(const StationConfig& config, Devices devices, const Clock& clock,
                       plc::PlcImage* plc, Executor* executor, const Clock* wall_clock)
    : config_(config),
      devices_(guarded(std::move(devices))),
      clock_(clock),
      wall_(wall_clock ? *wall_clock : steady_),
      own_executor_(executor ? nullptr : std::make_unique<ThreadExecutor>()),
      executor_(executor ? *executor : *own_executor_),
      plc_(plc ? std::make_unique<plc::PlcAdapter>(*plc, config.plc) : nullptr),
      fault_log_(static_cast<size_t>(config.diagnostics.fault_log_size)),
      sequence_(pickSteps(config, devices_.line.get())) {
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
  if (s != State::kExecute) next_cycle_from_.reset();  // a cycle's time runs on only while the station does
  if (devices_.line) conveyorEnter(s);
  switch (s) {
    case State::kStarting:
      warning_ = Warning::kNone;
      sequence_.reset();
      break;
    case State::kAborting:
      at_place_ = false;
      devices_.robot->stop();  // at once; the gripper is left as it is
      sequence_.reset();
      break;
    case State::kResetting:
      warning_ = Warning::kNone;
      at_place_ = false;  // the robot goes home
      break;
    case State::kSuspending:
    case State::kCompleting:
      at_place_ = false;  // the robot goes home
      break;
    case State::kUnholding:
      sequence_.resume(now);
      break;
    case State::kUnsuspending:  // after a refill, or a person's hand in the bin: look again
      scan_.reset();
      step_ = devices_.line ? Step::kConvChoose : Step::kScan;
      empty_scans_ = 0;
      pushes_in_a_row_ = 0;
      forgetTried();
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
  forgetTried();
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
  recordFault(code, component, text_);
}

void Supervisor::recordFault(StopReason code, const std::string& component, const std::string& text_) {
  fault_log_.add({code, text_, component, std::chrono::system_clock::now()});
  log::error(component, std::string(text(code)) + ": " + text_);
}

void Supervisor::abortOn(Component c, const Error& e) { abortFor(stopReasonFor(c, e.code), name(c), e.message); }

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
    if (plc_) plc_->take(*this, wall_.now());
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

void Supervisor::handleDio() {
  auto& dio = devices_.dio;
  if (!dio || !dio->connected()) return;
  const TimePoint real_now = wall_.now();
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
    case State::kStarting: runStarting(); break;
    case State::kExecute: runExecute(); break;
    case State::kHolding:
    case State::kStopping:
      // Holding: safe stop at the next waypoint; Stopping: finish the current motion.
      if (!robot_status_.moving) {
        sequence_.robotStopped(now);  // Held is not moving
        if (state_ == State::kStopping) {
          step_ = Step::kNone;
          sequence_.reset();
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
        if (!s) return abortOn(Component::kRobot, s.error());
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

void Supervisor::runStarting() {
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
  pushes_in_a_row_ = 0;
  push_robot_ms0_.reset();
  forgetTried();
  step_ = Step::kScan;
  cycle_active_ = false;
  scan_.reset();
  // A scan from before the stop or abort is stale: the bin may have changed since.
  if (ready(scan_job_)) scan_job_.get();
  if (devices_.line) {
    if (conveyorStart()) complete();
    return;
  }
  log::info(kLog, "cycle armed: part " + config_.parts[static_cast<size_t>(part_id_)].name +
                      ", target " + (target_count_ ? std::to_string(target_count_) : std::string("until empty")) +
                      ", place slot " + std::to_string(place_slot_));
  complete();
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
        return abortOn(Component::kRobot, c.error());
      const Status m = devices_.robot->moveTo(config_.robot.home, 1.0);
      if (!m) return abortOn(Component::kRobot, m.error());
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
        return abortOn(Component::kGripper, g.error());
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

}  // namespace picker
