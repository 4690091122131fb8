// Supervisor behaviour against scripted devices: the acting states do their work and finish by
// themselves, faults lead to the documented states, the PLC image latches as the map says.
#include <gtest/gtest.h>

#include <thread>

#include "io/modbus/word_codec.hpp"
#include "unit/supervisor/supervisor_fixture.hpp"

namespace picker {
namespace {
using packml::Command;
using packml::State;
using plc::CommandResult;

TEST_F(SupervisorTest, BootsStoppedWithoutFault) {
  build();
  sup->tick();
  EXPECT_EQ(sup->state(), State::kStopped);
  EXPECT_EQ(sup->stopReason(), StopReason::kNone);
  EXPECT_TRUE(sup->faults().entries().empty());
  EXPECT_EQ(status().input[plc::ir::kStateCurrent], 2);
}

TEST_F(SupervisorTest, ResettingConnectsHomesAndOpensTheGripper) {
  build();
  toIdle();
  EXPECT_TRUE(camera->connected());
  ASSERT_FALSE(robot->targets.empty());
  EXPECT_TRUE(robot->targets.back().isApprox(config_.robot.home));
  EXPECT_EQ(gripper->opens, 1);
}

TEST_F(SupervisorTest, ResetFailsSafeWhenADeviceRefuses) {
  build();
  camera->refuse_connect = true;
  sup->command(Command::kReset);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kDeviceCheckFailed);
  ASSERT_FALSE(sup->faults().entries().empty());
  EXPECT_NE(sup->faults().entries().back().text.find("camera"), std::string::npos);
}

TEST_F(SupervisorTest, PicksUntilTheBinIsEmptyThenSuspends) {
  build();
  perception->script = {test::FakePerception::parts(3), test::FakePerception::parts(2), test::FakePerception::parts(1)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  EXPECT_EQ(sup->stopReason(), StopReason::kBinEmpty);
  EXPECT_EQ(sup->counters().parts_placed, 3u);
  EXPECT_EQ(sup->counters().parts_failed, 0u);
  EXPECT_EQ(sup->counters().cycles, 3u);
  EXPECT_GT(sup->counters().last_cycle_ms, 0);
  // Where the cycle went: two paths of 0.5 s and two strokes of 0.2 s, each seen ending within a
  // tick of 10 ms; the rest of the cycle is waiting.
  const Counters& c = sup->counters();
  EXPECT_GE(c.last_cycle_robot_ms, 2 * 500.0);
  EXPECT_LE(c.last_cycle_robot_ms, 2 * 510.0);
  EXPECT_GE(c.last_cycle_gripper_ms, 2 * 200.0);
  EXPECT_LE(c.last_cycle_gripper_ms, 2 * 210.0);
  EXPECT_LE(c.last_cycle_robot_ms + c.last_cycle_gripper_ms, c.last_cycle_ms);
  EXPECT_EQ(gripper->closes, 3);
  const auto s = status();
  EXPECT_EQ(plc::decodeU32(&s.input[plc::ir::kPartsPlaced], WordOrder::kAbcd), 3u);
  EXPECT_EQ(s.input[plc::ir::kCycleRobotMs], static_cast<uint16_t>(c.last_cycle_robot_ms));
  EXPECT_EQ(s.input[plc::ir::kStopReason], static_cast<uint16_t>(StopReason::kBinEmpty));
  EXPECT_TRUE(s.discrete & (1u << plc::di::kSuspended));
  // Back home, out of the camera's way.
  EXPECT_TRUE(robot->targets.back().isApprox(config_.robot.home));
  // Home at Reset; each cycle a pick path and a carry path; home. The first pick starts from home
  // (above the grasp, the grasp); the next ones leave the place pose in the same path, since the
  // next scan was ready at the release.
  ASSERT_EQ(robot->paths.size(), 1u + 3 * 2 + 1);
  EXPECT_EQ(robot->paths[1].points.size(), 2u);
  EXPECT_EQ(robot->paths[2].points.size(), 3u);
  EXPECT_EQ(robot->paths[3].points.size(), 3u);
  Pose above_place = config_.cycle.place_poses[0];
  above_place.translation().z() += config_.cycle.approach_mm;
  EXPECT_TRUE(robot->paths[3].points[0].pose.isApprox(above_place));
  EXPECT_DOUBLE_EQ(robot->paths[3].blend_mm, config_.cycle.blend_mm);
  EXPECT_TRUE(robot->paths[6].points.back().pose.isApprox(config_.cycle.place_poses[0]));
}

// The PLC server listens before the first tick: what a PLC reads at boot is already the
// documented Stopped image, never a zero State that the map does not define.
TEST_F(SupervisorTest, ImageShowsStoppedBeforeTheFirstTick) {
  build();
  const plc::StatusImage s = image.takeStatus();
  EXPECT_EQ(s.input[plc::ir::kStateCurrent], static_cast<uint16_t>(State::kStopped));
  EXPECT_EQ(s.input[plc::ir::kUnitModeCurrent], 1);
  EXPECT_EQ(s.input[plc::ir::kStopReason], 0);
  EXPECT_TRUE(s.discrete & (1u << plc::di::kStopped));
}

// Held is inside a cycle: its grasp is for the bin as it was, so an exchange is not taken there.
TEST_F(SupervisorTest, BinExchangedIsIgnoredInHeld) {
  build();
  perception->script = {test::FakePerception::parts(3)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  sup->command(Command::kHold);
  ASSERT_TRUE(reach(State::kHeld));
  image.setCoil(plc::coil::kBinExchanged, true);
  for (int i = 0; i < 5; ++i) sup->tick();
  EXPECT_EQ(sup->counters().bins_exchanged, 0u);
  EXPECT_EQ(bin->exchanges, 0);
}

// A Stop while the gripper closes: the close ends holding the part, which is reported, not
// counted failed.
TEST_F(SupervisorTest, AStopDuringTheCloseKeepsTheCountsWithThePartHeld) {
  build();
  perception->script = {test::FakePerception::parts(3)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return gripper->closes == 1; }));
  sup->command(Command::kStop);
  ASSERT_TRUE(reach(State::kStopped));
  ASSERT_TRUE(tickUntil([&] { return gripper->status().state == GripperState::kHolding; }));
  tickUntil([] { return false; }, 10);
  const Counters& k = sup->counters();
  EXPECT_TRUE(status().discrete & (1u << plc::di::kPartInGripper));
  EXPECT_EQ(k.parts_placed + k.parts_failed + 1, k.grasp_attempts);
}

// The PLC exchanges the bin and says so: counted, the exchange device hears it, the station picks
// on. While the robot moves the coil is ignored.
TEST_F(SupervisorTest, BinExchangedRefillsCountsAndUnsuspends) {
  build();
  perception->script = {test::FakePerception::parts(1)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return robot->status().moving && gripper->closes == 0; }));
  image.setCoil(plc::coil::kBinExchanged, true);
  sup->tick();
  EXPECT_EQ(sup->counters().bins_exchanged, 0u);
  EXPECT_EQ(bin->exchanges, 0);
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  ASSERT_EQ(sup->stopReason(), StopReason::kBinEmpty);
  perception->script = {test::FakePerception::parts(2), test::FakePerception::parts(1)};
  image.setCoil(plc::coil::kBinExchanged, true);
  ASSERT_TRUE(reach(State::kExecute, 100)) << packml::name(sup->state());
  EXPECT_EQ(sup->counters().bins_exchanged, 1u);
  EXPECT_EQ(bin->exchanges, 1);
  EXPECT_EQ(plc::decodeU32(&status().input[plc::ir::kBinsExchanged], WordOrder::kAbcd), 1u);
  ASSERT_TRUE(tickUntil([&] { return sup->counters().parts_placed == 3; }, 20000));
}

// The three ways a scan leaves nothing to pick, as the PLC reads them: the bin's depths show it
// empty; they show contents but recognition finds no part; parts are found but none graspable.
struct NothingToPick {
  const char* name;
  PerceptionResult last;
  StopReason reason;
  Warning warning;
  const char* saved_as;
  bool bin_empty_output;
};

class SupervisorNothingToPick : public SupervisorTest, public ::testing::WithParamInterface<NothingToPick> {};

TEST_P(SupervisorNothingToPick, SuspendsWithItsOwnReason) {
  StationConfig c = testConfig();
  c.dio.outputs["bin_empty"] = 4;
  build(c);
  perception->script = {test::FakePerception::parts(1)};
  perception->after = GetParam().last;
  toIdle();
  plcCommand(2);  // Start
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  sup->tick();  // the outputs of the tick after
  EXPECT_EQ(sup->counters().parts_placed, 1u);
  const auto s = status();
  EXPECT_EQ(s.input[plc::ir::kStopReason], static_cast<uint16_t>(GetParam().reason));
  EXPECT_EQ(s.input[plc::ir::kWarning], static_cast<uint16_t>(GetParam().warning));
  EXPECT_TRUE(s.discrete & (1u << plc::di::kSuspended));
  ASSERT_FALSE(archive->reasons.empty());
  EXPECT_EQ(archive->reasons.back(), GetParam().saved_as);
  EXPECT_EQ(dio->output(4), GetParam().bin_empty_output);
}

PerceptionResult withContents(BinContents contents, int parts_without_grasp = 0) {
  PerceptionResult r;
  r.contents = contents;
  r.objects.resize(static_cast<size_t>(parts_without_grasp));
  if (contents == BinContents::kOccupied) r.occupied_area_mm2 = 12000;
  return r;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, SupervisorNothingToPick,
    ::testing::Values(
        NothingToPick{"Empty", withContents(BinContents::kEmpty), StopReason::kBinEmpty, Warning::kNothingFound,
                      "no parts found", true},
        NothingToPick{"NoBinConfigured", withContents(BinContents::kUnknown), StopReason::kBinEmpty,
                      Warning::kNothingFound, "no parts found", true},
        NothingToPick{"ContentsNotRecognized", withContents(BinContents::kOccupied), StopReason::kContentsNotRecognized,
                      Warning::kContentsNotRecognized, "contents not recognized", false},
        NothingToPick{"NoneGraspable", withContents(BinContents::kOccupied, 2), StopReason::kNoGraspablePart,
                      Warning::kNothingFound, "no graspable part", false}),
    [](const ::testing::TestParamInfo<NothingToPick>& i) { return std::string(i.param.name); });

// A push of object 1 from x (base frame, mm), 110 mm on along x, the tool pointing down.
PushCandidate pushFrom(double x) {
  PushCandidate push;
  push.object = 1;
  push.base_T_start = poseFromXyzRpyDeg({x, 20, 130}, {180, 0, 0});
  push.base_T_end = poseFromXyzRpyDeg({x + 110, 20, 130}, {180, 0, 0});
  return push;
}

// Parts found, none graspable, and a push planned: with cycle.push on, the robot pushes (a contact
// path from beside the part through it, without the gripper) and the bin is scanned again, up to
// max_in_a_row times until a part is held; then, or with pushing off, the station suspends with
// NoGraspablePart as before.
TEST_F(SupervisorTest, WhenNothingCanBeGraspedAPartIsPushedOverAndTheBinScannedAgain) {
  // Each scan stuck offers a push from further along: a push that moved nothing is not made again.
  const auto stuckAt = [](double x) {
    PerceptionResult stuck = withContents(BinContents::kOccupied, 2);
    stuck.pushes = {pushFrom(x)};
    return stuck;
  };
  for (const int max_in_a_row : {0, 2}) {
    SCOPED_TRACE("cycle.push.max_in_a_row " + std::to_string(max_in_a_row));
    StationConfig c = testConfig();
    c.cycle.push.max_in_a_row = max_in_a_row;
    build(c);
    // A part; stuck (pushed); a part again (the pushes in a row count from 0 again); stuck for good.
    perception->script = {test::FakePerception::parts(1), stuckAt(450), test::FakePerception::parts(1),
                          stuckAt(450), stuckAt(500), stuckAt(550)};
    perception->after = stuckAt(600);
    toIdle();
    plcCommand(2);  // Start
    ASSERT_TRUE(reach(State::kSuspended, 30000)) << packml::name(sup->state());
    // Off, a scan that finds nothing to grasp is looked at again (cycle.empty_scans_before_suspend 2).
    const int pushes = max_in_a_row == 0 ? 0 : 1 + max_in_a_row;
    const int placed = 2;
    EXPECT_EQ(sup->counters().parts_placed, static_cast<uint32_t>(placed));
    EXPECT_EQ(sup->counters().pushes, static_cast<uint32_t>(pushes));
    sup->tick();  // the registers of the tick after
    EXPECT_EQ(plc::decodeU32(&status().input[plc::ir::kPushes], WordOrder::kAbcd), static_cast<uint32_t>(pushes));
    EXPECT_EQ(gripper->closes, placed);
    EXPECT_EQ(status().input[plc::ir::kStopReason], static_cast<uint16_t>(StopReason::kNoGraspablePart));
    // Each push: down beside the part (a path ending there), through it (a contact path alone), up
    // and clear.
    int contact = 0;
    for (size_t i = 0; i < robot->paths.size(); ++i) {
      const motion::Path& p = robot->paths[i];
      if (!p.contact) continue;
      ++contact;
      ASSERT_EQ(p.points.size(), 1u);
      ASSERT_GT(i, 0u);
      const Pose& start = robot->paths[i - 1].points.back().pose;
      EXPECT_TRUE(start.linear().isApprox(p.points[0].pose.linear()));
      EXPECT_TRUE((p.points[0].pose.translation() - start.translation()).isApprox(Eigen::Vector3d(110, 0, 0)));
      EXPECT_DOUBLE_EQ(p.points[0].speed_fraction, c.cycle.push.speed);
      ASSERT_LT(i + 1, robot->paths.size());
      EXPECT_NEAR(robot->paths[i + 1].points.front().pose.translation().z(), 130 + c.cycle.lift_mm, 1e-9);
    }
    EXPECT_EQ(contact, pushes);
  }
}

// A part whose grasp failed is still there, as it was: once every grasp a scan offers has failed,
// a part is pushed. A push that left the bin as it was is not made again, nor is a failed grasp
// tried again, until a part is held.
TEST_F(SupervisorTest, WhenEveryGraspFailedAPartIsPushedOnceAndTheFailedGraspsAreNotTriedAgain) {
  PerceptionResult pinned = test::FakePerception::parts(2);
  pinned.contents = BinContents::kOccupied;
  pinned.pushes = {pushFrom(450)};
  for (const bool moved : {false, true}) {
    SCOPED_TRACE(moved ? "the push moved a part" : "the push changed nothing");
    StationConfig c = testConfig();
    c.cycle.push.max_in_a_row = 3;
    build(c);
    // Both grasps fail, and the scan after offers the same two; after the push, unless it moved
    // a part, the same again.
    perception->script = {pinned, pinned};
    perception->after = pinned;
    if (moved) {
      PerceptionResult shifted = pinned;
      shifted.grasps[0].base_T_grasp.translation().x() -= 100;  // a part where none was
      perception->script.push_back(shifted);
      perception->after = withContents(BinContents::kOccupied, 2);  // then nothing to grasp or push
    }
    gripper->outcomes = {false, false, true};
    toIdle();
    plcCommand(2);  // Start
    ASSERT_TRUE(reach(State::kSuspended, 30000)) << packml::name(sup->state());
    EXPECT_EQ(sup->counters().pushes, 1u);
    // Both grasps failed once; then, after the push, only the part where none was is tried.
    EXPECT_EQ(gripper->closes, moved ? 3 : 2);
    EXPECT_EQ(sup->counters().parts_failed, 2u);
    EXPECT_EQ(sup->counters().parts_placed, moved ? 1u : 0u);
    EXPECT_EQ(sup->stopReason(), StopReason::kNoGraspablePart);
  }
}

// What held a part when its grasp failed (another lying on it) holds it for every grasp: its other
// grasps are passed over too.
TEST_F(SupervisorTest, APartAGraspFailedOnIsNotTriedByItsOtherGrasps) {
  PerceptionResult r = test::FakePerception::parts(2);  // parts at x 400 and 450, camera_T_part identity
  GraspCandidate other = r.grasps[0];                   // on the first part, 36 mm from its first grasp
  const Pose part_T_other = poseFromXyzRpyDeg({0, 30, 20}, {0, 0, 0});
  other.camera_T_grasp = part_T_other;
  other.base_T_grasp = r.grasps[0].base_T_grasp * part_T_other;
  r.grasps.insert(r.grasps.begin() + 1, other);
  build();
  perception->script = {r};
  perception->after = withContents(BinContents::kEmpty);
  gripper->outcomes = {false, false, true};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  // The first part's first grasp, then the second part's: the first part's other grasp is not tried.
  EXPECT_EQ(gripper->closes, 2);
  EXPECT_EQ(sup->counters().parts_failed, 2u);
  EXPECT_EQ(sup->counters().parts_placed, 0u);
}

// A push that moved the part it pushed has changed the bin: the part a grasp failed on (it may have
// lain under the one pushed) is tried again.
TEST_F(SupervisorTest, AfterAPushThatMovedItsPartTheFailedPartsAreTriedAgain) {
  PerceptionResult pinned = test::FakePerception::parts(2);
  pinned.contents = BinContents::kOccupied;
  pinned.objects[1].camera_T_part = poseFromXyzRpyDeg({0, 0, 500}, {0, 0, 0});  // the part on top
  pinned.pushes = {pushFrom(450)};
  PerceptionResult pushed_off = pinned;  // the part on top gone elsewhere, with no grasp; the other where it was
  pushed_off.objects[1].camera_T_part = poseFromXyzRpyDeg({150, 0, 500}, {0, 0, 0});
  pushed_off.grasps.resize(1);
  pushed_off.pushes.clear();
  StationConfig c = testConfig();
  c.cycle.push.max_in_a_row = 3;
  build(c);
  perception->script = {pinned, pinned, pushed_off};
  perception->after = withContents(BinContents::kOccupied, 2);
  gripper->outcomes = {false, false, true};
  toIdle();
  plcCommand(2);  // Start
  ASSERT_TRUE(reach(State::kSuspended, 30000)) << packml::name(sup->state());
  EXPECT_EQ(sup->counters().pushes, 1u);
  EXPECT_EQ(gripper->closes, 3);  // both failed, then the first again after the push
  EXPECT_EQ(sup->counters().parts_placed, 1u);
}

TEST_F(SupervisorTest, TargetCountCompletes) {
  StationConfig c = testConfig();
  c.cycle.target_count = 2;
  build(c);
  perception->script = {test::FakePerception::parts(5), test::FakePerception::parts(4), test::FakePerception::parts(3)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kComplete, 20000));
  EXPECT_EQ(sup->counters().parts_placed, 2u);
  EXPECT_EQ(sup->stopReason(), StopReason::kTargetReached);
  EXPECT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
}

TEST_F(SupervisorTest, FailedGraspRetriesTheNextCandidateAndCounts) {
  build();
  perception->script = {test::FakePerception::parts(3)};
  gripper->outcomes = {false, true};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kSuspended, 20000));
  EXPECT_EQ(sup->counters().parts_failed, 1u);
  EXPECT_EQ(sup->counters().parts_placed, 1u);
  EXPECT_EQ(sup->warning(), Warning::kNothingFound);
  // The failed grasp and the empty scans were saved for diagnosis.
  ASSERT_GE(archive->reasons.size(), 2u);
  EXPECT_EQ(archive->reasons[0], "grasp failed: no part between the fingers");
  EXPECT_EQ(archive->reasons.back(), "no parts found");
}

// A grasp that failed is not tried again at the same place until a part has been picked: every
// scan finding the same part where the gripper closed on nothing would otherwise try it for ever.
// With nothing else left, the station asks for help (NoGraspablePart), not a loop of misses.
TEST_F(SupervisorTest, AFailedGraspIsNotRepeatedAtTheSamePlace) {
  build();
  perception->after = test::FakePerception::parts(1);  // every scan: the same part, the same grasp
  gripper->outcomes = {false, false, false, false, false, false, false, false};
  toIdle();
  plcCommand(2);  // Start
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  EXPECT_EQ(sup->counters().parts_failed, 1u);
  EXPECT_EQ(gripper->closes, 1);
  const auto s = status();
  EXPECT_EQ(s.input[plc::ir::kStopReason], static_cast<uint16_t>(StopReason::kNoGraspablePart));
}

// A picked part changes the heap: the places that failed before are tried again.
TEST_F(SupervisorTest, APickForgetsTheFailedPlaces) {
  build();
  perception->script = {test::FakePerception::parts(2), test::FakePerception::parts(2)};
  gripper->outcomes = {false, true, true};  // first grasp misses, second holds; then the first again
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kSuspended, 20000)) << packml::name(sup->state());
  EXPECT_EQ(sup->counters().parts_failed, 1u);
  EXPECT_EQ(sup->counters().parts_placed, 2u);
  EXPECT_EQ(gripper->closes, 3);
}

TEST_F(SupervisorTest, RetriesStopAtTheLimit) {
  build();
  perception->script = {test::FakePerception::parts(6)};
  gripper->outcomes = {false, false, false, false, false, false};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return sup->counters().cycles >= 1; }, 20000));
  EXPECT_EQ(sup->counters().parts_failed, 3u);  // first try + max_retries (2)
  EXPECT_EQ(sup->counters().parts_placed, 0u);
}

TEST_F(SupervisorTest, AbortStopsMotionAtOnceAndKeepsTheGripper) {
  build();
  perception->script = {test::FakePerception::parts(2)};
  robot->move_s = 5.0;
  toIdle();
  sup->command(Command::kStart);
  // Wait until the part is held and the robot is carrying it.
  ASSERT_TRUE(tickUntil([&] { return gripper->closes == 1 && gripper->status().state == GripperState::kHolding &&
                                     robot->status().moving; }, 20000));
  const int opens = gripper->opens, closes = gripper->closes;
  EXPECT_EQ(sup->command(Command::kAbort), CommandResult::kAccepted);
  EXPECT_EQ(sup->state(), State::kAborting);  // in the same call: no tick needed
  EXPECT_EQ(robot->stops, 1);
  ASSERT_TRUE(reach(State::kAborted, 5));
  for (int i = 0; i < 50; ++i) sup->tick();
  EXPECT_EQ(gripper->opens, opens);
  EXPECT_EQ(gripper->closes, closes);
  EXPECT_EQ(gripper->status().state, GripperState::kHolding);
  EXPECT_EQ(sup->stopReason(), StopReason::kAbortCommand);
}

// What the web view shows as the cycle's step: the sequence's step while in a cycle, held with it,
// and none outside one.
TEST_F(SupervisorTest, TheCycleStepSaysWhereTheCycleIs) {
  build();
  perception->script = {test::FakePerception::parts(1)};
  toIdle();
  EXPECT_STREQ(sup->cycleStep(), "none");
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return robot->status().moving && robot->paths.size() == 2; }));
  EXPECT_STREQ(sup->cycleStep(), "approach");
  ASSERT_TRUE(tickUntil([&] { return gripper->closes == 1; }));
  EXPECT_STREQ(sup->cycleStep(), "close");
  sup->command(Command::kHold);
  ASSERT_TRUE(reach(State::kHeld));
  EXPECT_STREQ(sup->cycleStep(), "close");
  sup->command(Command::kUnhold);
  ASSERT_TRUE(reach(State::kSuspended, 20000));
  EXPECT_STREQ(sup->cycleStep(), "none");
}

TEST_F(SupervisorTest, StopFinishesTheCurrentMotion) {
  build();
  perception->script = {test::FakePerception::parts(2)};
  robot->move_s = 1.0;
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return robot->status().moving && robot->targets.size() >= 2; }));
  sup->command(Command::kStop);
  EXPECT_EQ(sup->state(), State::kStopping);
  EXPECT_EQ(robot->stops, 0);
  sup->tick();
  EXPECT_EQ(sup->state(), State::kStopping);  // still moving
  ASSERT_TRUE(reach(State::kStopped, 200));
  EXPECT_FALSE(robot->status().moving);
}

TEST_F(SupervisorTest, HoldWaitsForTheWaypointAndUnholdResumes) {
  build();
  perception->script = {test::FakePerception::parts(1)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return robot->status().moving && robot->targets.size() >= 2; }));
  sup->command(Command::kHold);
  ASSERT_TRUE(reach(State::kHeld));
  EXPECT_FALSE(robot->status().moving);
  const size_t moves = robot->targets.size();
  for (int i = 0; i < 100; ++i) sup->tick(), clock_.advance(std::chrono::milliseconds(10));
  EXPECT_EQ(robot->targets.size(), moves);  // nothing moves while held
  sup->command(Command::kUnhold);
  ASSERT_TRUE(reach(State::kSuspended, 20000));
  EXPECT_EQ(sup->counters().parts_placed, 1u);
  // The second spent in Held is not counted as the robot moving: six moves of 0.5 s.
  EXPECT_LE(sup->counters().last_cycle_robot_ms, 6 * 510.0);
  EXPECT_GE(sup->counters().last_cycle_ms, sup->counters().last_cycle_robot_ms + 1000);
}

// The PLC opens the gripper in Held while a part is carried: on Unhold the station does not go on to
// "place" an empty gripper and count it placed; the part is lost, counted failed, and said so.
TEST_F(SupervisorTest, APartReleasedInHeldIsLostNotPlaced) {
  build();
  perception->script = {test::FakePerception::parts(3)};
  toIdle();
  sup->command(Command::kStart);
  // Targets: home at Reset, approach, descend, lift, then above the place pose: past the lift.
  ASSERT_TRUE(tickUntil([&] {
    return gripper->status().state == GripperState::kHolding && robot->status().moving && robot->targets.size() >= 5;
  }));
  sup->command(Command::kHold);
  ASSERT_TRUE(reach(State::kHeld));
  ASSERT_EQ(sup->gripperCommand(1), CommandResult::kAccepted);
  ASSERT_TRUE(tickUntil([&] { return gripper->status().state == GripperState::kOpen; }));
  sup->command(Command::kUnhold);
  ASSERT_TRUE(reach(State::kAborted, 20000)) << packml::name(sup->state());
  EXPECT_EQ(sup->stopReason(), StopReason::kPartLost);
  EXPECT_NE(sup->faults().entries().back().text.find("carrying it to the place pose"), std::string::npos)
      << sup->faults().entries().back().text;
  const Counters& k = sup->counters();
  EXPECT_EQ(k.parts_placed, 0u);
  EXPECT_EQ(k.parts_failed, 1u);
  EXPECT_EQ(k.grasp_attempts, 1u);
}

TEST_F(SupervisorTest, CameraLostAborts) {
  build();
  perception->script = {test::FakePerception::parts(3)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  camera->disconnect();
  ASSERT_TRUE(reach(State::kAborted, 10));
  EXPECT_EQ(sup->stopReason(), StopReason::kCameraLost);
  EXPECT_EQ(sup->faults().entries().back().component, "camera");
}

// The camera says what kind of failure it saw; the StopReason follows from that alone, not from
// asking the camera afterwards whether it is still connected (it is, here, in every case).
TEST_F(SupervisorTest, TheKindOfACaptureErrorNamesTheStopReason) {
  const std::pair<ErrorCode, StopReason> cases[] = {
      {ErrorCode::kTimeout, StopReason::kCameraTimeout},
      {ErrorCode::kDisconnected, StopReason::kCameraLost},
      {ErrorCode::kFailed, StopReason::kCameraFault},
      {ErrorCode::kBadData, StopReason::kCameraFault},
  };
  for (const auto& [code, reason] : cases) {
    build();
    toIdle();
    camera->fail_with = Error{"scripted capture error", code};
    sup->command(Command::kStart);
    ASSERT_TRUE(reach(State::kAborted, 50)) << name(code);
    EXPECT_EQ(sup->stopReason(), reason) << name(code);
    EXPECT_TRUE(camera->connected());
    EXPECT_EQ(sup->faults().entries().back().component, "camera");
    EXPECT_EQ(sup->faults().entries().back().text, "scripted capture error");
  }
}

TEST_F(SupervisorTest, RobotFaultAborts) {
  build();
  toIdle();
  robot->fault = "protective stop";
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted, 10));
  EXPECT_EQ(sup->stopReason(), StopReason::kRobotFault);
  EXPECT_EQ(sup->faults().entries().back().text, "protective stop");
}

TEST_F(SupervisorTest, RobotLostAbortsWithItsOwnReason) {
  build();
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  robot->disconnect();
  ASSERT_TRUE(reach(State::kAborted, 10));
  EXPECT_EQ(sup->stopReason(), StopReason::kRobotLost);
  EXPECT_EQ(sup->faults().entries().back().component, "robot");
}

TEST_F(SupervisorTest, RobotTimeoutAbortsNamingTheDevice) {
  StationConfig c = testConfig();
  c.robot.move_timeout_ms = 500;
  build(c);
  perception->script = {test::FakePerception::parts(1)};
  toIdle();
  robot->never_finish = true;
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kRobotTimeout);
  EXPECT_EQ(sup->faults().entries().back().component, "robot");
}

TEST_F(SupervisorTest, PerceptionErrorAborts) {
  build();
  perception->fail = true;
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kPerceptionFailed);
}

// An exception in a worker or in a device call stops the station with a reason; the supervisor
// goes on ticking and a Reset recovers once the cause is gone.
TEST_F(SupervisorTest, AnExceptionInPerceptionAbortsWithItsText) {
  build();
  perception->throw_exception = true;
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kPerceptionFailed);
  EXPECT_NE(sup->faults().entries().back().text.find("scripted perception exception"), std::string::npos);
  perception->throw_exception = false;
  sup->command(Command::kClear);
  ASSERT_TRUE(reach(State::kStopped));
  toIdle();
}

TEST_F(SupervisorTest, AnExceptionInCaptureIsACameraFault) {
  build();
  toIdle();
  camera->throw_on_capture = true;
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kCameraFault);
  EXPECT_EQ(sup->faults().entries().back().component, "camera");
  EXPECT_NE(sup->faults().entries().back().text.find("scripted camera exception"), std::string::npos);
}

TEST_F(SupervisorTest, AnExceptionInTheDeviceCheckFailsTheReset) {
  build();
  robot->throw_on_connect = true;
  ASSERT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
  ASSERT_TRUE(reach(State::kAborted));
  EXPECT_EQ(sup->stopReason(), StopReason::kDeviceCheckFailed);
  EXPECT_NE(sup->faults().entries().back().text.find("scripted robot connect exception"), std::string::npos);
}

// A device's exception is that device's fault, with its component; only the station's own code
// failing is an internal error.
TEST_F(SupervisorTest, AnExceptionInADevicesStatusIsThatDevicesFaultLoggedOnce) {
  build();
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  robot->throw_on_status = true;
  ASSERT_TRUE(reach(State::kAborted, 50));
  EXPECT_EQ(sup->stopReason(), StopReason::kRobotFault);
  const size_t logged = sup->faults().entries().size();
  EXPECT_EQ(sup->faults().entries().back().component, "robot");
  EXPECT_NE(sup->faults().entries().back().text.find("exception in status: scripted robot status exception"),
            std::string::npos)
      << sup->faults().entries().back().text;
  for (int i = 0; i < 20; ++i) sup->tick();  // the same exception every tick: logged once
  EXPECT_EQ(sup->faults().entries().size(), logged);
  EXPECT_EQ(sup->state(), State::kAborted);
  EXPECT_EQ(status().input[plc::ir::kStopReason], static_cast<uint16_t>(StopReason::kRobotFault));
  robot->throw_on_status = false;
  sup->command(Command::kClear);
  ASSERT_TRUE(reach(State::kStopped));
  toIdle();
}

TEST_F(SupervisorTest, AnExceptionInTheTickIsAnInternalErrorAndTheTickGoesOn) {
  build();
  perception->after = test::FakePerception::parts(3);
  toIdle();
  jobs.throw_on_post = true;  // the scan cannot be started
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted, 50));
  EXPECT_EQ(sup->stopReason(), StopReason::kInternalError);
  EXPECT_EQ(sup->faults().entries().back().component, "supervisor");
  EXPECT_NE(sup->faults().entries().back().text.find("scripted executor exception"), std::string::npos);
  const size_t logged = sup->faults().entries().size();
  for (int i = 0; i < 20; ++i) sup->tick();
  EXPECT_EQ(sup->faults().entries().size(), logged);
  EXPECT_EQ(status().input[plc::ir::kStopReason], static_cast<uint16_t>(StopReason::kInternalError));
  jobs.throw_on_post = false;
  sup->command(Command::kClear);
  ASSERT_TRUE(reach(State::kStopped));
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return sup->counters().parts_placed >= 1; })) << packml::name(sup->state());
}

TEST_F(SupervisorTest, EstopOpeningAbortsAndClearWaitsForIt) {
  build();
  toIdle();
  dio->set(3, false);
  ASSERT_TRUE(reach(State::kAborted, 10));
  EXPECT_EQ(sup->stopReason(), StopReason::kEstop);
  sup->command(Command::kClear);
  for (int i = 0; i < 20; ++i) sup->tick();
  EXPECT_EQ(sup->state(), State::kClearing);
  EXPECT_EQ(sup->warning(), Warning::kEstopActive);
  dio->set(3, true);
  ASSERT_TRUE(reach(State::kStopped, 10));
  EXPECT_EQ(sup->stopReason(), StopReason::kNone);
}

TEST_F(SupervisorTest, DioStartInputStartsAndOutputsFollowTheState) {
  build();
  perception->script = {};
  toIdle();
  sup->tick();
  EXPECT_TRUE(dio->output(0));  // ready
  dio->set(0, true);             // Start pressed
  ASSERT_TRUE(reach(State::kExecute, 10));
  sup->tick();
  EXPECT_TRUE(dio->output(1));  // running
  EXPECT_FALSE(dio->output(0));
}

TEST_F(SupervisorTest, FaultLogIsBounded) {
  build();
  for (int i = 0; i < 10; ++i) {
    sup->command(Command::kAbort);
    reach(State::kAborted);
    sup->command(Command::kClear);
    reach(State::kStopped);
  }
  EXPECT_EQ(sup->faults().entries().size(), 4u);
}

TEST_F(SupervisorTest, PlcCommandLatchesOnCmdSeqChangeOnly) {
  build();
  sup->tick();
  plcCommand(1);  // Reset
  sup->tick();
  EXPECT_EQ(sup->state(), State::kResetting);
  auto s = status();
  EXPECT_EQ(s.input[plc::ir::kCmdAck], seq_);
  EXPECT_EQ(s.input[plc::ir::kCmdResult], 0);
  ASSERT_TRUE(reach(State::kIdle));
  // CntrlCmd changes without CmdSeq: nothing happens.
  image.setHolding(plc::hr::kCntrlCmd, 2);
  for (int i = 0; i < 5; ++i) sup->tick();
  EXPECT_EQ(sup->state(), State::kIdle);
}

TEST_F(SupervisorTest, PlcCommandRejectedInStateAndInvalidValueAreReported) {
  build();
  sup->tick();
  plcCommand(2);  // Start in Stopped
  sup->tick();
  auto s = status();
  EXPECT_EQ(s.input[plc::ir::kCmdResult], static_cast<uint16_t>(CommandResult::kRejectedInState));
  EXPECT_EQ(sup->state(), State::kStopped);
  plcCommand(0, 7);  // unit mode 7 does not exist
  sup->tick();
  s = status();
  EXPECT_EQ(s.input[plc::ir::kCmdResult], static_cast<uint16_t>(CommandResult::kInvalidValue));
  EXPECT_EQ(s.input[plc::ir::kCmdAck], seq_);
  plcCommand(0, 2);  // Maintenance while still: accepted
  sup->tick();
  EXPECT_EQ(sup->unitMode(), packml::UnitMode::kMaintenance);
}

TEST_F(SupervisorTest, CoilTriggersAreClearedWhenHandled) {
  build();
  sup->tick();
  image.setCoil(plc::coil::kReset, true);
  sup->tick();
  EXPECT_EQ(sup->state(), State::kResetting);
  EXPECT_EQ(image.control().coils & (1u << plc::coil::kReset), 0u);
  EXPECT_TRUE(image.takeStatus().coils_handled & (1u << plc::coil::kReset));
}

// A scan still running when the station stops is waited for before the device check, and its
// result, from a bin that may have changed, is never used after the restart.
TEST_F(SupervisorTest, AScanFromBeforeAStopIsNeverUsedAfterTheRestart) {
  build();
  perception->script = {test::FakePerception::parts(3), test::FakePerception::parts(2)};
  toIdle();
  jobs.held = true;
  sup->command(Command::kStart);
  ASSERT_TRUE(tickUntil([&] { return jobs.pending() == 1; })) << "the first scan is posted";
  sup->command(Command::kStop);
  ASSERT_TRUE(reach(State::kStopped));
  ASSERT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
  tickUntil([] { return false; }, 50);
  EXPECT_EQ(sup->state(), State::kResetting) << "the device check waits for the scan";
  EXPECT_EQ(jobs.pending(), 1u);
  EXPECT_EQ(perception->scans, 0);
  jobs.held = false;
  ASSERT_TRUE(reach(State::kIdle));
  EXPECT_EQ(perception->scans, 1);
  sup->command(Command::kStart);
  bool stale_used = false;
  ASSERT_TRUE(tickUntil([&] {
    stale_used = stale_used || sup->counters().parts_seen == 3;
    return sup->counters().parts_seen == 2;
  }));
  EXPECT_FALSE(stale_used);
  EXPECT_EQ(perception->scans, 2);
}

TEST_F(SupervisorTest, HeartbeatLossHoldsAndNamesTheReason) {
  StationConfig c = testConfig();
  c.robot.move_timeout_ms = 600000;
  manual_wall_ = true;
  build(c);
  perception->script = {test::FakePerception::parts(5)};
  toIdle();
  robot->move_s = 30.0;
  sup->command(Command::kStart);
  image.setHolding(plc::hr::kPlcHeartbeat, 1);  // arms the watchdog
  ASSERT_TRUE(reach(State::kExecute));
  // Then silence on the wall clock, however far the station's clock runs: not at 80 ms, past it.
  const auto held = [&] { return sup->state() == State::kHolding || sup->state() == State::kHeld; };
  ASSERT_FALSE(tickUntil(held, 200)) << "the station's clock is not the watchdog's";
  wall_.advance(std::chrono::milliseconds(80));
  ASSERT_FALSE(tickUntil(held, 5));
  wall_.advance(std::chrono::milliseconds(1));
  ASSERT_TRUE(tickUntil(held, 1)) << packml::name(sup->state());
  ASSERT_TRUE(reach(State::kHeld, 20000));
  EXPECT_EQ(sup->stopReason(), StopReason::kPlcHeartbeatLost);
  EXPECT_EQ(sup->warning(), Warning::kPlcHeartbeatLost);
}

TEST_F(SupervisorTest, HeartbeatDisabledByZeroTimeout) {
  StationConfig c = testConfig();
  c.plc.heartbeat_timeout_ms = 0;
  manual_wall_ = true;
  build(c);
  perception->script = {test::FakePerception::parts(5)};
  robot->move_s = 2.0;
  toIdle();
  sup->command(Command::kStart);
  image.setHolding(plc::hr::kPlcHeartbeat, 1);
  ASSERT_TRUE(reach(State::kExecute));
  for (int i = 0; i < 40; ++i) {
    wall_.advance(std::chrono::milliseconds(5));
    sup->tick();
  }
  EXPECT_EQ(sup->state(), State::kExecute);
}

TEST_F(SupervisorTest, GripperCommandsOnlyWhileTheRobotIsStill) {
  build();
  perception->script = {test::FakePerception::parts(5)};
  robot->move_s = 2.0;
  toIdle();
  const int opens = gripper->opens;
  EXPECT_EQ(sup->gripperCommand(2), CommandResult::kAccepted);
  EXPECT_EQ(sup->gripperCommand(1), CommandResult::kAccepted);
  EXPECT_EQ(gripper->opens, opens + 1);
  EXPECT_EQ(sup->gripperCommand(3), CommandResult::kInvalidValue);
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  EXPECT_EQ(sup->gripperCommand(1), CommandResult::kRejectedInState);
  EXPECT_EQ(sup->warning(), Warning::kGripperCommandRefused);
}

TEST_F(SupervisorTest, ShutdownStopsThenCompletes) {
  build();
  perception->script = {test::FakePerception::parts(5)};
  toIdle();
  sup->command(Command::kStart);
  ASSERT_TRUE(reach(State::kExecute));
  sup->requestShutdown();
  EXPECT_EQ(sup->state(), State::kStopping);
  EXPECT_EQ(sup->command(Command::kReset), CommandResult::kRejectedInState);
  ASSERT_TRUE(tickUntil([&] { return sup->shutdownComplete(); }));
  EXPECT_EQ(sup->state(), State::kStopped);
  EXPECT_EQ(sup->stopReason(), StopReason::kShutdown);
}

TEST_F(SupervisorTest, TimeInStateIsCounted) {
  build();
  toIdle();
  for (int i = 0; i < 100; ++i) sup->tick(), clock_.advance(std::chrono::milliseconds(10));
  sup->command(Command::kStop);
  reach(State::kStopped);
  EXPECT_NEAR(sup->counters().state_time_s[static_cast<int>(State::kIdle)], 1.0, 0.05);
  EXPECT_GT(sup->counters().state_time_s[static_cast<int>(State::kResetting)], 0.0);
}

}  // namespace
}  // namespace picker
