// The conveyor station's cycle: the supervisor's PackML, PLC, DIO and device health are the bin
// station's; Execute takes tracked bits off the moving belt and sorts them by class.
#include <cmath>
#include <sstream>

#include "core/log.hpp"
#include "motion/move_estimate.hpp"
#include "supervisor/supervisor.hpp"
#include "supervisor/supervisor_util.hpp"

namespace picker {

using motion::liftedBy;
using detail::poseText;
using packml::State;

namespace {

const char* kLog = "conveyor";
constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d rotZ(double deg) { return Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

// Pointing down at the belt, the jaws closing across the bit: the closing axis (TCP x) square to
// its axis, turned the short way (a parallel gripper is the same turned half a turn).
Pose graspOnBelt(const conveyor::PickConfig& p, const cv::Point2d& at, double angle_deg) {
  double yaw = angle_deg + 90;
  while (yaw > 90) yaw -= 180;
  while (yaw <= -90) yaw += 180;
  Pose belt_T_tcp = Pose::Identity();
  belt_T_tcp.linear() = rotZ(yaw) * Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  belt_T_tcp.translation() = Eigen::Vector3d(at.x, at.y, p.grasp_height_mm);
  return p.base_T_belt * belt_T_tcp;
}

// The slot's pose turned about the base z so the bit lies along the slot's x, tip first, and moved
// along it by where the fingers hold the bit, so that its middle comes to the slot's point.
Pose placeFor(const Pose& slot, const conveyor::PickConfig& p, const conveyor::PickPlan& plan, const Pose& grasp) {
  const Eigen::Vector3d x = grasp.linear().col(0);
  const Eigen::Vector3d h = p.base_T_belt.linear() * Eigen::Vector3d(std::cos(plan.heading_deg * kPi / 180),
                                                                     std::sin(plan.heading_deg * kPi / 180), 0);
  const double turn = (std::atan2(x.y(), x.x()) - std::atan2(h.y(), h.x())) * 180 / kPi;
  Pose out = slot;
  out.linear() = rotZ(turn) * slot.linear();
  Eigen::Vector3d along = slot.linear().col(0);
  along.z() = 0;
  if (along.norm() > 1e-9) out.translation() += along.normalized() * plan.offset_mm;
  return out;
}

}  // namespace

std::shared_ptr<const conveyor::LineView> Supervisor::lineView() const {
  return devices_.line ? devices_.line->lastView() : nullptr;
}

bool Supervisor::conveyorStart() {
  plan_.reset();
  conv_idle_since_ = clock_.now();
  step_ = Step::kConvChoose;
  if (const Status s = devices_.line->start(); !s) {
    abortFor(StopReason::kCameraTimeout, "camera", s.error().message);
    return false;
  }
  log::info(kLog, "cycle armed: belt at " + std::to_string(static_cast<int>(devices_.line->config().belt.speed_mm_s)) +
                      " mm/s, target " + (target_count_ ? std::to_string(target_count_) : std::string("until the belt is empty")));
  return true;
}

void Supervisor::conveyorEnter(State s) {
  auto& line = *devices_.line;
  // The belt runs only while the station picks from it: a held or stopped station lets no bit by.
  const bool run = s == State::kExecute;
  if (belt_status_.connected || run) {
    if (const Status b = line.runBelt(run); !b) {
      if (run) {
        abortOn(Component::kBelt, b.error());
        return;
      }
      log::warn(kLog, "belt not stopped: " + b.error().message);
    }
  }
  if (s == State::kStopped || s == State::kAborted || s == State::kComplete || s == State::kResetting) line.stop();
  if (run) conv_idle_since_ = clock_.now();
  // Back from Held or Suspended: a pick planned before is stale (the belt stood meanwhile).
  using motion::StepId;
  const StepId at = sequence_.step();
  if (run && step_ == Step::kSequence && (at == StepId::kApproach || at == StepId::kWaitAbove || at == StepId::kDescend)) {
    sequence_.reset();
    step_ = Step::kConvChoose;
  }
}

void Supervisor::conveyorChecks() {
  auto& line = *devices_.line;
  belt_status_ = line.beltStatus();
  counters_.belt_speed_mm_s = belt_status_.speed_mm_s;
  counters_.bits_tracked = line.tracked();
  const auto stats = line.stats();
  counters_.last_perception_ms = stats.last_frame_ms;
  counters_.parts_seen = stats.last_seen;
  if (auto f = line.takeFault()) {
    using K = conveyor::LineFault::Kind;
    const bool in_safety_state = state_ == State::kAborting || state_ == State::kAborted || state_ == State::kStopped;
    if (!in_safety_state)
      abortFor(f->kind == K::kCameraLost    ? StopReason::kCameraLost
               : f->kind == K::kCameraFault ? StopReason::kCameraFault
                                            : StopReason::kPerceptionFailed,
               f->kind == K::kVisionFailed ? "perception" : "camera", f->text);
  }
  // A live camera that stops giving frames is a timeout, as the depth camera's capture.
  if (line.running() && state_ == State::kExecute &&
      toMs(clock_.now() - stats.last_frame_at) > line.config().camera.capture_timeout_ms +
                                                  1000.0 * clock_.scale())  // + the vision's own time, on the station clock
    abortFor(StopReason::kCameraTimeout, "camera", "no frame for " + std::to_string(static_cast<int>(toMs(clock_.now() - stats.last_frame_at))) + " ms");
  // A drive that runs while its encoder counts nothing: a stalled belt or a lost encoder. Every
  // pick would be planned on a belt thought to stand, so the station stops.
  const TimePoint now = clock_.now();
  if (state_ == State::kExecute && belt_status_.running && line.config().belt.speed_mm_s > 0) {
    // Forward, by a tenth of what the set speed would carry the belt in the timeout (an encoder
    // that dithers about one count, or runs backwards, is no progress).
    const double progress_mm = std::max(0.5, 0.1 * line.config().belt.speed_mm_s * line.config().belt.stall_timeout_ms / 1000);
    if (belt_status_.travel_mm - belt_travel_seen_ >= progress_mm) {
      belt_travel_seen_ = belt_status_.travel_mm;
      belt_moved_at_ = now;
    } else if (toMs(now - belt_moved_at_) > line.config().belt.stall_timeout_ms) {
      abortFor(StopReason::kBeltFault, "belt",
               "the belt runs but its encoder has counted no travel for " + std::to_string(static_cast<int>(toMs(now - belt_moved_at_))) +
                   " ms (stalled belt or lost encoder)");
    }
  } else {
    belt_travel_seen_ = belt_status_.travel_mm;
    belt_moved_at_ = now;
  }
  // Bits past the reach window: missed, each reported. A track never confirmed is a sighting, not a
  // bit (a real one is seen on many frames while it crosses the view).
  for (const auto& t : line.passed()) {
    if (!t.confirmed) {
      log::debug(kLog, "unconfirmed track " + std::to_string(t.id) + " passed the reach window");
      continue;
    }
    ++counters_.bits_missed;
    warning_ = Warning::kBitMissed;
    const auto& names = line.classNames();
    log::warn(kLog, "bit " + std::to_string(t.id) + " (" + names[static_cast<size_t>(t.classId())] +
                        ") left the reach window unpicked; missed " + std::to_string(counters_.bits_missed));
  }
}

bool Supervisor::runConveyorStep() {
  const TimePoint now = clock_.now();
  auto& line = *devices_.line;
  const auto& cfg = line.config();
  const auto& pick = cfg.pick;
  switch (step_) {
    case Step::kConvChoose: {
      const Pose from = robot_status_.base_T_tcp;
      const double v = config_.robot.max_speed_mm_s, a = config_.robot.max_accel_mm_s2;
      const auto reach = [&](const cv::Point2d& at, double angle_deg) {
        const Pose above = liftedBy(graspOnBelt(pick, at, angle_deg), config_.cycle.approach_mm);
        return motion::profileSeconds(motion::travelMm(from, above), v * pick.approach_speed, a * pick.approach_speed);
      };
      const double descend_s = motion::profileSeconds(config_.cycle.approach_mm, v * pick.descend_speed, a * pick.descend_speed);
      const double close_s = config_.gripper.close_time_ms / 1000.0;
      plan_ = line.plan(reach, descend_s, close_s);
      if (!plan_) {
        // A standing belt brings nothing new: bits on it none can take are the operator's.
        const bool empty = line.beltEmpty();
        const bool stuck = !empty && belt_status_.speed_mm_s == 0 && line.stats().last_seen > 0 &&
                           toS(now - conv_idle_since_) > cfg.empty_belt_s;
        if (log::enabled(log::Level::kDebug) && toS(now - conv_idle_since_) >= conv_waits_logged_ + 1) {
          conv_waits_logged_ = static_cast<int>(toS(now - conv_idle_since_));
          log::debug(kLog, "nothing to pick for " + std::to_string(conv_waits_logged_) + " s: " +
                               std::to_string(line.tracked()) + " bits tracked, " + std::to_string(line.stats().last_seen) +
                               " seen in the last frame, " + std::to_string(static_cast<int>(toMs(now - line.stats().last_frame_at))) +
                               " ms ago, empty " + std::to_string(line.beltEmpty()));
        }
        if (empty || stuck) {
          stop_reason_ = stuck ? StopReason::kNoGraspablePart : StopReason::kBeltEmpty;
          if (stuck) warning_ = Warning::kNothingFound;
          log::info(kLog, std::string("suspending: ") + text(stop_reason_) +
                              (stuck ? " (bits seen on the standing belt, none the robot can take: out of reach, cut off by the view's edge, or not oriented)" : ""));
          enter(State::kSuspending);
        }
        return false;
      }
      conv_idle_since_ = now;
      conv_waits_logged_ = 0;
      if (!cycle_active_) beginCycle(now);
      conv_grasp_ = graspOnBelt(pick, plan_->at_mm, plan_->angle_deg);
      {
        // An unsure class, or one with no slot of its own, goes to the reject slot.
        const bool unsure = plan_->class_share < pick.min_class_share || plan_->class_id < 0 ||
                            plan_->class_id >= static_cast<int>(cfg.sorting.slot_of_class.size());
        conv_slot_ = unsure ? cfg.sorting.reject_slot : cfg.sorting.slot_of_class[static_cast<size_t>(plan_->class_id)];
      }
      conv_place_ = placeFor(config_.cycle.place_poses[static_cast<size_t>(conv_slot_)], pick, *plan_, conv_grasp_);
      if (log::enabled(log::Level::kDebug)) {
        std::ostringstream m;
        m.precision(1);
        m << std::fixed << "chose bit " << plan_->track_id << " at (" << plan_->at_mm.x << ", " << plan_->at_mm.y
          << ") mm on the belt (" << plan_->offset_mm << " mm along it from its middle"
          << "), descend in " << toMs(plan_->descend_at - now) << " ms, close in "
          << toMs(plan_->close_at - now) << " ms";
        log::debug(kLog, m.str());
      }
      return beginConveyorSequence(now);
    }
    case Step::kSequence: return advanceSequence(now);
    default:
      step_ = Step::kConvChoose;
      return true;
  }
}

// The bit's pick as the sequence's table has it (motion::conveyorPickSteps): above where the bit
// will be, a wait for it, the descent to meet it, the close, and the carry to its slot.
bool Supervisor::beginConveyorSequence(TimePoint now) {
  motion::CycleGeometry g;
  g.grasp = conv_grasp_;
  g.place = g.last_place = conv_place_;
  g.approach_mm = config_.cycle.approach_mm;
  g.lift_mm = config_.cycle.lift_mm;
  g.blend_mm = config_.cycle.blend_mm;
  g.go_at = plan_->descend_at;
  g.late_after = std::chrono::milliseconds(static_cast<int64_t>(devices_.line->config().pick.lead_ms));
  sequence_.begin(motion::StepId::kApproach, g, now);
  step_ = Step::kSequence;
  return true;
}

void Supervisor::onConveyorEvent(motion::Event e) {
  using motion::Event;
  auto& line = *devices_.line;
  const auto& cfg = line.config();
  switch (e) {
    case Event::kNone:
    case Event::kClearOfBin:
    case Event::kPushed:  // a belt's parts are not pushed
      break;
    case Event::kGraspStarted: graspStarted(); break;
    case Event::kHeld:
      line.picked(plan_->track_id);
      counters_.last_grasp = conv_grasp_;
      counters_.last_score = plan_->class_share;
      counters_.last_class = plan_->class_id;
      counters_.last_angle_deg = plan_->angle_deg;
      counters_.last_heading_deg = plan_->heading_deg;
      break;
    case Event::kMissed:
      ++counters_.parts_failed;
      attempt_open_ = false;
      warning_ = Warning::kGraspFailed;
      line.failed(plan_->track_id);
      log::warn(kLog, "grasp failed on bit " + std::to_string(plan_->track_id) + " at " + poseText(conv_grasp_));
      break;
    case Event::kRetry:
      finishCycle(false);
      step_ = Step::kConvChoose;  // the bit is still tracked: it may be tried again while in reach
      break;
    case Event::kLate:
      // Came late: the bit has moved on from where the fingers would meet it. Choose again.
      log::warn(kLog, "late above bit " + std::to_string(plan_->track_id) + " by " +
                          std::to_string(static_cast<int>(toMs(clock_.now() - plan_->descend_at))) + " ms: choosing again");
      step_ = Step::kConvChoose;
      break;
    case Event::kPlaced: {
      // Placed once it is out of the gripper in its slot, as a bin station's part.
      const bool rejected = conv_slot_ == cfg.sorting.reject_slot;
      ++counters_.parts_placed;
      ++placed_this_run_;
      attempt_open_ = false;
      if (plan_->class_id >= 0 && plan_->class_id < Counters::kClassCounters)
        ++counters_.class_placed[static_cast<size_t>(plan_->class_id)];
      if (rejected) {
        ++counters_.bits_rejected;
        warning_ = Warning::kBitRejected;
      }
      std::ostringstream s;
      s.precision(1);
      const auto& names = line.classNames();
      const bool known = plan_->class_id >= 0 && plan_->class_id < static_cast<int>(names.size());
      s << std::fixed << "bit " << plan_->track_id << " (" << (known ? names[static_cast<size_t>(plan_->class_id)] : "unsure")
        << ", votes " << plan_->class_share * 100 << " %) to slot " << conv_slot_ << (rejected ? " (reject)" : "")
        << ", angle " << plan_->angle_deg << " deg, heading " << plan_->heading_deg << " deg";
      log::info(kLog, s.str());
      break;
    }
    case Event::kRetreated:
      finishCycle(true);
      step_ = Step::kConvChoose;
      break;
  }
}

}  // namespace picker
