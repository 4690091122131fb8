#include "motion/pick_sequence.hpp"

#include <algorithm>
#include <stdexcept>

namespace picker::motion {

namespace {

// The two cycles share their steps and differ in the approach, what follows the release, and the
// words for a part lost.
std::vector<SequenceStep> pickSteps(const SequenceOptions& o, bool belt) {
  using enum StepId;
  const auto move = [&](StepId id, const char* name, Waypoint w, double speed, bool fly_by, StepId next) {
    SequenceStep s;
    s.id = id;
    s.name = name;
    s.move = w;
    s.speed = speed;
    s.fly_by = fly_by;
    s.next = next;
    s.timeout = o.move_timeout;
    return s;
  };
  const auto grip = [&](StepId id, const char* name, GripAction a, StepId next, const char* timeout_text) {
    SequenceStep s;
    s.id = id;
    s.name = name;
    s.grip = a;
    s.next = next;
    s.timeout = o.gripper_timeout;
    s.on_timeout = StopReason::kGripperTimeout;
    s.timeout_text = timeout_text;
    return s;
  };
  const char* lost_carrying = belt ? "bit lost while carrying it to its slot" : "part lost while carrying it to the place pose";
  std::vector<SequenceStep> steps;
  steps.push_back(move(kLeavePlace, "leave the place", Waypoint::kAboveLastPlace, 1.0, true, kApproach));
  steps.push_back(move(kApproach, "approach", Waypoint::kAboveGrasp, o.approach_speed, !belt, belt ? kWaitAbove : kDescend));
  steps.push_back(move(kDescend, "descend", Waypoint::kGrasp, o.descend_speed, false, kClose));
  SequenceStep close = grip(kClose, "close", GripAction::kClose, kLift, "close timed out");
  close.on_start = Event::kGraspStarted;
  close.on_end = Event::kHeld;
  close.if_empty = kMissOpen;
  steps.push_back(close);
  SequenceStep lift = move(kLift, "lift", Waypoint::kLifted, 1.0, true, kAbovePlace);
  lift.needs_part = true;
  lift.on_end = Event::kClearOfBin;
  lift.lost_text = belt ? "bit lost while lifting" : "part lost while lifting";
  steps.push_back(lift);
  SequenceStep above = move(kAbovePlace, "above the place", Waypoint::kAbovePlace, 1.0, true, kPlace);
  above.needs_part = true;
  above.lost_text = lost_carrying;
  steps.push_back(above);
  SequenceStep place = move(kPlace, "place", Waypoint::kPlace, o.place_speed, false, kRelease);
  place.needs_part = true;
  place.lost_text = lost_carrying;
  steps.push_back(place);
  SequenceStep release = grip(kRelease, "release", GripAction::kOpen, belt ? kRetreat : kEnd, "release timed out");
  release.on_end = Event::kPlaced;
  steps.push_back(release);
  SequenceStep miss_open = grip(kMissOpen, "open after a miss", GripAction::kOpen, kMissRetreat, "open timed out");
  miss_open.on_start = Event::kMissed;
  steps.push_back(miss_open);
  SequenceStep miss_back = move(kMissRetreat, "back above the miss", Waypoint::kAboveGrasp, 1.0, false, kEnd);
  miss_back.on_end = Event::kRetry;
  steps.push_back(miss_back);
  SequenceStep retreat = move(kRetreat, "retreat", Waypoint::kAboveLastPlace, 1.0, false, kEnd);
  retreat.on_end = Event::kRetreated;
  steps.push_back(retreat);
  SequenceStep wait;  // a bin's approach never comes here
  wait.id = kWaitAbove;
  wait.name = "wait for the part";
  wait.waits = true;
  wait.next = kDescend;
  steps.push_back(wait);
  // A push: down beside the part, through it at push_speed alone (a path of its own, meant to
  // touch), up as from a grasp, and out of the camera's view above the place while it looks.
  steps.push_back(move(kPushLeave, "leave the place for a push", Waypoint::kAboveLastPlace, 1.0, true, kPushAbove));
  steps.push_back(move(kPushAbove, "above the push", Waypoint::kAbovePushStart, o.approach_speed, true, kPushDown));
  steps.push_back(move(kPushDown, "down beside the part", Waypoint::kPushStart, o.descend_speed, false, kPush));
  SequenceStep push = move(kPush, "push", Waypoint::kPushEnd, o.push_speed, false, kPushBack);
  push.contact = true;
  steps.push_back(push);
  SequenceStep back = move(kPushBack, "up from the push", Waypoint::kPushLifted, o.descend_speed, true, kPushClear);
  back.on_end = Event::kPushed;
  steps.push_back(back);
  steps.push_back(move(kPushClear, "clear of the bin", Waypoint::kAboveLastPlace, 1.0, false, kEnd));
  return steps;
}

}  // namespace

std::vector<SequenceStep> standardPickSteps(const SequenceOptions& o) { return pickSteps(o, false); }
std::vector<SequenceStep> conveyorPickSteps(const SequenceOptions& o) { return pickSteps(o, true); }

Pose pointOf(Waypoint w, const CycleGeometry& g) {
  switch (w) {
    case Waypoint::kAboveLastPlace: return liftedBy(g.last_place, g.approach_mm);
    case Waypoint::kAboveGrasp: {
      Pose p = g.grasp;
      p.translation() -= g.grasp.linear().col(2) * g.approach_mm;  // back along the approach (grasp z)
      return p;
    }
    case Waypoint::kGrasp: return g.grasp;
    case Waypoint::kLifted: return liftedBy(g.grasp, g.lift_mm);
    case Waypoint::kAbovePlace: return liftedBy(g.place, g.approach_mm);
    case Waypoint::kPlace: return g.place;
    case Waypoint::kAbovePushStart: return liftedBy(g.push_start, g.approach_mm);
    case Waypoint::kPushStart: return g.push_start;
    case Waypoint::kPushEnd: return g.push_end;
    case Waypoint::kPushLifted: return liftedBy(g.push_end, g.lift_mm);
    case Waypoint::kNone: break;
  }
  return g.grasp;
}

PickSequence::PickSequence(std::vector<SequenceStep> steps) : steps_(std::move(steps)) {
  for (size_t i = 0; i < steps_.size(); ++i)
    if (static_cast<size_t>(steps_[i].id) != i)
      throw std::invalid_argument(std::string("pick sequence: step ") + std::to_string(i) + " (" + steps_[i].name +
                                  ") is not at its id's place");
  if (steps_.size() != static_cast<size_t>(StepId::kEnd))
    throw std::invalid_argument("pick sequence: " + std::to_string(steps_.size()) + " steps, every StepId needs one");
}

void PickSequence::begin(StepId first, const CycleGeometry& geometry, TimePoint now) {
  geometry_ = geometry;
  current_ = first;
  started_ = false;
  chain_.clear();
  chain_index_ = 0;
  deadline_ = now;
}

void PickSequence::reset() {
  current_ = StepId::kEnd;
  started_ = false;
  chain_.clear();
  timing_move_ = timing_grip_ = false;
}

const char* PickSequence::stepName() const { return active() ? at(current_).name : "none"; }

void PickSequence::resume(TimePoint now) {
  if (active() && started_) deadline_ = now + at(current_).timeout;
}

void PickSequence::robotStopped(TimePoint now) {
  if (!timing_move_) return;
  robot_ms_ += toMs(now - move_started_);
  timing_move_ = false;
}

Path PickSequence::chainFrom(StepId first) {
  chain_.clear();
  chain_index_ = 0;
  Path path;
  path.blend_mm = geometry_.blend_mm;
  for (StepId id = first;;) {
    const SequenceStep& s = at(id);
    path.points.push_back({pointOf(s.move, geometry_), s.speed});
    path.contact |= s.contact;
    chain_.push_back(id);
    if (!s.fly_by || s.contact || s.next == StepId::kEnd || at(s.next).move == Waypoint::kNone) break;
    id = s.next;
  }
  return path;
}

Advance PickSequence::startStep(TimePoint now) {
  const SequenceStep& s = at(current_);
  started_ = true;
  deadline_ = now + s.timeout;
  Advance a;
  a.progressed = true;
  a.event = s.on_start;
  if (s.waits && now > geometry_.go_at + geometry_.late_after) {
    a = finish(s, StepId::kEnd);
    a.event = Event::kLate;
    return a;
  }
  if (s.move != Waypoint::kNone) {
    const auto in_chain = std::find(chain_.begin() + static_cast<std::ptrdiff_t>(std::min(chain_index_, chain_.size())),
                                    chain_.end(), current_);
    if (in_chain != chain_.end()) {
      chain_index_ = static_cast<size_t>(in_chain - chain_.begin());  // already on its way
    } else {
      a.move = chainFrom(current_);
      move_started_ = now;
      timing_move_ = true;
    }
  } else if (s.grip != GripAction::kNone) {
    a.grip = s.grip;
    grip_started_ = now;
    timing_grip_ = true;
  }
  return a;
}

Advance PickSequence::finish(const SequenceStep& s, StepId next) {
  Advance a;
  a.progressed = true;
  a.event = s.on_end;
  current_ = next;
  started_ = false;
  if (next == StepId::kEnd) chain_.clear();
  return a;
}

Advance PickSequence::runMove(const SequenceStep& s, const RobotStatus& robot, GripperState gripper, TimePoint now) {
  const size_t reached = robot.moving ? std::min(robot.waypoints_passed, chain_.size()) : chain_.size();
  // Where the robot is now, which may be steps ahead of the one the sequence has come to.
  const SequenceStep& where = at(chain_[std::min(reached, chain_.size() - 1)]);
  if ((s.needs_part || where.needs_part) && gripper != GripperState::kHolding) {
    Advance a;
    a.failure = SequenceFailure{StopReason::kPartLost, "gripper", where.needs_part ? where.lost_text : s.lost_text};
    return a;
  }
  if (reached > chain_index_) {
    if (!robot.moving && timing_move_) {
      robot_ms_ += toMs(now - move_started_);
      timing_move_ = false;
    }
    return finish(s, s.next);
  }
  if (now > deadline_) {
    Advance a;
    a.failure = SequenceFailure{s.on_timeout, "robot", s.timeout_text};
    return a;
  }
  return {};
}

Advance PickSequence::runGrip(const SequenceStep& s, GripperState gripper, TimePoint now) {
  const bool done = s.grip == GripAction::kClose
                        ? gripper != GripperState::kMoving && gripper != GripperState::kUnknown
                        : gripper == GripperState::kOpen;
  if (!done) {
    if (now <= deadline_) return {};
    Advance a;
    a.failure = SequenceFailure{s.on_timeout, "gripper", s.timeout_text};
    return a;
  }
  if (timing_grip_) {
    gripper_ms_ += toMs(now - grip_started_);
    timing_grip_ = false;
  }
  if (s.grip == GripAction::kClose && gripper != GripperState::kHolding) {
    Advance a = finish(s, s.if_empty);
    a.event = Event::kNone;  // the empty branch's first step says so
    return a;
  }
  return finish(s, s.next);
}

Advance PickSequence::runWait(const SequenceStep& s, TimePoint now) {
  if (now < geometry_.go_at) return {};
  return finish(s, s.next);
}

Advance PickSequence::advance(const RobotStatus& robot, GripperState gripper, TimePoint now) {
  if (!active()) return {};
  if (!started_) return startStep(now);
  const SequenceStep& s = at(current_);
  if (s.waits) return runWait(s, now);
  if (s.move != Waypoint::kNone) return runMove(s, robot, gripper, now);
  if (s.grip != GripAction::kNone) return runGrip(s, gripper, now);
  return finish(s, s.next);
}

}  // namespace picker::motion
