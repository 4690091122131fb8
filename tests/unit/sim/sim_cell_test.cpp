// The simulated cell: piles settle at rest without interpenetration, and gripper outcomes follow
// the geometry (centred, offset beyond tolerance, colliding with a wall, blocked by a neighbour).
#include <gtest/gtest.h>

#include "core/config.hpp"
#include "sim/physics.hpp"
#include "sim/sim_cell.hpp"

namespace picker::sim {
namespace {

StationConfig station() {
  auto c = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  EXPECT_TRUE(c) << c.error().message;
  return c.value();
}

// A cheese bobbin lying with its axis along the bin's x, centre at (x, y) of the bin floor.
SimPart lying(const StationConfig& c, double x, double y) {
  SimPart p;
  p.type = 0;
  Pose bin_T_part = Pose::Identity();
  bin_T_part.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  bin_T_part.translation() = Eigen::Vector3d(x, y, 60.5);
  p.base_T_part = c.bin.base_T_bin * bin_T_part;
  return p;
}

// Fingers close along the bin's y (across the lying bobbin), approach straight down.
Pose graspAt(const StationConfig& c, const Eigen::Vector3d& bin_point) {
  Pose bin_T_tcp = Pose::Identity();
  bin_T_tcp.linear().col(0) = Eigen::Vector3d::UnitY();
  bin_T_tcp.linear().col(1) = Eigen::Vector3d::UnitX();
  bin_T_tcp.linear().col(2) = -Eigen::Vector3d::UnitZ();
  bin_T_tcp.translation() = bin_point;
  return c.bin.base_T_bin * bin_T_tcp;
}

TEST(SimCell, CentredGraspHolds) {
  const auto c = station();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
  EXPECT_EQ(cell.partsInBin(), 0);
  EXPECT_TRUE(cell.holding());
  cell.release();
  EXPECT_FALSE(cell.holding());
}

TEST(SimCell, OffsetAlongTheAxisBeyondToleranceFails) {
  const auto c = station();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre + Eigen::Vector3d(c.gripper.tolerance_mm + 15, 0, 0)), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kOffCentre) << r.detail;
  EXPECT_EQ(cell.partsInBin(), 1);
}

TEST(SimCell, OffsetAcrossLandsAFingerOnThePart) {
  const auto c = station();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 15, 0)), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, 0);
}

TEST(SimCell, FingerHittingTheWallFails) {
  const auto c = station();
  SimCell cell(c);
  const double y = c.bin.inner_size_mm[1] / 2 - 62;  // 2 mm from the wall
  cell.setParts({lying(c, 0, y)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, -1);
  EXPECT_NE(r.detail.find("bin"), std::string::npos);
}

TEST(SimCell, NeighbourBlocksTheFingers) {
  const auto c = station();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0), lying(c, 0, 125)});  // 5 mm apart
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, 1);
}

TEST(SimCell, NothingBetweenTheFingers) {
  const auto c = station();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const auto r = cell.close(graspAt(c, {300, 0, 60}), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart);
}

TEST(SimCell, StackedPileSettlesAtRestWithoutInterpenetration) {
  const auto c = station();
  SimCell cell(c);
  const auto report = cell.generate("stacked", 9, 0, 3);
  EXPECT_TRUE(report.settle.at_rest);
  EXPECT_LT(report.settle.max_penetration_mm, 3.0);
  EXPECT_EQ(cell.partsInBin(), 9);
  for (const auto& p : cell.parts()) {
    const Eigen::Vector3d in_bin = c.bin.base_T_bin.inverse() * p.base_T_part.translation();
    EXPECT_GT(in_bin.z(), 20);  // on the floor or on other parts, not through it
    EXPECT_LT(std::abs(in_bin.x()), c.bin.inner_size_mm[0] / 2);
  }
}

TEST(SimCell, SeparatedPartsDoNotTouch) {
  const auto c = station();
  SimCell cell(c);
  const auto report = cell.generate("separated", 9, 0, 5);
  EXPECT_EQ(cell.partsInBin(), 9);
  EXPECT_TRUE(report.settle.at_rest);
  const auto parts = cell.parts();
  for (size_t i = 0; i < parts.size(); ++i)
    for (size_t j = i + 1; j < parts.size(); ++j)
      EXPECT_GT((parts[i].base_T_part.translation() - parts[j].base_T_part.translation()).head<2>().norm(), 120);
}

TEST(SimCell, SameSeedSameScene) {
  const auto c = station();
  SimCell a(c), b(c);
  a.generate("stacked", 6, 0, 11);
  b.generate("stacked", 6, 0, 11);
  for (size_t i = 0; i < 6; ++i) EXPECT_TRUE(a.parts()[i].base_T_part.isApprox(b.parts()[i].base_T_part, 1e-6));
}

TEST(Physics, PartOnTopPinsThePartBelow) {
  TriangleMesh cube;
  for (int i = 0; i < 8; ++i)
    cube.vertices.emplace_back((i & 1) ? 25.f : -25.f, (i & 2) ? 25.f : -25.f, (i & 4) ? 25.f : -25.f);
  cube.triangles = {{0, 1, 2}};
  Physics ph;
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, -5}, {0, 0, 0}), {500, 500, 5}});
  const int lower = ph.addPart(cube, poseFromXyzRpyDeg({0, 0, 25.5}, {0, 0, 0}), 0.3);
  const int upper = ph.addPart(cube, poseFromXyzRpyDeg({10, 0, 76}, {0, 0, 0}), 0.3);
  const auto r = ph.settle(2.0);
  EXPECT_TRUE(r.at_rest);
  ASSERT_EQ(ph.partsOnTopOf(lower).size(), 1u);
  EXPECT_EQ(ph.partsOnTopOf(lower)[0], upper);
  EXPECT_TRUE(ph.partsOnTopOf(upper).empty());
  ph.removePart(upper);
  ph.settle(0.5);
  EXPECT_TRUE(ph.partsOnTopOf(lower).empty());
}

}  // namespace
}  // namespace picker::sim
