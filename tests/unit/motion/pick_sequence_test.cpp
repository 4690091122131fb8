#include "motion/pick_sequence.hpp"

#include <gtest/gtest.h>

namespace picker::motion {
namespace {

using namespace std::chrono_literals;

// Drives a PickSequence as the supervisor does, with the robot's and the gripper's state scripted.
struct Drive {
  SequenceOptions options;
  PickSequence seq{standardPickSteps(options)};
  CycleGeometry g;
  RobotStatus robot;
  GripperState gripper = GripperState::kOpen;
  TimePoint now{};
  std::vector<Path> paths;
  std::vector<GripAction> grips;
  std::vector<Event> events;

  Drive() {
    g.grasp = poseFromXyzRpyDeg({500, 0, 60}, {180, 0, 0});
    g.place = g.last_place = poseFromXyzRpyDeg({300, -480, 250}, {180, 0, 0});
    g.approach_mm = 80;
    g.lift_mm = 200;
    g.blend_mm = 50;
    robot.connected = true;
  }
  // Advances until the sequence waits; what it asks is carried out as the supervisor would.
  std::optional<SequenceFailure> settle() {
    for (int i = 0; i < 20; ++i) {
      const Advance a = seq.advance(robot, gripper, now);
      if (a.failure) return a.failure;
      if (a.event != Event::kNone) events.push_back(a.event);
      if (a.move) {
        paths.push_back(*a.move);
        robot.moving = true;
        robot.waypoints_passed = 0;
      }
      if (a.grip != GripAction::kNone) {
        grips.push_back(a.grip);
        gripper = GripperState::kMoving;
      }
      if (!a.progressed) return std::nullopt;
    }
    ADD_FAILURE() << "the sequence never waits";
    return std::nullopt;
  }
  void pass(size_t points) {
    robot.waypoints_passed = points;
    now += 100ms;
  }
  void arrive() {
    robot.moving = false;
    robot.waypoints_passed = paths.back().points.size();
    now += 100ms;
  }
};

TEST(PickSequence, TheTableHasEveryStepAtItsIdAndATimeoutForEach) {
  for (const auto& steps : {standardPickSteps({}), conveyorPickSteps({})}) {
    ASSERT_EQ(steps.size(), static_cast<size_t>(StepId::kEnd));
    for (size_t i = 0; i < steps.size(); ++i) {
      EXPECT_EQ(static_cast<size_t>(steps[i].id), i) << steps[i].name;
      EXPECT_TRUE(steps[i].waits || steps[i].timeout.count() > 0) << steps[i].name;
      EXPECT_NE(steps[i].move != Waypoint::kNone || steps[i].grip != GripAction::kNone, steps[i].waits)
          << steps[i].name << ": a step moves, grips or waits, one of them";
    }
  }
  const auto steps = standardPickSteps({});
  auto swapped = steps;
  std::swap(swapped[1], swapped[2]);
  EXPECT_THROW(PickSequence{swapped}, std::invalid_argument);
}

TEST(PickSequence, APickIsTwoBlendedPathsAndEndsWithThePartPlaced) {
  Drive r;
  r.seq.begin(StepId::kApproach, r.g, r.now);
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 1u);
  ASSERT_EQ(r.paths[0].points.size(), 2u) << "above the grasp, then the grasp, in one path";
  EXPECT_TRUE(r.paths[0].points[0].pose.isApprox(pointOf(Waypoint::kAboveGrasp, r.g)));
  EXPECT_NEAR(r.paths[0].points[0].pose.translation().z(), 140.0, 1e-9) << "80 mm back along the approach";
  EXPECT_TRUE(r.paths[0].points[1].pose.isApprox(r.g.grasp));
  EXPECT_DOUBLE_EQ(r.paths[0].points[1].speed_fraction, 0.3);
  EXPECT_DOUBLE_EQ(r.paths[0].blend_mm, 50.0);
  r.pass(1);
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kDescend);
  EXPECT_EQ(r.paths.size(), 1u) << "the descent is already on its way";
  EXPECT_TRUE(r.grips.empty()) << "no close before the robot stands at the grasp";
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kClose);
  ASSERT_EQ(r.grips, std::vector<GripAction>{GripAction::kClose});
  EXPECT_EQ(r.events, std::vector<Event>{Event::kGraspStarted});
  r.gripper = GripperState::kHolding;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 2u);
  ASSERT_EQ(r.paths[1].points.size(), 3u) << "lift, above the place, the place: one path";
  EXPECT_TRUE(r.paths[1].points[0].pose.isApprox(pointOf(Waypoint::kLifted, r.g)));
  EXPECT_TRUE(r.paths[1].points[2].pose.isApprox(r.g.place));
  EXPECT_DOUBLE_EQ(r.paths[1].points[2].speed_fraction, 0.5);
  EXPECT_EQ(r.events.back(), Event::kHeld);
  r.pass(1);
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.events.back(), Event::kClearOfBin) << "the camera may look once the lift point is passed";
  r.pass(2);
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kPlace);
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.grips.back(), GripAction::kOpen);
  r.gripper = GripperState::kOpen;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.events.back(), Event::kPlaced);
  EXPECT_FALSE(r.seq.active());
  EXPECT_NEAR(r.seq.gripperMs(), 600.0, 1e-6);
  EXPECT_NEAR(r.seq.robotMs(), 200.0 + 300.0, 1e-6) << "from each path's issue to its end";
}

TEST(PickSequence, LeavingThePlaceIsBlendedIntoTheNextApproach) {
  Drive r;
  r.seq.begin(StepId::kLeavePlace, r.g, r.now);
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 1u);
  ASSERT_EQ(r.paths[0].points.size(), 3u);
  EXPECT_TRUE(r.paths[0].points[0].pose.isApprox(pointOf(Waypoint::kAboveLastPlace, r.g)));
  EXPECT_NEAR(r.paths[0].points[0].pose.translation().z(), 330.0, 1e-9);
  EXPECT_TRUE(r.paths[0].points[2].pose.isApprox(r.g.grasp));
}

TEST(PickSequence, ARetreatAloneStopsAboveThePlace) {
  Drive r;
  r.seq.begin(StepId::kRetreat, r.g, r.now);
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 1u);
  EXPECT_EQ(r.paths[0].points.size(), 1u);
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.events, std::vector<Event>{Event::kRetreated});
  EXPECT_FALSE(r.seq.active());
}

TEST(PickSequence, APushComesDownBesideThePartGoesThroughItAsAContactPathAndLiftsClear) {
  Drive r;
  r.options.push_speed = 0.1;
  r.seq = PickSequence{standardPickSteps(r.options)};
  r.g.push_start = poseFromXyzRpyDeg({450, 0, 120}, {180, 0, 0});
  r.g.push_end = poseFromXyzRpyDeg({570, 0, 120}, {180, 0, 0});
  r.seq.begin(StepId::kPushLeave, r.g, r.now);
  ASSERT_FALSE(r.settle());
  // Leaving the place, above the push and down beside the part: one path, stopping beside it.
  ASSERT_EQ(r.paths.size(), 1u);
  ASSERT_EQ(r.paths[0].points.size(), 3u);
  EXPECT_FALSE(r.paths[0].contact);
  EXPECT_TRUE(r.paths[0].points[0].pose.isApprox(pointOf(Waypoint::kAboveLastPlace, r.g)));
  EXPECT_NEAR(r.paths[0].points[1].pose.translation().z(), 200.0, 1e-9);  // approach_mm above
  EXPECT_TRUE(r.paths[0].points[2].pose.isApprox(r.g.push_start));
  r.arrive();
  ASSERT_FALSE(r.settle());
  // The push alone, slowly, meant to touch.
  ASSERT_EQ(r.paths.size(), 2u);
  ASSERT_EQ(r.paths[1].points.size(), 1u);
  EXPECT_TRUE(r.paths[1].contact);
  EXPECT_DOUBLE_EQ(r.paths[1].points[0].speed_fraction, 0.1);
  EXPECT_TRUE(r.paths[1].points[0].pose.isApprox(r.g.push_end));
  r.arrive();
  ASSERT_FALSE(r.settle());
  // Up as from a grasp, blended into the way out of the camera's view: the camera may look once
  // the tool is lifted.
  ASSERT_EQ(r.paths.size(), 3u);
  EXPECT_FALSE(r.paths[2].contact);
  ASSERT_EQ(r.paths[2].points.size(), 2u);
  EXPECT_TRUE(r.paths[2].points[0].pose.isApprox(pointOf(Waypoint::kPushLifted, r.g)));
  EXPECT_NEAR(r.paths[2].points[0].pose.translation().z(), 120.0 + r.g.lift_mm, 1e-9);
  EXPECT_TRUE(r.paths[2].points[1].pose.isApprox(pointOf(Waypoint::kAboveLastPlace, r.g)));
  EXPECT_TRUE(r.events.empty());
  r.pass(1);
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.events, std::vector<Event>{Event::kPushed});
  EXPECT_TRUE(r.seq.active());
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_FALSE(r.seq.active());
  EXPECT_EQ(r.events, std::vector<Event>{Event::kPushed});
  EXPECT_TRUE(r.grips.empty());  // the gripper is not used
}

TEST(PickSequence, AMissOpensBacksOffAlongTheApproachAndAsksForTheNextCandidate) {
  Drive r;
  r.seq.begin(StepId::kApproach, r.g, r.now);
  r.settle();
  r.arrive();
  r.settle();
  r.gripper = GripperState::kClosedEmpty;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kMissOpen);
  EXPECT_EQ(r.events, (std::vector<Event>{Event::kGraspStarted, Event::kMissed}));
  EXPECT_EQ(r.grips.back(), GripAction::kOpen);
  r.gripper = GripperState::kOpen;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 2u);
  ASSERT_EQ(r.paths[1].points.size(), 1u);
  EXPECT_TRUE(r.paths[1].points[0].pose.isApprox(pointOf(Waypoint::kAboveGrasp, r.g)));
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.events.back(), Event::kRetry);
  EXPECT_FALSE(r.seq.active());
}

// The gripper seen empty while the part is carried: the fault names where the robot is on the path,
// which may be ahead of the step the sequence has come to (a Hold lets the robot finish its path).
TEST(PickSequence, APartLostOnTheWayIsReportedWhereTheRobotIs) {
  for (const size_t passed : {0u, 2u, 3u}) {
    Drive r;
    r.seq.begin(StepId::kApproach, r.g, r.now);
    r.settle();
    r.arrive();
    r.settle();
    r.gripper = GripperState::kHolding;
    r.settle();
    ASSERT_EQ(r.seq.step(), StepId::kLift);
    r.gripper = GripperState::kOpen;
    if (passed == 3) r.arrive();
    else r.pass(passed);
    const auto f = r.settle();
    ASSERT_TRUE(f) << passed;
    EXPECT_EQ(f->reason, StopReason::kPartLost);
    EXPECT_EQ(f->text, passed == 0 ? "part lost while lifting" : "part lost while carrying it to the place pose") << passed;
  }
}

TEST(PickSequence, AStepPastItsTimeoutSaysWhatTimedOutAndAResumeStartsItAgain) {
  Drive r;
  r.options.move_timeout = 1000ms;
  r.seq = PickSequence(standardPickSteps(r.options));
  r.seq.begin(StepId::kApproach, r.g, r.now);
  r.settle();
  r.now += 900ms;
  EXPECT_FALSE(r.settle());
  r.seq.resume(r.now);  // after a Hold
  r.now += 900ms;
  EXPECT_FALSE(r.settle()) << "the timeout starts again at the resume";
  r.now += 200ms;
  const auto f = r.settle();
  ASSERT_TRUE(f);
  EXPECT_EQ(f->reason, StopReason::kRobotTimeout);
  EXPECT_EQ(f->text, "move timed out");

  Drive g;
  g.seq.begin(StepId::kApproach, g.g, g.now);
  g.settle();
  g.arrive();
  g.settle();
  g.now += 3001ms;  // the gripper never reports
  const auto c = g.settle();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->reason, StopReason::kGripperTimeout);
  EXPECT_EQ(c->text, "close timed out");
}

TEST(PickSequence, TimeAfterAStopOfTheRobotIsNotCountedAsMoving) {
  Drive r;
  r.seq.begin(StepId::kApproach, r.g, r.now);
  r.settle();
  r.now += 400ms;
  r.robot.moving = false;  // a Hold: the path ended early, and the station waits
  r.seq.robotStopped(r.now);
  r.now += 5000ms;
  r.robot.waypoints_passed = 2;
  r.settle();
  EXPECT_NEAR(r.seq.robotMs(), 400.0, 1e-6);
}

// A belt's part comes to the robot: the robot stands above where it will be until its time.
struct BeltDrive : Drive {
  BeltDrive() {
    options.approach_speed = 0.8;
    options.descend_speed = 0.4;
    seq = PickSequence(conveyorPickSteps(options));
    g.go_at = now + 1000ms;
    g.late_after = 200ms;
  }
};

TEST(PickSequence, OnABeltTheRobotWaitsAboveTheGraspThenMeetsThePartAndRetreatsAfterTheRelease) {
  BeltDrive r;
  r.seq.begin(StepId::kApproach, r.g, r.now);
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 1u);
  ASSERT_EQ(r.paths[0].points.size(), 1u) << "the approach stops above the grasp";
  EXPECT_TRUE(r.paths[0].points[0].pose.isApprox(pointOf(Waypoint::kAboveGrasp, r.g)));
  EXPECT_DOUBLE_EQ(r.paths[0].points[0].speed_fraction, 0.8);
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kWaitAbove);
  EXPECT_STREQ(r.seq.stepName(), "wait for the part");
  r.now = r.g.go_at - 1ms;
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.paths.size(), 1u) << "not before its time";
  r.now = r.g.go_at;
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kDescend);
  ASSERT_EQ(r.paths.size(), 2u);
  EXPECT_TRUE(r.paths[1].points.back().pose.isApprox(r.g.grasp));
  EXPECT_DOUBLE_EQ(r.paths[1].points.back().speed_fraction, 0.4);
  r.arrive();
  ASSERT_FALSE(r.settle());
  r.gripper = GripperState::kHolding;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  ASSERT_EQ(r.paths.size(), 3u);
  EXPECT_EQ(r.paths[2].points.size(), 3u) << "the carry to the slot is one blended path";
  r.arrive();
  ASSERT_FALSE(r.settle());
  r.gripper = GripperState::kOpen;
  r.now += 300ms;
  ASSERT_FALSE(r.settle());
  EXPECT_EQ(r.seq.step(), StepId::kRetreat) << "a belt's cycle retreats above the slot";
  ASSERT_EQ(r.paths.size(), 4u);
  EXPECT_TRUE(r.paths[3].points[0].pose.isApprox(pointOf(Waypoint::kAboveLastPlace, r.g)));
  r.arrive();
  ASSERT_FALSE(r.settle());
  EXPECT_FALSE(r.seq.active());
  EXPECT_EQ(r.events, (std::vector<Event>{Event::kGraspStarted, Event::kHeld, Event::kClearOfBin, Event::kPlaced,
                                          Event::kRetreated}));
}

TEST(PickSequence, OnABeltArrivingPastThePartsTimeEndsTheSequenceLate) {
  BeltDrive r;
  r.g.go_at = r.now + 50ms;
  r.g.late_after = 20ms;
  r.seq.begin(StepId::kApproach, r.g, r.now);
  ASSERT_FALSE(r.settle());
  r.arrive();  // 100 ms: past 50 + 20
  ASSERT_FALSE(r.settle());
  EXPECT_FALSE(r.seq.active());
  EXPECT_EQ(r.events, std::vector<Event>{Event::kLate});
  EXPECT_EQ(r.paths.size(), 1u) << "no descent";
  EXPECT_TRUE(r.grips.empty());
}

}  // namespace
}  // namespace picker::motion
