#include "supervisor/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/log.hpp"
#include "supervisor/supervisor_util.hpp"

// The bin station's cycle: scans, the choice of a grasp, and the pick sequence run on it
// (motion/pick_sequence.hpp). The conveyor station's is in supervisor_conveyor.cpp.
namespace picker {

using packml::State;
using detail::poseText;
using detail::ready;

namespace {
const char* kLog = "supervisor";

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
    auto frame = devices_.camera->capture();  // a GuardedCamera: it does not throw
    *capturing = false;
    if (!frame) {
      out.capture_error = frame.error();
      return out;
    }
    out.frame = std::move(frame.value());
    if (const std::string bad = malformedFrame(out.frame); !bad.empty()) {
      out.capture_error = Error{"camera: " + bad, ErrorCode::kBadData};
      return out;
    }
    try {
      out.result = devices_.perception->perceive(out.frame, base_T_camera, part);
    } catch (const std::exception& e) {
      out.result = Error{std::string("exception: ") + e.what(), ErrorCode::kException};
    } catch (...) {
      out.result = Error{"unknown exception", ErrorCode::kException};
    }
    out.wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out;
  });
  // On the wall clock: capture and perception take CPU time, which the simulator's time_scale
  // does not shorten.
  scan_deadline_ = wall_.now() + fromMs(config_.perception.timeout_ms + config_.camera.capture_timeout_ms);
}

void Supervisor::recordScan(const ScanOutcome& s) {
  auto r = std::make_shared<ScanRecord>();
  r->id = last_scan_ ? last_scan_->id + 1 : 1;
  r->time = std::chrono::system_clock::now();
  r->part_index = s.part_index;
  r->wall_ms = s.wall_ms;
  if (s.capture_error) {
    r->error = s.capture_error->message;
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
  sequence_robot_ms0_ = push_robot_ms0_.value_or(sequence_.robotMs());
  push_robot_ms0_.reset();
  sequence_gripper_ms0_ = sequence_.gripperMs();
}

void Supervisor::finishCycle(bool placed) {
  const TimePoint now = clock_.now();
  ++counters_.cycles;
  cycle_robot_ms_ = sequence_.robotMs() - sequence_robot_ms0_;
  cycle_gripper_ms_ = sequence_.gripperMs() - sequence_gripper_ms0_;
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

void Supervisor::runExecute() {
  // Several steps may finish in one tick when nothing has to wait.
  for (int guard = 0; guard < 8 && state_ == State::kExecute; ++guard)
    if (!(devices_.line ? runConveyorStep() : runCycleStep())) break;
}

const char* Supervisor::cycleStep() const {
  const bool in_cycle = state_ == State::kExecute || state_ == State::kHolding || state_ == State::kHeld ||
                        state_ == State::kUnholding || state_ == State::kStopping;
  if (!in_cycle) return "none";
  switch (step_) {
    case Step::kNone: return "none";
    case Step::kScan:
    case Step::kWaitScan: return "waiting for the scan";
    case Step::kChoose: return "choosing a grasp";
    case Step::kSequence: return sequence_.stepName();
    case Step::kConvChoose: return "choosing a bit";
  }
  return "none";
}

bool Supervisor::runCycleStep() {
  switch (step_) {
    case Step::kNone:
    case Step::kScan:
      startScan();
      step_ = Step::kWaitScan;
      return true;
    case Step::kWaitScan:
    case Step::kChoose: return chooseGrasp(clock_.now());
    case Step::kSequence: return advanceSequence(clock_.now());
    case Step::kConvChoose: break;  // a conveyor station's (runConveyorStep)
  }
  return false;
}

bool Supervisor::takeScan() {
  if (!scan_job_.valid()) {
    startScan();
    return false;
  }
  if (!ready(scan_job_)) {
    if (wall_.now() > scan_deadline_) {
      // The reason by the fault matrix, as for any other timeout of the two.
      if (*scan_capturing_)
        abortOn(Component::kCamera, Error{"capture did not return", ErrorCode::kTimeout});
      else
        abortOn(Component::kPerception, Error{"scan timed out", ErrorCode::kTimeout});
    }
    return false;
  }
  scan_ = scan_job_.get();
  recordScan(*scan_);
  candidate_ = 0;
  attempts_this_cycle_ = 0;
  if (scan_->capture_error) {
    abortOn(Component::kCamera, *scan_->capture_error);
    return false;
  }
  counters_.last_perception_ms = scan_->wall_ms;
  if (!scan_->result) {
    saveScan("perception failed");
    abortOn(Component::kPerception, scan_->result.error());
    return false;
  }
  counters_.parts_seen = static_cast<int>(scan_->result->objects.size());
  afterPush();
  return true;
}

// The first scan after a push: where the pushed part has gone, the bin has changed, and the parts
// whose grasps failed (one may have lain under it) and the pushes are tried again. Where it still
// lies, the push moved nothing, and neither is.
void Supervisor::afterPush() {
  if (!pushed_part_at_) return;
  const Eigen::Vector3d was = *pushed_part_at_;
  pushed_part_at_.reset();
  const Pose& base_T_camera = config_.camera.base_T_camera;
  const auto& objects = scan_->result->objects;
  const bool still_there = std::any_of(objects.begin(), objects.end(), [&](const PerceivedPart& o) {
    return triedNear({was}, base_T_camera * o.camera_T_part.translation());
  });
  if (!still_there) forgetTried();
}

void Supervisor::forgetTried() {
  failed_at_.clear();
  pushed_from_.clear();
  pushed_part_at_.reset();
}

bool Supervisor::chooseGrasp(TimePoint now) {
  if (!scan_) {
    // The next grasp is not known yet: out of the place's way first.
    if (at_place_ && !ready(scan_job_)) return beginSequence(motion::StepId::kRetreat, now);
    if (!takeScan()) return false;
  }
  const auto& grasps = scan_->result->grasps;
  // Candidates on a part where a grasp already failed are passed over (the part is still there, as
  // it was, and what held it, another part lying on it, holds it for every grasp).
  while (candidate_ < grasps.size() && triedNear(failed_at_, partOf(grasps[candidate_], *scan_->result))) ++candidate_;
  if (candidate_ >= grasps.size() || attempts_this_cycle_ > config_.cycle.max_retries) {
    if (cycle_active_) {
      finishCycle(false);  // every candidate of this scan failed
      scan_.reset();
      return true;
    }
    return nothingToPick();
  }
  empty_scans_ = 0;
  if (!cycle_active_) beginCycle(next_cycle_from_.value_or(now));
  current_grasp_ = grasps[candidate_];
  current_part_at_ = partOf(current_grasp_, *scan_->result);
  log::debug(kLog, "grasp " + std::to_string(candidate_ + 1) + " of " + std::to_string(grasps.size()) + " at " +
                       poseText(current_grasp_.base_T_grasp) + (at_place_ ? ", leaving the place" : ""));
  return beginSequence(at_place_ ? motion::StepId::kLeavePlace : motion::StepId::kApproach, now);
}

// The base frame through the grasp, which has both frames: the part's origin.
Eigen::Vector3d Supervisor::partOf(const GraspCandidate& g, const PerceptionResult& r) {
  if (g.object < 0 || static_cast<size_t>(g.object) >= r.objects.size()) return g.base_T_grasp.translation();
  return (g.base_T_grasp * g.camera_T_grasp.inverse() * r.objects[static_cast<size_t>(g.object)].camera_T_part).translation();
}

bool Supervisor::triedNear(const std::vector<Eigen::Vector3d>& tried, const Eigen::Vector3d& at) const {
  const double radius = config_.cycle.failed_grasp_radius_mm;
  return std::any_of(tried.begin(), tried.end(), [&](const Eigen::Vector3d& t) { return (at - t).norm() < radius; });
}

// Empty is what the bin's depths say; recognition finding nothing in an occupied bin is its own
// reason, never "empty".
bool Supervisor::nothingToPick() {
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
  // Parts there, none to grasp (or every grasp failed): one is pushed, not where a push has left
  // the bin as it was.
  if (&nothing == &kNoneGraspable && pushes_in_a_row_ < config_.cycle.push.max_in_a_row)
    for (const PushCandidate& push : r.pushes)
      if (!triedNear(pushed_from_, push.base_T_start.translation())) return beginPush(push, clock_.now());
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

motion::CycleGeometry Supervisor::binGeometry() const {
  motion::CycleGeometry g;
  g.place = g.last_place = config_.cycle.place_poses[static_cast<size_t>(place_slot_)];
  g.approach_mm = config_.cycle.approach_mm;
  g.lift_mm = config_.cycle.lift_mm;
  g.blend_mm = config_.cycle.blend_mm;
  return g;
}

bool Supervisor::beginSequence(motion::StepId first, TimePoint now) {
  motion::CycleGeometry g = binGeometry();
  g.grasp = current_grasp_.base_T_grasp;
  sequence_.begin(first, g, now);
  step_ = Step::kSequence;
  return true;
}

// No part can be grasped: one of them is pushed over, and the bin scanned again when the tool is
// back up (Event::kPushed).
bool Supervisor::beginPush(PushCandidate push, TimePoint now) {  // a copy: the scan it came from goes
  ++pushes_in_a_row_;
  pushed_from_.push_back(push.base_T_start.translation());
  const auto& objects = scan_->result->objects;
  if (push.object >= 0 && static_cast<size_t>(push.object) < objects.size())
    pushed_part_at_ = config_.camera.base_T_camera * objects[static_cast<size_t>(push.object)].camera_T_part.translation();
  empty_scans_ = 0;
  // The push's moves belong to the cycle of the next part picked (CycleRobotMs).
  if (!push_robot_ms0_) push_robot_ms0_ = sequence_.robotMs();
  log::info(kLog, "no part of " + std::to_string(scan_->result->objects.size()) + " found can be grasped: pushing one over (" +
                      std::to_string(pushes_in_a_row_) + " of at most " + std::to_string(config_.cycle.push.max_in_a_row) +
                      " in a row) from " + poseText(push.base_T_start) + " to " + poseText(push.base_T_end));
  scan_.reset();
  motion::CycleGeometry g = binGeometry();
  g.push_start = push.base_T_start;
  g.push_end = push.base_T_end;
  sequence_.begin(at_place_ ? motion::StepId::kPushLeave : motion::StepId::kPushAbove, g, now);
  at_place_ = false;
  step_ = Step::kSequence;
  return true;
}

bool Supervisor::advanceSequence(TimePoint now) {
  const motion::Advance a = sequence_.advance(robot_status_, gripper_status_.state, now);
  if (a.failure) {
    if (a.failure->reason == StopReason::kPartLost) {
      ++counters_.parts_failed;
      attempt_open_ = false;
    }
    abortFor(a.failure->reason, a.failure->component, a.failure->text);
    return false;
  }
  onSequenceEvent(a.event, now);
  if (a.move) {
    if (const Status s = devices_.robot->moveAlong(*a.move); !s) {
      abortOn(Component::kRobot, s.error());
      return false;
    }
    // The status read this tick predates the path.
    robot_status_.moving = true;
    robot_status_.waypoints_passed = 0;
  }
  if (a.grip != motion::GripAction::kNone) {
    const bool close = a.grip == motion::GripAction::kClose;
    if (const Status s = close ? devices_.gripper->close() : devices_.gripper->open(); !s) {
      abortOn(Component::kGripper, s.error());
      return false;
    }
    gripper_status_.state = GripperState::kMoving;  // the status read this tick predates the command
  }
  if (!sequence_.active() && step_ == Step::kSequence) step_ = devices_.line ? Step::kConvChoose : Step::kChoose;
  return a.progressed && state_ == State::kExecute;
}

void Supervisor::graspStarted() {
  if (attempt_open_) {  // a part held since before a Reset: it was never placed by the station
    ++counters_.parts_failed;
    log::warn(kLog, "a grasp attempt left open since before the last Reset counts as failed");
  }
  ++counters_.grasp_attempts;
  attempt_open_ = true;
}

void Supervisor::onSequenceEvent(motion::Event e, TimePoint now) {
  using motion::Event;
  if (devices_.line) return onConveyorEvent(e);
  switch (e) {
    case Event::kNone:
    case Event::kLate:  // a bin's parts do not move
      break;
    case Event::kGraspStarted: graspStarted(); break;
    case Event::kHeld:
      counters_.last_grasp = current_grasp_.base_T_grasp;
      counters_.last_score = current_grasp_.score;
      forgetTried();  // the bin has changed
      pushes_in_a_row_ = 0;
      break;
    case Event::kMissed: failedAttempt("no part between the fingers"); break;
    case Event::kPushed:
      ++counters_.pushes;
      [[fallthrough]];  // and the tool is lifted clear of the bin
    case Event::kClearOfBin:
      // The part (or the tool) is out of the camera's view: scan the next one meanwhile.
      scan_.reset();
      startScan();
      break;
    case Event::kPlaced:
      // Placed once it is out of the gripper at the place pose, whatever happens on the way back.
      ++counters_.parts_placed;
      ++placed_this_run_;
      attempt_open_ = false;
      at_place_ = true;
      next_cycle_from_ = now;
      finishCycle(true);
      break;
    case Event::kRetry:
      failed_at_.push_back(current_part_at_);
      ++candidate_;
      ++attempts_this_cycle_;
      step_ = Step::kChoose;
      break;
    case Event::kRetreated:
      at_place_ = false;
      step_ = Step::kChoose;
      break;
  }
}

}  // namespace picker
