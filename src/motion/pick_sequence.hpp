#pragma once
// The picking cycle as data: each step (standardPickSteps for a bin, conveyorPickSteps for parts
// that come on a belt) names where the TCP goes and how fast, whether the robot passes that point without stopping, what the gripper does, whether the
// part must stay in the gripper, how long the step may take and where the sequence goes next.
// PickSequence runs the table and touches no device: the supervisor calls advance() with what it
// read from the robot and the gripper this tick, carries out the path or the gripper command it is
// asked for, and acts on the event it is told. Consecutive moves that pass their points go to the
// robot as one blended path; a step of it ends when the robot reports its point passed.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/clock.hpp"
#include "core/plc_codes.hpp"
#include "core/pose.hpp"
#include "motion/path.hpp"
#include "motion/robot.hpp"

namespace picker::motion {

// Where a step takes the TCP, from the cycle's grasp and place poses.
enum class Waypoint : uint8_t {
  kNone,
  kAboveLastPlace,  // approach_mm above the pose where the last part was released
  kAboveGrasp,      // approach_mm back along the grasp's approach (its z)
  kGrasp,
  kLifted,          // lift_mm straight up from the grasp
  kAbovePlace,      // approach_mm above the place pose
  kPlace,
  kAbovePushStart,  // approach_mm above where a push starts
  kPushStart,       // beside the part to push, the tool's tip at the height it meets it
  kPushEnd,         // through where the part was
  kPushLifted,      // lift_mm straight up from where the push ended
};

enum class GripAction : uint8_t { kNone, kClose, kOpen };

enum class StepId : uint8_t {
  kLeavePlace, kApproach, kDescend, kClose, kLift, kAbovePlace, kPlace, kRelease, kMissOpen, kMissRetreat, kRetreat,
  kWaitAbove,  // a conveyor's: above where the part will be, until it comes
  // A bin's, when no part can be grasped: the tool pushes one over (cycle.push).
  kPushLeave, kPushAbove, kPushDown, kPush, kPushBack, kPushClear,
  kEnd,
};

// What the supervisor is told as the sequence goes, once each time.
enum class Event : uint8_t {
  kNone,
  kGraspStarted,  // the close is commanded: a grasp attempt
  kHeld,          // the close ended with the part in the gripper
  kMissed,        // the close ended with nothing between the fingers
  kClearOfBin,    // the part is lifted clear of the bin: the camera may look again
  kPlaced,        // released at the place pose
  kRetry,         // back above a missed grasp: the next candidate may be tried
  kRetreated,     // above the last place pose with the gripper empty
  kLate,          // above the grasp after the part's time there (it has moved on): the sequence ends
  kPushed,        // the tool lifted from a push: the camera may look again
};

struct SequenceStep {
  StepId id = StepId::kEnd;
  const char* name = "";
  Waypoint move = Waypoint::kNone;
  double speed = 1.0;   // fraction of the robot's limits on the way to the point
  bool fly_by = false;  // the robot passes the point without stopping when the next step moves too
  GripAction grip = GripAction::kNone;
  bool needs_part = false;  // the gripper must hold the part while the step runs, or the part is lost
  bool waits = false;       // no motion: the step ends at CycleGeometry::go_at, or at once with kLate
  bool contact = false;     // the tool is meant to touch parts on the way (Path::contact)
  Event on_start = Event::kNone, on_end = Event::kNone;
  StepId next = StepId::kEnd;
  StepId if_empty = StepId::kEnd;  // after a close that holds nothing
  std::chrono::milliseconds timeout{0};
  StopReason on_timeout = StopReason::kRobotTimeout;
  const char* timeout_text = "move timed out";
  const char* lost_text = "";  // the fault's text when the part is lost during the step
};

struct SequenceOptions {
  std::chrono::milliseconds move_timeout{15000}, gripper_timeout{3000};
  double approach_speed = 1.0;  // to above the grasp
  double descend_speed = 0.3;   // the last of the approach, into the parts
  double place_speed = 0.5;
  double push_speed = 0.1;
};
// A bin's: the next part is taken on the way back from the place, blended through above the grasp.
std::vector<SequenceStep> standardPickSteps(const SequenceOptions& options);
// A belt's: the robot waits above where the part will be and descends to meet it; after the
// release it retreats above the slot, from where the next part is planned.
std::vector<SequenceStep> conveyorPickSteps(const SequenceOptions& options);

struct CycleGeometry {
  Pose grasp = Pose::Identity();
  Pose place = Pose::Identity();
  Pose last_place = Pose::Identity();  // where the last part was released (kLeavePlace, kRetreat)
  double approach_mm = 100.0;
  double lift_mm = 150.0;
  double blend_mm = 0.0;
  // A moving part (kWaitAbove): when the descent starts, and how late above the grasp is too late.
  TimePoint go_at{};
  std::chrono::milliseconds late_after{0};
  // A push (StepId::kPushLeave on): the tool comes down at push_start and goes straight to push_end.
  Pose push_start = Pose::Identity();
  Pose push_end = Pose::Identity();
};
Pose pointOf(Waypoint w, const CycleGeometry& g);

struct SequenceFailure {
  StopReason reason = StopReason::kNone;
  std::string component;
  std::string text;
};

// What one advance() asks of the caller and tells it. `progressed`: the sequence moved on, and may
// move on again within this tick.
struct Advance {
  std::optional<Path> move;
  GripAction grip = GripAction::kNone;
  Event event = Event::kNone;
  std::optional<SequenceFailure> failure;
  bool progressed = false;
};

class PickSequence {
 public:
  // The steps must be indexed by their id (steps[i].id == StepId(i)); the constructor checks it.
  explicit PickSequence(std::vector<SequenceStep> steps);

  void begin(StepId first, const CycleGeometry& geometry, TimePoint now);
  void reset();  // nothing under way (Stop, Abort, Reset)
  bool active() const { return current_ != StepId::kEnd; }
  StepId step() const { return current_; }
  const char* stepName() const;

  // One transition at most. The caller issues `move` or `grip` at once; the status it passes next
  // (this tick or the next) must already reflect it.
  Advance advance(const RobotStatus& robot, GripperState gripper, TimePoint now);
  // After Held: the step's timeout starts again.
  void resume(TimePoint now);
  // A Hold or Stop ended the robot's motion: its time until now counts as moving, none after.
  void robotStopped(TimePoint now);

  // Time the robot spent moving and the gripper stroking under this sequence, in total.
  double robotMs() const { return robot_ms_; }
  double gripperMs() const { return gripper_ms_; }

 private:
  const SequenceStep& at(StepId id) const { return steps_[static_cast<size_t>(id)]; }
  Advance startStep(TimePoint now);
  Advance runMove(const SequenceStep& s, const RobotStatus& robot, GripperState gripper, TimePoint now);
  Advance runGrip(const SequenceStep& s, GripperState gripper, TimePoint now);
  Advance runWait(const SequenceStep& s, TimePoint now);
  Advance finish(const SequenceStep& s, StepId next);
  Path chainFrom(StepId first);

  std::vector<SequenceStep> steps_;
  CycleGeometry geometry_;
  StepId current_ = StepId::kEnd;
  bool started_ = false;
  TimePoint deadline_{};
  // The path under way: the steps whose points it holds, in order, and where the current one is.
  std::vector<StepId> chain_;
  size_t chain_index_ = 0;
  bool timing_move_ = false, timing_grip_ = false;
  TimePoint move_started_{}, grip_started_{};
  double robot_ms_ = 0, gripper_ms_ = 0;
};

}  // namespace picker::motion
