// The simulated conveyor cell: the belt moves its bits by the encoder's travel, the camera sees
// them there, and a grasp holds a bit only with the jaws around it, square to it, at its height,
// where it is when the fingers meet.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/conveyor_cell.hpp"
#include "sim/conveyor_devices.hpp"

namespace picker::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

ConveyorCellOptions options() {
  ConveyorCellOptions o;
  o.seed = 3;
  o.bits = 4;
  o.pitch_mm = 100;
  o.base_T_belt = Pose::Identity();
  o.base_T_belt.translation() = Eigen::Vector3d(450, 0, 100);
  return o;
}

// The TCP pointing down, its closing axis at `yaw_deg` about the base z, at a belt point.
Pose tcpAt(const ConveyorCellOptions& o, const Eigen::Vector3d& belt_point, double yaw_deg) {
  Pose t = Pose::Identity();
  t.linear() = Eigen::AngleAxisd(yaw_deg * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
               Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  t.translation() = o.base_T_belt * belt_point;
  return t;
}

struct Fixture : ::testing::Test {
  ManualClock clock;
  ConveyorCellOptions o = options();
  ConveyorCell cell{o, clock};
  // Bit 0's centre on the belt (belt frame) at `at`, and its square yaw.
  Eigen::Vector3d centre(TimePoint at) { return o.base_T_belt.inverse() * cell.bitInBase(0, at); }
  double squareYaw() const { return cell.bits()[0].heading_deg + 90; }
};

TEST_F(Fixture, TheBeltCarriesItsBitsByTheTravel) {
  const TimePoint t0 = clock.now();
  const Eigen::Vector3d c0 = centre(t0);
  cell.run(100);
  clock.advance(std::chrono::seconds(2));
  EXPECT_NEAR(cell.travel(clock.now()), 200, 1e-6);
  const Eigen::Vector3d c1 = centre(clock.now());
  EXPECT_NEAR(c1.x() - c0.x(), 200, 1e-6);
  EXPECT_NEAR(c1.y(), c0.y(), 1e-9);
  cell.run(0);
  clock.advance(std::chrono::seconds(1));
  EXPECT_NEAR(cell.travel(clock.now()), 200, 1e-6);  // stopped: the encoder stands
}

TEST_F(Fixture, BitsStartUpstreamAndComeIntoView) {
  // None in view at first; all have passed the image's centre after count x pitch + the view.
  EXPECT_TRUE(cell.render(clock.now(), 1).bits.empty());
  cell.run(100);
  int seen = 0;
  for (int k = 0; k < 60; ++k) {
    clock.advance(std::chrono::milliseconds(100));
    seen = std::max(seen, static_cast<int>(cell.render(clock.now(), 2 + k).bits.size()));
  }
  EXPECT_GE(seen, 1);
}

TEST_F(Fixture, AGraspAroundTheBitWhereItIsWhenTheFingersMeetHoldsIt) {
  cell.run(100);
  const TimePoint meet = clock.now() + std::chrono::milliseconds(700);
  Eigen::Vector3d p = centre(meet);
  p.z() = 3;
  const auto r = cell.close(tcpAt(o, p, squareYaw()), 30, meet);
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
  EXPECT_EQ(r.part, 0);
  EXPECT_TRUE(cell.holding());
  EXPECT_FALSE(cell.onBelt()[0]);
}

TEST_F(Fixture, WhereItWasIsNotWhereItIs) {
  cell.run(100);
  // Aimed at the bit's place now, closed 500 ms later: it has moved 50 mm on, out of the jaws.
  Eigen::Vector3d p = centre(clock.now());
  p.z() = 3;
  const auto r = cell.close(tcpAt(o, p, squareYaw()), 30, clock.now() + std::chrono::milliseconds(500));
  EXPECT_NE(r.outcome, GraspOutcome::kHolding) << r.detail;
  EXPECT_FALSE(cell.holding());
}

TEST_F(Fixture, JawsAlongTheBitOrAboveItOrIntoTheBeltHoldNothing) {
  Eigen::Vector3d p = centre(clock.now());
  p.z() = 3;
  const auto along = cell.close(tcpAt(o, p, squareYaw() + 90), 30, clock.now());
  EXPECT_EQ(along.outcome, GraspOutcome::kOffCentre) << along.detail;
  EXPECT_NE(along.detail.find("square"), std::string::npos) << along.detail;
  p.z() = 20;
  EXPECT_EQ(cell.close(tcpAt(o, p, squareYaw()), 30, clock.now()).outcome, GraspOutcome::kNoPart);
  p.z() = 0;
  EXPECT_EQ(cell.close(tcpAt(o, p, squareYaw()), 30, clock.now()).outcome, GraspOutcome::kCollision);
  p.z() = 3;
  const double h = cell.bits()[0].heading_deg * kPi / 180;
  const Eigen::Vector3d off = p + 6.0 * Eigen::Vector3d(-std::sin(h), std::cos(h), 0);  // across, onto a finger
  EXPECT_EQ(cell.close(tcpAt(o, off, squareYaw()), 30, clock.now()).outcome, GraspOutcome::kOffCentre);
  EXPECT_FALSE(cell.holding());
  EXPECT_TRUE(cell.onBelt()[0]);
}

TEST_F(Fixture, ReleasedBitsAreRecordedWithTheirHeadingTurnedByTheGripper) {
  Eigen::Vector3d p = centre(clock.now());
  p.z() = 3;
  const Pose grasp = tcpAt(o, p, squareYaw());
  ASSERT_EQ(cell.close(grasp, 30, clock.now()).outcome, GraspOutcome::kHolding);
  // Turned 30 deg about the base z on the way.
  Pose place = grasp;
  place.linear() = Eigen::AngleAxisd(30 * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix() * grasp.linear();
  place.translation() = Eigen::Vector3d(300, -200, 110);
  cell.release(place);
  const auto placed = cell.placed();
  ASSERT_EQ(placed.size(), 1u);
  EXPECT_EQ(placed[0].bit, 0);
  EXPECT_EQ(placed[0].class_id, cell.bits()[0].class_id);
  const double want = std::fmod(cell.bits()[0].heading_deg + 30, 360.0);
  EXPECT_NEAR(std::remainder(placed[0].heading_deg - want, 360.0), 0, 1e-6);
  EXPECT_FALSE(cell.holding());
}

TEST(ConveyorCellLayout, AStoppedBeltHasItsBitsUnderTheCamera) {
  ManualClock clock;
  ConveyorCellOptions o = options();
  o.in_view = true;
  o.bits = 8;
  ConveyorCell cell(o, clock);
  EXPECT_GE(cell.render(clock.now(), 1).bits.size(), 6u);
}

TEST(ConveyorDevices, TheBeltDriveRunsTheCellAndReportsTheEncoder) {
  ManualClock clock;
  auto cell = std::make_shared<ConveyorCell>(options(), clock);
  SimBeltDrive belt(FaultInjection{}, clock, cell);
  EXPECT_FALSE(belt.run(100).ok());  // not connected
  ASSERT_TRUE(belt.connect().ok());
  ASSERT_TRUE(belt.run(50).ok());
  clock.advance(std::chrono::seconds(4));
  const auto s = belt.status();
  EXPECT_TRUE(s.connected && s.running);
  EXPECT_NEAR(s.travel_mm, 200, 1e-6);
  EXPECT_DOUBLE_EQ(s.speed_mm_s, 50);
  belt.disconnect();  // a drive without its controller stops
  EXPECT_DOUBLE_EQ(cell->speed(), 0);

  FaultInjection vanish;
  vanish.disconnect_after_ops = 2;
  SimBeltDrive flaky(vanish, clock, cell);
  ASSERT_TRUE(flaky.connect().ok());
  ASSERT_TRUE(flaky.run(80).ok());
  EXPECT_FALSE(flaky.run(80).ok());
  EXPECT_FALSE(flaky.status().connected);
  EXPECT_DOUBLE_EQ(cell->speed(), 0);
}

TEST(ConveyorDevices, TheCameraSeesTheCellAtItsCaptureTime) {
  ManualClock clock;
  ConveyorCellOptions o = options();
  o.in_view = true;
  auto cell = std::make_shared<ConveyorCell>(o, clock);
  SimCamera2D camera(FaultInjection{}, clock, cell);
  EXPECT_FALSE(camera.capture().ok());
  ASSERT_TRUE(camera.connect().ok());
  auto f = camera.capture();
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->bgr.size(), cv::Size(640, 480));
  EXPECT_EQ(f->bgr.type(), CV_8UC3);
  EXPECT_EQ(f->stamp, clock.now());
  EXPECT_EQ(f->sequence, 1u);
}

}  // namespace
}  // namespace picker::sim
