// The simulated conveyor cell: the belt moves its bits by the encoder's travel, the camera sees
// them there, and a grasp holds a bit only with the jaws around it, square to it, at its height,
// where it is when the fingers meet.
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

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

// Two bits laid by hand along the belt's x, the second `dy` mm across from the first and `dx` along.
ConveyorCellOptions pair(double dx, double dy) {
  ConveyorCellOptions o = options();
  o.layout = {{0, {0, 0}, 0, 195}, {0, {dx, dy}, 0, 195}};
  return o;
}

TEST(ConveyorCellJaws, AFingerLandingOnANeighbourHoldsNothing) {
  ManualClock clock;
  // Fingers 16 mm apart, 3 mm thick, 8 mm wide: one lands 8 to 11 mm across from the TCP.
  const double half_w = widestMm(screwdriverBits()[0]) / 2;
  ConveyorCellOptions o = pair(0, 10 + half_w);  // the neighbour's near edge 10 mm off the axis
  ConveyorCell cell(o, clock);
  const Pose square = tcpAt(o, {0, 0, 3}, 90);
  const auto r = cell.close(square, 30, clock.now());
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, 1);
  EXPECT_NE(r.detail.find("finger lands on bit 1"), std::string::npos) << r.detail;
  EXPECT_TRUE(cell.onBelt()[0]);
  // With the neighbour's end 1 mm past the finger's edge (4 mm along from the TCP), it holds.
  ConveyorCell shifted(pair(4 + 1 + 12.5, 10 + half_w), clock);
  const auto ok = shifted.close(square, 30, clock.now());
  EXPECT_EQ(ok.outcome, GraspOutcome::kHolding) << ok.detail;
  EXPECT_EQ(ok.part, 0);
  // And with the neighbour beyond the finger's outer face (11 mm), it holds too.
  ConveyorCell apart(pair(0, 11.5 + half_w), clock);
  EXPECT_EQ(apart.close(square, 30, clock.now()).outcome, GraspOutcome::kHolding);
}

TEST(ConveyorCellJaws, ABitHeldOffItsMiddleIsRecordedWhereItsMiddleLies) {
  ManualClock clock;
  ConveyorCellOptions o = pair(0, 40);
  ConveyorCell cell(o, clock);
  const Pose grasp = tcpAt(o, {5, 0, 3}, 90);  // 5 mm towards the tip (heading 0: +x)
  ASSERT_EQ(cell.close(grasp, 30, clock.now()).outcome, GraspOutcome::kHolding);
  Pose place = grasp;
  place.translation() += Eigen::Vector3d(0, 100, 20);
  cell.release(place);
  ASSERT_EQ(cell.placed().size(), 1u);
  const Eigen::Vector3d want = place.translation() - Eigen::Vector3d(5, 0, 0);
  EXPECT_LT((cell.placed()[0].middle - want).norm(), 1e-6);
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

// The seed's run: 12 bits scattered under the camera of a standing belt, each wholly in view and
// with a jaw's room (6 mm) to every other.
TEST(ConveyorCellLayout, AStoppedBeltHasTwelveBitsWhollyUnderTheCameraAJawApart) {
  ManualClock clock;
  ConveyorCellOptions o = options();
  o.in_view = true;
  o.bits = 12;
  o.camera.min_gap_mm = 6;
  const double ppm = o.camera.px_per_mm;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    o.seed = seed;
    ConveyorCell cell(o, clock);
    const auto truth = cell.render(clock.now(), seed).bits;
    ASSERT_EQ(truth.size(), 12u) << "seed " << seed;
    std::vector<cv::RotatedRect> grown;
    for (const auto& t : truth) {
      cv::Point2f corners[4];
      t.obb_px.points(corners);
      for (const auto& c : corners) {
        EXPECT_GE(c.x, 0) << "seed " << seed << " bit " << t.id;
        EXPECT_LE(c.x, o.camera.width_px - 1) << "seed " << seed << " bit " << t.id;
      }
      const float half_gap = static_cast<float>((6 - 0.2) / 2 * ppm);
      grown.emplace_back(t.obb_px.center, cv::Size2f(t.obb_px.size.width + 2 * half_gap, t.obb_px.size.height + 2 * half_gap),
                         t.obb_px.angle);
    }
    std::vector<cv::Point2f> cross;
    for (size_t i = 0; i < grown.size(); ++i)
      for (size_t j = i + 1; j < grown.size(); ++j)
        EXPECT_EQ(cv::rotatedRectangleIntersection(grown[i], grown[j], cross), cv::INTERSECT_NONE)
            << "seed " << seed << ": bits " << truth[i].id << " and " << truth[j].id << " closer than 6 mm";
  }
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
