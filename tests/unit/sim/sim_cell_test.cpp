// The simulated cell: piles settle at rest without interpenetration, and gripper outcomes follow
// the geometry (centred, offset beyond tolerance, colliding with a wall, blocked by a neighbour).
#include <gtest/gtest.h>

#include <filesystem>

#include "core/config.hpp"
#include "core/mesh.hpp"
#include "sim/physics.hpp"
#include "sim/scene_io.hpp"
#include "sim/sim_cell.hpp"
#include "sim/sim_devices.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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

// The shipped cell with a suction pad (heap.yaml's gripper on station.yaml's bin).
StationConfig suction() {
  auto c = station();
  c.gripper.kind = GripperKind::kSuction;
  c.gripper.pad_diameter_mm = 30;
  c.gripper.tool_length_mm = 150;
  c.gripper.seal_depth_mm = 6;
  return c;
}

// A lying cheese bobbin (120 mm across) held by the top of its flank; the pad's disc meets its
// surface within the bellows' give though the flank curves away under it.
TEST(SimCell, SuctionPadOnTheTopOfAFlankHolds) {
  const auto c = suction();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 0, 60)), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
  EXPECT_TRUE(cell.holding());
}

// A part's centre of mass is its solid's: a tower bobbin's lies towards its wide end, below the
// middle of its surface; the symmetric cheese bobbin's and cube's at their middles.
TEST(SimCell, TheCentreOfMassIsTheSolids) {
  auto loaded = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/heap.yaml");
  ASSERT_TRUE(loaded) << loaded.error().message;
  const SimCell cell(loaded.value());
  const auto names = [&](int type) { return loaded.value().parts[static_cast<size_t>(type)].name; };
  ASSERT_EQ(names(0), "tower_bobbin");
  // A frustum of radii 55 and 32 mm over z -75..75, less a bore, capped by the core tube.
  EXPECT_NEAR(cell.centreOfMass(0).z(), -15.4, 0.1);
  EXPECT_NEAR(cell.centreOfMass(0).head<2>().norm(), 0.0, 1e-3);
  for (int type : {1, 2}) EXPECT_NEAR(cell.centreOfMass(type).norm(), 0.0, 1e-3) << names(type);
}

// Every suction and mandrel grasp heap.yaml ships: its pad's axis passes through the part's centre
// of mass, so that the tool lifts the part without turning it; and the tool put where the grasp
// lies on the part resting on the floor (turned so that the grasp would point down, then settled)
// holds it.
TEST(SimCell, EveryShippedSuctionGraspHoldsThroughTheCentreOfMass) {
  auto loaded = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/heap.yaml");
  ASSERT_TRUE(loaded) << loaded.error().message;
  const StationConfig& c = loaded.value();
  ASSERT_EQ(c.gripper.kind, GripperKind::kSuction);
  int grasps = 0;
  for (size_t type = 0; type < c.parts.size(); ++type) {
    const auto mesh = loadMesh(c.parts[type].mesh_path);
    ASSERT_TRUE(mesh) << mesh.error().message;
    const SurfaceSample samples = sampleSurface(mesh.value(), 4.0);
    const Eigen::Vector3d com = SimCell(c).centreOfMass(static_cast<int>(type)).cast<double>();
    for (const auto& g : c.parts[type].grasps) {
      if (!c.gripper.makes(g.gripper)) continue;
      ++grasps;
      // The pad's axis: the grasp's origin along its z.
      const Eigen::Vector3d along = g.part_T_grasp.linear().col(2), from = com - g.part_T_grasp.translation();
      EXPECT_LT((from - from.dot(along) * along).norm(), 1.0) << c.parts[type].name << " " << g.name;
      Pose bin_T_grasp = Pose::Identity();
      bin_T_grasp.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
      Pose bin_T_part = bin_T_grasp * g.part_T_grasp.inverse();
      double lowest = 1e9;
      for (const auto& q : samples.points) lowest = std::min(lowest, (bin_T_part * q.cast<double>()).z());
      bin_T_part.translation().z() += 0.5 - lowest;
      SimCell cell(c);
      SimPart part;
      part.type = static_cast<int>(type);
      part.base_T_part = c.bin.base_T_bin * bin_T_part;
      cell.setParts({part});
      const auto r = cell.close(cell.parts()[0].base_T_part * g.part_T_grasp, 80);
      EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << c.parts[type].name << " " << g.name << ": " << r.detail;
    }
  }
  EXPECT_GE(grasps, 12);  // the tower's and the cheese bobbin's flanks and tube ends, the cube's six faces
}

// The pad over the floor, or half over the part's edge, does not seal; a pad pressed through the
// part is the tool hitting it; a pad far off the centre of mass lets it tip.
TEST(SimCell, SuctionPadThatDoesNotSealOrHitsHoldsNothing) {
  const auto c = suction();
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  auto r = cell.close(graspAt(c, {300, 0, 60}), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart) << r.detail;
  EXPECT_NE(r.detail.find("does not seal"), std::string::npos) << r.detail;
  r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 25, 60)), 80);  // at the top's height, half beyond the curve
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart) << r.detail;
  r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 0, 40)), 80);  // 20 mm into the part
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, 0);
  r = cell.close(graspAt(c, centre + Eigen::Vector3d(c.gripper.tolerance_mm + 30, 0, 60)), 80);  // along the axis
  EXPECT_EQ(r.outcome, GraspOutcome::kOffCentre) << r.detail;
  EXPECT_EQ(cell.partsInBin(), 1);
}

// A cheese bobbin standing on its end (core tube 40 mm inside, its mouth 80 mm above the middle)
// under the pad: the pad finds no surface over the tube's mouth. The mandrel enters the tube and
// holds it, also a little off its axis; one too thin for the tube does not reach its wall, one far
// off the tube's axis meets the tube.
TEST(SimCell, AMandrelHoldsAStandingBobbinByItsCoreTube) {
  auto c = suction();
  SimPart standing;
  standing.type = 0;
  standing.base_T_part = c.bin.base_T_bin * Pose(Eigen::Translation3d(0, 0, 80.5));
  const auto closeAt = [&](const StationConfig& with, const Eigen::Vector3d& bin_point) {
    SimCell cell(with);
    cell.setParts({standing});
    const Eigen::Vector3d mouth = c.bin.base_T_bin.inverse() * (cell.parts()[0].base_T_part * Eigen::Vector3d(0, 0, 80));
    GraspReport r = cell.close(graspAt(with, mouth + bin_point), 80);
    EXPECT_EQ(cell.holding(), r.outcome == GraspOutcome::kHolding);
    return r;
  };
  auto r = closeAt(c, {0, 0, 0});
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart) << r.detail;
  EXPECT_NE(r.detail.find("does not seal"), std::string::npos) << r.detail;
  c.gripper.mandrel_diameter_mm = 26;  // heap.yaml's: up to 42 mm open
  c.gripper.mandrel_expand_mm = 16;
  r = closeAt(c, {0, 0, 0});
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
  EXPECT_EQ(r.part, 0);
  r = closeAt(c, {8, 0, 0});
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart) << r.detail;
  EXPECT_NE(r.detail.find("mandrel meets part 0"), std::string::npos) << r.detail;
  auto thin = c;
  thin.gripper.mandrel_diameter_mm = 20;
  thin.gripper.mandrel_expand_mm = 10;  // 30 mm at most in a 40 mm tube
  r = closeAt(thin, {0, 0, 0});
  EXPECT_EQ(r.outcome, GraspOutcome::kNoPart) << r.detail;
  EXPECT_NE(r.detail.find("mandrel holds a bore (40 mm across, the mandrel opens to 30 mm)"), std::string::npos) << r.detail;
  // Off the tube's axis by less than the mandrel's slack in it: it holds (opening, it would centre the tube).
  r = closeAt(c, {3, 2, 0});
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
  // With the mandrel fitted the pad still holds a flank: the mandrel springs back into the tool.
  SimCell cell(c);
  cell.setParts({lying(c, 0, 0)});
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 0, 60)), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kHolding) << r.detail;
}

// The tool beside the pad is checked too: a neighbour standing higher than the part held blocks it.
TEST(SimCell, SuctionToolHittingANeighbourFails) {
  const auto c = suction();
  SimCell cell(c);
  SimPart high = lying(c, 0, 0);
  high.base_T_part.translation() += c.bin.base_T_bin.linear() * Eigen::Vector3d(0, 0, 120);
  cell.setParts({lying(c, 0, 0), high});  // the second lies on the first
  const Eigen::Vector3d centre = c.bin.base_T_bin.inverse() * cell.parts()[0].base_T_part.translation();
  const auto r = cell.close(graspAt(c, centre + Eigen::Vector3d(0, 0, 60)), 80);
  EXPECT_EQ(r.outcome, GraspOutcome::kCollision) << r.detail;
  EXPECT_EQ(r.part, 1);
}

TEST(SimCell, StackedPileSettlesAtRestWithoutInterpenetration) {
  const auto c = station();
  SimCell cell(c);
  const auto report = cell.generate(Scenario::kStacked, 9, 0, 3);
  EXPECT_TRUE(report.settle.at_rest);
  EXPECT_LT(report.settle.max_penetration_mm, 3.0);
  EXPECT_EQ(cell.partsInBin(), 9);
  for (const auto& p : cell.parts()) {
    const Eigen::Vector3d in_bin = c.bin.base_T_bin.inverse() * p.base_T_part.translation();
    EXPECT_GT(in_bin.z(), 20);  // on the floor or on other parts, not through it
    EXPECT_LT(std::abs(in_bin.x()), c.bin.inner_size_mm[0] / 2);
  }
}

// A heap as heap.yaml drops it: every part in the bin, at rest, at least three layers deep, and
// parts against the walls (the bin is full, not a tidy pile in its middle).
TEST(SimCell, PileFillsTheBinThreeLayersDeep) {
  auto loaded = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/heap.yaml");
  ASSERT_TRUE(loaded) << loaded.error().message;
  const StationConfig& c = loaded.value();
  ASSERT_EQ(c.sim.scenario, Scenario::kPile);
  SimCell cell(c);
  // Cheese bobbins' heap 9003 has parts that bounce over a wall and are dropped again.
  for (const auto& [type, seed] : {std::pair<int, uint64_t>{c.sim.part_index, 1}, {c.sim.part_index, 2}, {1, 9003}}) {
    ASSERT_EQ(c.parts[1].name, "cheese_bobbin");
    const auto report = cell.generate(Scenario::kPile, c.sim.part_count, type, seed);
    EXPECT_EQ(cell.partsInBin(), c.sim.part_count) << "seed " << seed;
    EXPECT_LT(report.settle.max_penetration_mm, 3.0) << "seed " << seed;
    EXPECT_GE(report.layers, 3) << "seed " << seed;
    EXPECT_EQ(cell.layers(), report.layers);
    int against_a_wall = 0;
    for (const auto& p : cell.parts()) {
      double reach_x = 0, reach_y = 0;
      for (const auto& v : cell.mesh(type).vertices) {
        const Eigen::Vector3d q = c.bin.base_T_bin.inverse() * (p.base_T_part * v.cast<double>());
        reach_x = std::max(reach_x, std::abs(q.x()));
        reach_y = std::max(reach_y, std::abs(q.y()));
        EXPECT_GT(q.z(), -3.0) << "seed " << seed << ": a part through the floor";
      }
      against_a_wall += reach_x > c.bin.inner_size_mm[0] / 2 - 5 || reach_y > c.bin.inner_size_mm[1] / 2 - 5;
    }
    EXPECT_GE(against_a_wall, 2) << "seed " << seed;
  }
}

TEST(SimCell, SeparatedPartsDoNotTouch) {
  const auto c = station();
  SimCell cell(c);
  const auto report = cell.generate(Scenario::kSeparated, 9, 0, 5);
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
  a.generate(Scenario::kStacked, 6, 0, 11);
  b.generate(Scenario::kStacked, 6, 0, 11);
  for (size_t i = 0; i < 6; ++i) EXPECT_TRUE(a.parts()[i].base_T_part.isApprox(b.parts()[i].base_T_part, 1e-6));
}

// A 50 mm cube's corners (the hull is what collides; one triangle is enough to be a mesh).
TriangleMesh cube50() {
  TriangleMesh cube;
  for (int i = 0; i < 8; ++i)
    cube.vertices.emplace_back((i & 1) ? 25.f : -25.f, (i & 2) ? 25.f : -25.f, (i & 4) ? 25.f : -25.f);
  cube.triangles = {{0, 1, 2}};
  return cube;
}

TEST(Physics, PartOnTopPinsThePartBelow) {
  const TriangleMesh cube = cube50();
  Physics ph;
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, -5}, {0, 0, 0}), {500, 500, 5}});
  const int lower = ph.addPart(cube, poseFromXyzRpyDeg({0, 0, 25.5}, {0, 0, 0}), 0.3);
  const int upper = ph.addPart(cube, poseFromXyzRpyDeg({10, 0, 76}, {0, 0, 0}), 0.3);
  const auto r = ph.settle(2.0);
  EXPECT_TRUE(r.at_rest);
  ASSERT_EQ(ph.partsOnTopOf(lower).size(), 1u);
  EXPECT_EQ(ph.partsOnTopOf(lower)[0], upper);
  ASSERT_EQ(ph.partsPinning(lower).size(), 1u);
  EXPECT_EQ(ph.partsPinning(lower)[0], upper);
  EXPECT_TRUE(ph.partsOnTopOf(upper).empty());
  EXPECT_TRUE(ph.partsPinning(upper).empty());
  ph.removePart(upper);
  ph.settle(0.5);
  EXPECT_TRUE(ph.partsOnTopOf(lower).empty());
}


// A bar 200 mm long lying across a ledge, its middle 20 mm in from the edge: it stays when its
// weight acts at its middle or over the ledge, and tips over the edge when its centre of mass lies
// 60 mm towards the overhanging end (turned half a turn, the centre of mass turns with it).
// Either way, pose() is where its mesh lies, from the first step.
TEST(Physics, APartTurnsAboutItsCentreOfMass) {
  TriangleMesh bar;
  for (int i = 0; i < 8; ++i)
    bar.vertices.emplace_back((i & 1) ? 100.f : -100.f, (i & 2) ? 10.f : -10.f, (i & 4) ? 10.f : -10.f);
  bar.triangles = {{0, 1, 2}};
  struct Case {
    double com_x, yaw_deg;
    bool tips;
  };
  for (const Case c : {Case{0, 0, false}, Case{60, 0, true}, Case{60, 180, false}, Case{-60, 180, true}}) {
    SCOPED_TRACE("centre of mass at x " + std::to_string(c.com_x) + ", turned " + std::to_string(c.yaw_deg) + " deg");
    Physics ph;
    ph.addStaticBox({poseFromXyzRpyDeg({-100, 0, 50}, {0, 0, 0}), {100, 100, 50}});  // a ledge, its edge at x 0
    const Pose start = poseFromXyzRpyDeg({-20, 0, 110.5}, {0, 0, c.yaw_deg});
    const int id = ph.addPart(bar, start, 0.5, Eigen::Vector3d(c.com_x, 0, 0));
    EXPECT_LT((ph.pose(id).translation() - start.translation()).norm(), 0.01);
    EXPECT_TRUE(ph.pose(id).linear().isApprox(start.linear(), 1e-6));
    ph.settle(3.0);
    const Pose end = ph.pose(id);
    if (c.tips) {
      EXPECT_LT(end.translation().z(), 80.0) << "the bar should have tipped off the ledge";
    } else {
      EXPECT_NEAR(end.translation().z(), 110.0, 1.0);
      EXPECT_GT(std::abs(end.linear().col(0).x()), 0.99);  // still level
    }
  }
}

// A neighbour at rest against a part's side, higher than it, pushes sideways: the part is not
// pinned, though the neighbour counts as a layer above it.
TEST(Physics, ANeighbourAgainstTheSideDoesNotPin) {
  const TriangleMesh cube = cube50();
  Physics ph;
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, -5}, {0, 0, 0}), {500, 500, 5}});
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, 10}, {0, 0, 0}), {200, 200, 10}});  // a step 20 mm high
  const int low = ph.addPart(cube, poseFromXyzRpyDeg({225, 0, 25}, {0, 0, 0}), 0.3);   // on the floor
  const int high = ph.addPart(cube, poseFromXyzRpyDeg({175, 0, 45}, {0, 0, 0}), 0.3);  // on the step, against it
  const auto r = ph.settle(2.0);
  EXPECT_TRUE(r.at_rest);
  EXPECT_GT(ph.pose(high).translation().z(), ph.pose(low).translation().z() + 10);
  EXPECT_EQ(ph.partsOnTopOf(low), std::vector<int>{high});  // touching, and higher: a layer
  EXPECT_TRUE(ph.partsPinning(low).empty());
  EXPECT_TRUE(ph.partsPinning(high).empty());
}

// A part a fraction of a millimetre above another is near it, a layer of the heap, but does not
// hold it down (blocks side by side come so near at their top edges, where the nearest points'
// normal may point up); once it rests on it, it does.
TEST(Physics, APartJustAboveAnotherDoesNotPinItUntilItRestsOnIt) {
  const TriangleMesh cube = cube50();
  Physics ph;
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, -5}, {0, 0, 0}), {500, 500, 5}});
  const int lower = ph.addPart(cube, poseFromXyzRpyDeg({0, 0, 25}, {0, 0, 0}), 0.3);
  const int upper = ph.addPart(cube, poseFromXyzRpyDeg({10, 0, 75.3}, {0, 0, 0}), 0.3);  // 0.3 mm over it
  ph.settle(1.0 / 240);  // one step: the contacts found where the parts were
  EXPECT_EQ(ph.partsOnTopOf(lower), std::vector<int>{upper});
  EXPECT_TRUE(ph.partsPinning(lower).empty());
  EXPECT_TRUE(ph.settle(2.0).at_rest);
  EXPECT_EQ(ph.partsPinning(lower), std::vector<int>{upper});
}

// A part at rest touches what it rests on: the renderer draws the mesh where the physics put it,
// so a collision margin around the hull would float every part above the floor and above the
// parts below it (Bullet's 0.5 mm margin: 0.49 mm over the floor, seen as a biased pose).
TEST(Physics, PartsAtRestTouchTheFloorAndEachOther) {
  const TriangleMesh cube = cube50();
  Physics ph;
  ph.addStaticBox({poseFromXyzRpyDeg({0, 0, -5}, {0, 0, 0}), {500, 500, 5}});  // top at z = 0
  const int lower = ph.addPart(cube, poseFromXyzRpyDeg({0, 0, 27}, {0, 0, 0}), 0.3);
  const int upper = ph.addPart(cube, poseFromXyzRpyDeg({5, 0, 80}, {0, 0, 0}), 0.3);
  EXPECT_TRUE(ph.settle(2.0).at_rest);
  const auto lowest = [&](int id) {
    double z = 1e9;
    for (const auto& v : cube.vertices) z = std::min(z, (ph.pose(id) * v.cast<double>()).z());
    return z;
  };
  EXPECT_NEAR(lowest(lower), 0.0, 0.1);
  EXPECT_NEAR(lowest(upper) - (ph.pose(lower).translation().z() + 25), 0.0, 0.1);
}

// The intensity image shows a chessboard well enough for OpenCV to find every corner where the
// geometry puts it.
TEST(SimCell, ChessboardIsVisibleInTheIntensityImage) {
  const StationConfig c = station();
  SimCell cell(c);
  cell.generate(Scenario::kSeparated, 0, 0, 1);
  // Board 400 mm above the bin floor, facing the camera, slightly turned.
  const Pose base_T_board = poseFromXyzRpyDeg({520, 10, 400}, {0, 0, 12});
  cell.setBoard(base_T_board, {9, 6, 25});
  const auto frame = cell.render(false, 1);
  cv::Mat ir(frame.height, frame.width, CV_16UC1, const_cast<uint16_t*>(frame.intensity.data()));
  cv::Mat ir8;
  cv::normalize(ir, ir8, 0, 255, cv::NORM_MINMAX, CV_8U);
  std::vector<cv::Point2f> corners;
  ASSERT_TRUE(cv::findChessboardCorners(ir8, cv::Size(9, 6), corners));
  cv::cornerSubPix(ir8, corners, cv::Size(3, 3), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01));
  // Each detected corner lies near the projection of some true corner.
  const auto& k = c.camera.intrinsics;
  const Pose camera_T_board = c.camera.base_T_camera.inverse() * base_T_board;
  double worst = 0;
  for (const auto& p : corners) {
    double best = 1e9;
    for (int r = 0; r < 6; ++r)
      for (int q = 0; q < 9; ++q) {
        const Eigen::Vector3d b((q - 4) * 25.0, (r - 2.5) * 25.0, 0);
        const Eigen::Vector3d x = camera_T_board * b;
        const double u = k.fx * x.x() / x.z() + k.cx, v = k.fy * x.y() / x.z() + k.cy;
        best = std::min(best, std::hypot(u - p.x, v - p.y));
      }
    worst = std::max(worst, best);
  }
  EXPECT_LT(worst, 0.6);
}


TEST(SimCamera, DisconnectInjectionVanishesMidCapture) {
  const StationConfig c = station();
  CameraConfig cc = c.camera;
  cc.fault.disconnect_after_ops = 2;
  ManualClock clock;
  auto cell = std::make_shared<SimCell>(c);
  cell->generate(Scenario::kSeparated, 2, 0, 1);
  SimCamera cam(cc, clock, cell);
  ASSERT_TRUE(cam.connect());
  auto f = cam.capture();
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->depth.size(), 512u * 424u);
  auto g = cam.capture();
  ASSERT_FALSE(g);
  EXPECT_NE(g.error().message.find("disconnect_after_ops"), std::string::npos);
  EXPECT_FALSE(cam.connected());
  cc.fault = {};
  cc.fault.fail_on_connect = true;
  SimCamera refuses(cc, clock, cell);
  EXPECT_FALSE(refuses.connect());
}

TEST(SimGripper, ClosesOnThePartUnderTheRobot) {
  const StationConfig c = station();
  ManualClock clock;
  auto cell = std::make_shared<SimCell>(c);
  cell->generate(Scenario::kSeparated, 1, 0, 4);
  SimRobot robot(c.robot, clock);
  SimGripper gripper(c.gripper, c.cycle, clock, cell, &robot);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(gripper.connect());
  EXPECT_EQ(gripper.status().state, GripperState::kOpen);
  // Over the part, along its first configured grasp (spun to approach from above), then close.
  const SimPart part = cell->parts()[0];
  Pose best = Pose::Identity();
  double tilt = 1e9;
  for (const auto& g : c.parts[0].grasps)
    for (int s = 0; s < 36; ++s) {
      const Pose p = part.base_T_part * Pose(Eigen::AngleAxisd(s * M_PI / 18, Eigen::Vector3d::UnitZ())) * g.part_T_grasp;
      const double t = angleBetweenDeg(p.linear().col(2), -Eigen::Vector3d::UnitZ());
      if (t < tilt) tilt = t, best = p;
    }
  ASSERT_TRUE(robot.moveTo(best, 1.0));
  clock.advance(std::chrono::seconds(5));
  ASSERT_TRUE(gripper.close());
  EXPECT_EQ(gripper.status().state, GripperState::kMoving);
  clock.advance(std::chrono::milliseconds(static_cast<int>(c.gripper.close_time_ms) + 1));
  EXPECT_EQ(gripper.status().state, GripperState::kHolding) << gripper.lastGrasp().detail;
  EXPECT_EQ(cell->partsInBin(), 0);
  ASSERT_TRUE(gripper.open());
  clock.advance(std::chrono::seconds(1));
  EXPECT_EQ(gripper.status().state, GripperState::kOpen);
  EXPECT_FALSE(cell->holding());
}

// A bobbin standing on end in the middle of the bin, its tube on the floor: the shipped cheese
// bobbin (type 0), or the tower (type 1) on its narrow end.
SimPart standing(const StationConfig& c, int type) {
  SimPart p;
  p.type = type;
  p.base_T_part = c.bin.base_T_bin * Pose(Eigen::Translation3d(0, 0, 80.5));
  if (type == 1) p.base_T_part.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return p;
}

// The tool pointing down with its tip at `bin_point`.
Pose toolAt(const StationConfig& c, const Eigen::Vector3d& bin_point) {
  return c.bin.base_T_bin * poseFromXyzRpyDeg(bin_point, {180, 0, 0});
}

double tiltFromUprightDeg(const SimPart& p) {
  return angleBetweenDeg(p.base_T_part.linear().col(2).cwiseAbs(), Eigen::Vector3d::UnitZ());
}

// A path meant to touch (a push) moves the parts the tool goes through once the robot has done it;
// the same path not meant to touch only moves the robot. Pushed near its top, a part topples where
// the floor's friction holds its foot (its foot's radius under the friction times the push's
// height: the tower on its narrow end) and slides where it does not (the wide cheese bobbin).
TEST(SimRobot, AContactPathPushesThePartsItGoesThroughAndAnotherPathTouchesNothing) {
  const StationConfig c = suction();
  ManualClock clock;
  auto cell = std::make_shared<SimCell>(c);
  SimRobot robot(c.robot, clock);
  robot.touches(cell);
  ASSERT_TRUE(robot.connect());
  const auto run = [&](const motion::Path& path) {
    ASSERT_TRUE(robot.moveAlong(path));
    EXPECT_TRUE(robot.status().moving);
    cell->settleIfNeeded();
    clock.advance(std::chrono::seconds(5));
    ASSERT_FALSE(robot.status().moving);
    cell->settleIfNeeded();
  };
  const auto binPosition = [&] { return Eigen::Vector3d(c.bin.base_T_bin.inverse() * cell->parts()[0].base_T_part.translation()); };
  // From beside the bobbin (120 mm across at most) with the tool's tip 15 mm below its top (160 mm)
  // straight through where it stands, 70 mm past its far side.
  motion::Path to_start = motion::Path::to(toolAt(c, {-90, 0, 145}), 1.0);
  motion::Path push = motion::Path::to(toolAt(c, {40, 0, 145}), 0.1);
  for (const int type : {0, 1}) {
    SCOPED_TRACE(type == 0 ? "cheese bobbin" : "tower on its narrow end");
    cell->setParts({standing(c, type)});
    ASSERT_LT(tiltFromUprightDeg(cell->parts()[0]), 1.0);
    run(to_start);
    push.contact = false;
    run(push);
    EXPECT_LT(tiltFromUprightDeg(cell->parts()[0]), 1.0) << "a path not meant to touch moved the part";
    EXPECT_LT(binPosition().head<2>().norm(), 1.0);
    run(to_start);
    push.contact = true;
    ASSERT_TRUE(robot.moveAlong(push));
    cell->settleIfNeeded();
    EXPECT_LT(binPosition().head<2>().norm(), 1.0) << "pushed before the robot went through";
    clock.advance(std::chrono::seconds(5));
    ASSERT_FALSE(robot.status().moving);
    cell->settleIfNeeded();
    EXPECT_GT(binPosition().x(), 20.0) << "it went the way it was pushed";
    EXPECT_LT(std::abs(binPosition().y()), 20.0);
    if (type == 0)
      EXPECT_LT(tiltFromUprightDeg(cell->parts()[0]), 10.0) << "the wide bobbin slid";
    else
      EXPECT_GT(tiltFromUprightDeg(cell->parts()[0]), 60.0) << "the tower toppled";
    EXPECT_EQ(cell->partsInBin(), 1);
  }
}

TEST(SceneIo, SavedSceneReloadsToTheSamePoses) {
  const StationConfig c = station();
  SimCell a(c);
  a.generate(Scenario::kStacked, 5, 0, 8);
  const auto frame = a.render(true, 1);
  const std::string dir = (std::filesystem::temp_directory_path() / ("picker-scene-" + std::to_string(::getpid()))).string();
  ASSERT_TRUE(saveScene(dir, a, frame, 8, "stacked"));
  for (const char* f : {"depth.png", "intensity.png", "camera.yaml", "truth.json"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  SimCell b(c);
  ASSERT_TRUE(loadSceneTruth(dir, b));
  ASSERT_EQ(b.parts().size(), a.parts().size());
  for (size_t i = 0; i < a.parts().size(); ++i)
    EXPECT_LT((a.parts()[i].base_T_part.translation() - b.parts()[i].base_T_part.translation()).norm(), 2.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace picker::sim
