// The whole pipeline on rendered bins: every part found where the simulator put it, with grasps.
#include <functional>
#include <limits>
#include <set>

#include <gtest/gtest.h>

#include "core/config.hpp"
#include "core/mesh.hpp"
#include "perception/cluster_split.hpp"
#include "perception/pipeline.hpp"
#include "perception/verification.hpp"
#include "sim/sim_cell.hpp"

namespace picker::perception {
namespace {

StationConfig station() {
  auto c = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  EXPECT_TRUE(c) << c.error().message;
  return c.value();
}

struct Match {
  int found = 0, false_positives = 0;
  double max_position_mm = 0, max_axis_deg = 0;
  double sum_position_mm = 0;  // over the found
};

Match compare(const PerceptionResult& r, const std::vector<sim::SimPart>& truth, const Pose& base_T_camera) {
  Match m;
  std::vector<bool> used(truth.size(), false);
  for (const auto& o : r.objects) {
    const Pose base_T_part = base_T_camera * o.camera_T_part;
    int best = -1;
    double best_d = 1e9;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (!truth[i].in_bin || used[i]) continue;
      const double d = (truth[i].base_T_part.translation() - base_T_part.translation()).norm();
      if (d < best_d) best_d = d, best = static_cast<int>(i);
    }
    if (best < 0 || best_d > 10) {
      ++m.false_positives;
      continue;
    }
    used[static_cast<size_t>(best)] = true;
    ++m.found;
    m.max_position_mm = std::max(m.max_position_mm, best_d);
    m.sum_position_mm += best_d;
    // Symmetric part: the axis, either way round.
    const Eigen::Vector3d a = truth[static_cast<size_t>(best)].base_T_part.linear().col(2);
    const Eigen::Vector3d b = base_T_part.linear().col(2);
    m.max_axis_deg = std::max(m.max_axis_deg, std::min(angleBetweenDeg(a, b), angleBetweenDeg(a, -b)));
  }
  return m;
}

// A bin of 9 parts (layout from layout_seed), its visibility computed, rendered with noise (frame_seed),
// perceived. The benchmark's bin s is layout 1000 + s, frame s + 1.
Expected<PerceptionResult> perceiveBin(sim::SimCell& cell, Pipeline& pipeline, const StationConfig& c,
                                       const char* scenario, int part, uint64_t layout_seed, uint64_t frame_seed) {
  cell.generate(*parseName<Scenario>(scenario), 9, part, layout_seed);
  cell.computeVisibility();
  const auto frame = cell.render(true, frame_seed);
  DepthFrame f;
  f.intrinsics = c.camera.intrinsics;
  f.depth = frame.depth;
  return pipeline.perceive(f, c.camera.base_T_camera, part);
}

// The benchmark's bin `scene` of a scenario: every part in the bin found, nothing else.
void expectEveryPartFound(const StationConfig& c, Pipeline& pipeline, const char* scenario, int part, uint64_t scene) {
  sim::SimCell cell(c);
  auto r = perceiveBin(cell, pipeline, c, scenario, part, 1000 + scene, scene + 1);
  ASSERT_TRUE(r) << r.error().message;
  const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
  EXPECT_EQ(m.found, cell.partsInBin()) << scenario << " bin " << scene;
  EXPECT_EQ(m.false_positives, 0) << scenario << " bin " << scene;
}

// A separated bin of 9 cheese bobbins.
Expected<PerceptionResult> perceiveSeparated(sim::SimCell& cell, Pipeline& pipeline, const StationConfig& c,
                                             uint64_t seed) {
  return perceiveBin(cell, pipeline, c, "separated", 0, seed, seed);
}

TEST(Pipeline, FindsEverySeparatedBobbinAccurately) {
  const auto c = station();
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  for (uint64_t seed : {1, 2}) {
    auto r = perceiveSeparated(cell, *pipeline.value(), c, seed);
    ASSERT_TRUE(r) << r.error().message;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    EXPECT_EQ(m.found, cell.partsInBin()) << "seed " << seed;
    EXPECT_GE(cell.partsInBin(), 8);
    EXPECT_EQ(m.false_positives, 0);
    EXPECT_LT(m.max_position_mm, 3.0);
    EXPECT_LT(m.max_axis_deg, 2.0);
    EXPECT_GE(r->grasps.size(), 5u);
    EXPECT_GT(r->timing_ms.at("total"), 0);
    for (const auto& g : r->grasps)  // every grasp inside the approach cone
      EXPECT_LE(angleBetweenDeg(g.base_T_grasp.linear().col(2), -Eigen::Vector3d::UnitZ()),
                c.perception.approach_cone_deg + 1e-6);
  }
}

// Tower bobbins, the hardest shipped part. Standing on an end, seen from above, their grazing
// flank barely holds the pose along the axis: a first placement a little off used to slide to a
// false minimum 15-20 mm away and be rejected (bins 0 and 1 lost three standing towers that
// way), and in bins 3 and 15 a standing tower's flank came apart into clusters no pose explained
// alone. Lying, a tower turned end for end matches its upper side: bin 5 reported one so, 21 mm
// and 161 degrees off, its wide end through the floor.
TEST(Pipeline, FindsTowerBobbinsStandingAndLyingNoneEndForEnd) {
  const auto c = station();
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  constexpr int kTower = 1;
  ASSERT_EQ(c.parts[kTower].name, "tower_bobbin");
  int standing = 0;
  for (uint64_t scene : {0, 1, 3, 5, 15}) {
    auto r = perceiveBin(cell, *pipeline.value(), c, "separated", kTower, 1000 + scene, scene + 1);
    ASSERT_TRUE(r) << r.error().message;
    for (const auto& p : cell.parts())
      standing += p.in_bin && std::abs(p.base_T_part.linear().col(2).z()) > 0.9;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    EXPECT_EQ(m.found, cell.partsInBin()) << "scene " << scene;
    EXPECT_EQ(m.false_positives, 0) << "scene " << scene;
    EXPECT_LT(m.max_position_mm, 5.0);
  }
  EXPECT_GE(standing, 3);  // the case this is about
}

// A tower bobbin lying on the floor is seen by its upper flank, along which the points leave it
// free to slide and rise together; resting on the floor, its lowest point touches it and holds
// it. In these bins (as the benchmark's stacked bins 0 and 9) a tower slid 3.2-3.8 mm along its
// axis without the contact and 1.6-1.8 mm with it.
TEST(Pipeline, RestsALyingTowerOnTheFloor) {
  auto c = station();
  constexpr int kTower = 1;
  ASSERT_EQ(c.parts[kTower].name, "tower_bobbin");
  for (double contact_mm : {c.perception.floor_contact_mm, 0.0}) {
    c.perception.floor_contact_mm = contact_mm;
    auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
    ASSERT_TRUE(pipeline) << pipeline.error().message;
    for (uint64_t scene : {0, 9}) {
      sim::SimCell cell(c);
      auto r = perceiveBin(cell, *pipeline.value(), c, "stacked", kTower, 1000 + scene, scene + 1);
      ASSERT_TRUE(r) << r.error().message;
      const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
      if (contact_mm > 0)
        EXPECT_LT(m.max_position_mm, 2.0) << "scene " << scene;
      else
        EXPECT_GT(m.max_position_mm, 3.0) << "scene " << scene;  // without: what this is about
    }
  }
}

// A standing cheese bobbin's vertical guess, tipped over by the coarse stage's loose ICP, is kept as
// placed too. In these two bins (with mixed pixels repaired, which changes a few of their points)
// the tipped guess was all that was left of it, and the bobbin was missed.
TEST(Pipeline, KeepsAStandingGuessTheCoarseStageTipsOver) {
  auto c = station();
  c.perception.flying_pixel_mm = 10;
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  for (const auto& [scenario, scene] : {std::pair{"separated", 5}, std::pair{"stacked", 2}})
    expectEveryPartFound(c, *pipeline.value(), scenario, 0, scene);
}

// Two towers lying end to flank touch: one cluster, joined by a neck of a few points. Cut in two
// along its longest extent, each half held some of the other tower and a pose between them
// passed (bins 5 and 18: three false positives, two towers missed); split at the neck, each piece
// is one tower.
TEST(Pipeline, SplitsTouchingTowersAtTheNeckBetweenThem) {
  const auto c = station();
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  constexpr int kTower = 1;
  for (uint64_t scene : {5, 18}) expectEveryPartFound(c, *pipeline.value(), "stacked", kTower, scene);
}

// Cubes stacked side by side touch: their faces join into one cluster that no single pose
// explains (bins 6 and 14 lose two cubes each so). The cluster is split and each half
// registered; every cube at least half visible is found, and nothing between two of them.
TEST(Pipeline, SplitsTouchingCubesIntoOnePartEach) {
  const auto c = station();
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  constexpr int kCube = 2;
  ASSERT_EQ(c.parts[kCube].name, "cube_block");
  for (uint64_t scene : {6, 14}) {
    sim::SimCell cell(c);  // as the benchmark: a fresh cell per bin
    auto r = perceiveBin(cell, *pipeline.value(), c, "stacked", kCube, 1000 + scene, scene + 1);
    ASSERT_TRUE(r) << r.error().message;
    int visible = 0;
    for (const auto& p : cell.parts()) visible += p.in_bin && p.visible_fraction >= 0.5;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    EXPECT_GE(m.found, visible) << "scene " << scene;
    EXPECT_EQ(m.false_positives, 0) << "scene " << scene;
  }
}

// The first `bins` separated bins of cube blocks through a pipeline made from c, one cell as
// they follow each other; each result with its cell.
void perceiveSeparatedBlocks(const StationConfig& c, uint64_t bins,
                             const std::function<void(const PerceptionResult&, const sim::SimCell&, uint64_t)>& each) {
  constexpr int kCube = 2;
  ASSERT_EQ(c.parts[kCube].name, "cube_block");
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  sim::SimCell cell(c);
  for (uint64_t scene = 0; scene < bins; ++scene) {
    auto r = perceiveBin(cell, *pipeline.value(), c, "separated", kCube, 1000 + scene, scene + 1);
    ASSERT_TRUE(r) << r.error().message;
    each(r.value(), cell, scene);
  }
}

// A block seen by its top is held sideways by registration only through the points its outline
// throws past the model's edges, unlike at its two edges: it came out about 0.8 mm towards the
// camera. Its top's outline fitted to the depth image takes that away.
TEST(Pipeline, FitsABlocksTopToItsOutlineInTheImage) {
  auto c = station();
  const auto meanError = [&](bool face_fit) {
    c.perception.face_fit = face_fit;
    Match all;
    perceiveSeparatedBlocks(c, 3, [&](const PerceptionResult& r, const sim::SimCell& cell, uint64_t scene) {
      const Match m = compare(r, cell.parts(), c.camera.base_T_camera);
      EXPECT_EQ(m.found, cell.partsInBin()) << "bin " << scene;
      EXPECT_EQ(m.false_positives, 0) << "bin " << scene;
      all.found += m.found, all.sum_position_mm += m.sum_position_mm;
    });
    return all.sum_position_mm / std::max(1, all.found);
  };
  const double fitted = meanError(true), registered = meanError(false);
  EXPECT_LT(fitted, 0.9);
  EXPECT_LT(fitted, registered - 0.25) << "registration alone: " << registered << " mm";
}

// A block on the bin floor lies flat on it: registration and the face fit leave it tipped (0.44
// deg mean in these two bins), the floor's plane holds it (0.03 deg).
TEST(Pipeline, LaysBlocksOnTheFloorFlat) {
  auto c = station();
  const auto meanTilt = [&](double floor_rest_mm) {
    c.perception.floor_rest_mm = floor_rest_mm;
    double sum = 0;
    int n = 0;
    perceiveSeparatedBlocks(c, 2, [&](const PerceptionResult& r, const sim::SimCell& cell, uint64_t scene) {
      EXPECT_EQ(compare(r, cell.parts(), c.camera.base_T_camera).found, cell.partsInBin()) << "bin " << scene;
      for (const auto& o : r.objects) {
        // The block's axis nearest the vertical, either way round: the bin floor is level.
        const Eigen::Matrix3d axes = (c.camera.base_T_camera * o.camera_T_part).linear();
        double tilt = 180;
        for (int k = 0; k < 3; ++k)
          tilt = std::min({tilt, angleBetweenDeg(axes.col(k), Eigen::Vector3d::UnitZ()),
                           angleBetweenDeg(-axes.col(k), Eigen::Vector3d::UnitZ())});
        sum += tilt, ++n;
      }
    });
    return sum / std::max(1, n);
  };
  const double laid = meanTilt(2.0), found = meanTilt(0.0);
  EXPECT_LT(laid, 0.15);
  EXPECT_GT(found, 0.25);
}

// Segmentation on the depth image's pixel grid: the same bins, each cluster filtered on its own.
// Faster than the kd-tree's clustering; a part splits where its pixels drop out (a cylinder's
// grazing flank), so it finds most of the parts rather than all, and nothing that is not there.
TEST(Pipeline, OrganizedSegmentationFindsSeparatedBobbinsWithoutFalsePositives) {
  auto c = station();
  c.perception.segmentation = Segmentation::kOrganized;
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  int found = 0, in_bin = 0;
  for (uint64_t seed : {1, 2}) {
    auto r = perceiveSeparated(cell, *pipeline.value(), c, seed);
    ASSERT_TRUE(r) << r.error().message;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    found += m.found;
    in_bin += cell.partsInBin();
    EXPECT_EQ(m.false_positives, 0) << "seed " << seed;
    EXPECT_LT(m.max_position_mm, 3.0);
    EXPECT_LT(r->timing_ms.at("clustering"), r->timing_ms.at("total"));
  }
  EXPECT_GE(found, in_bin * 6 / 10) << found << " of " << in_bin;
}

// The sorting cell's method through the station's configuration. On these smooth, rotationally
// symmetric bobbins SHOT correspondences rarely agree (with the defaults it finds none of the 9;
// the milk carton test in feature_recognition_test.cpp is where it works), so this asserts the
// wiring and the verification: every stage timed, nothing reported that is not there, a reason
// when empty.
TEST(Pipeline, SortingCellMethodRunsFromTheConfigurationWithoutFalsePositives) {
  auto c = station();
  c.perception.method = RecognitionMethod::kFeatures;
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  for (uint64_t seed : {1, 2}) {
    auto r = perceiveSeparated(cell, *pipeline.value(), c, seed);
    ASSERT_TRUE(r) << r.error().message;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    std::printf("seed %lu: %d of %d found, %d false, max %.2f mm / %.2f deg, %.0f ms (keypoints %.0f, descriptors %.0f, "
                "grouping %.0f, refinement %.0f)\n",
                static_cast<unsigned long>(seed), m.found, cell.partsInBin(), m.false_positives, m.max_position_mm,
                m.max_axis_deg, r->timing_ms.at("total"), r->timing_ms.at("keypoints"), r->timing_ms.at("descriptors"),
                r->timing_ms.at("grouping"), r->timing_ms.at("refinement"));
    EXPECT_EQ(m.false_positives, 0) << "seed " << seed;
    if (m.found) {
      EXPECT_LT(m.max_position_mm, 3.0);
      EXPECT_LT(m.max_axis_deg, 2.0);
    } else {
      EXPECT_FALSE(r->reason.empty());
    }
    for (const char* stage : {"keypoints", "descriptors", "matching", "grouping", "refinement", "verification"})
      EXPECT_TRUE(r->timing_ms.count(stage)) << stage;
  }
}

TEST(Pipeline, EmptyBinGivesAnEmptyResultWithAReason) {
  const auto c = station();
  sim::SimCell cell(c);
  cell.generate(Scenario::kSeparated, 0, 0, 1);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline);
  const auto frame = cell.render(true, 1);
  DepthFrame f;
  f.intrinsics = c.camera.intrinsics;
  f.depth = frame.depth;
  auto r = pipeline.value()->perceive(f, c.camera.base_T_camera, 0);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->objects.empty());
  EXPECT_TRUE(r->grasps.empty());
  EXPECT_FALSE(r->reason.empty());
  EXPECT_EQ(r->contents, BinContents::kEmpty) << r->occupied_area_mm2 << " mm2 occupied";
  EXPECT_LT(r->occupied_area_mm2, c.bin.empty_area_mm2);
}

StationConfig heap() {
  auto c = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/heap.yaml");
  EXPECT_TRUE(c) << c.error().message;
  return c.value();
}

Expected<PerceptionResult> perceiveScene(sim::SimCell& cell, Pipeline& pipeline, const StationConfig& c, int part,
                                         uint64_t frame_seed) {
  const auto frame = cell.render(true, frame_seed);
  DepthFrame f;
  f.intrinsics = c.camera.intrinsics;
  f.depth = frame.depth;
  return pipeline.perceive(f, c.camera.base_T_camera, part);
}

// The cell's frame (noise seed frame_seed) as the organized cloud perception builds from it.
Expected<CloudResult> renderedCloud(sim::SimCell& cell, const StationConfig& c, uint64_t frame_seed, DepthFrame& f) {
  const auto frame = cell.render(true, frame_seed);
  f.intrinsics = c.camera.intrinsics;
  f.depth = frame.depth;
  return cloudFromDepth(f, {});
}

// A heap that hides the floor: the bin's floor is the configured one, never looked for, so the
// heap is seen as contents and its parts are found (a floor fit found nothing here, and the bin
// was reported empty).
TEST(Pipeline, AHeapThatHidesTheFloorIsContentsWithPartsFound) {
  const auto c = heap();
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  for (uint64_t seed : {11, 12}) {
    const auto report = cell.generate(Scenario::kPile, c.sim.part_count, c.sim.part_index, seed);
    ASSERT_GE(report.layers, 3);
    auto r = perceiveScene(cell, *pipeline.value(), c, c.sim.part_index, seed);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->contents, BinContents::kOccupied) << "seed " << seed;
    EXPECT_GT(r->heap_height_mm, 150) << "seed " << seed;
    EXPECT_GT(r->occupied_area_mm2, 0.5 * c.bin.inner_size_mm[0] * c.bin.inner_size_mm[1]) << "seed " << seed;
    const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
    EXPECT_GE(m.found, 5) << "seed " << seed;
    EXPECT_FALSE(r->grasps.empty()) << "seed " << seed << ": " << r->reason;
  }
}

// Touching parts in a heap come as one cluster: the points that the parts found in it do not
// explain are clustered and tried again (explaining away), and a lying bobbin whose pose the image
// contradicts at one end is tried slid along its axis. Over three heaps of 20 cheese bobbins each
// finds parts the step before missed, and neither adds a false positive.
TEST(Pipeline, ExplainingAwayAndAxialSlidesFindMoreOfAHeap) {
  const auto c = heap();
  constexpr int kCheese = 1;  // heap.yaml's parts
  const PipelineOptions defaults = pipelineOptionsFrom(c);
  struct Variant {
    int rounds;
    double slide_mm;
    std::unique_ptr<Pipeline> pipeline;
    Match total;
  };
  std::vector<Variant> variants;
  for (const auto& [rounds, slide] : {std::pair{0, 0.0}, std::pair{defaults.explain_rounds, 0.0},
                                      std::pair{defaults.explain_rounds, defaults.axial_slide_mm}}) {
    PipelineOptions o = defaults;
    o.explain_rounds = rounds;
    o.axial_slide_mm = slide;
    auto pipeline = Pipeline::create(o, c.parts);
    ASSERT_TRUE(pipeline) << pipeline.error().message;
    variants.push_back({rounds, slide, std::move(pipeline.value()), {}});
  }
  sim::SimCell cell(c);
  for (uint64_t seed : {7000, 7001, 7002}) {
    cell.generate(Scenario::kPile, c.sim.part_count, kCheese, seed);
    for (auto& v : variants) {
      auto r = perceiveScene(cell, *v.pipeline, c, kCheese, seed);
      ASSERT_TRUE(r) << r.error().message;
      const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
      v.total.found += m.found;
      v.total.false_positives += m.false_positives;
      v.total.max_position_mm = std::max(v.total.max_position_mm, m.max_position_mm);
    }
  }
  const Match &plain = variants[0].total, &explained = variants[1].total, &slid = variants[2].total;
  std::printf("found (false positives): plain %d (%d), explaining away %d (%d), and axial slides %d (%d)\n",
              plain.found, plain.false_positives, explained.found, explained.false_positives, slid.found,
              slid.false_positives);
  EXPECT_GT(explained.found, plain.found);
  EXPECT_GT(slid.found, explained.found);
  EXPECT_LE(explained.false_positives, plain.false_positives);
  EXPECT_LE(slid.false_positives, plain.false_positives);
  EXPECT_LE(slid.max_position_mm, 5.0);
}

// In a heap a parallel gripper's fingers find little room between touching bobbins; heap.yaml's
// suction pad needs only a part's top free. Over three heaps the pad has a grasp in each, more
// grasps than the fingers in all, and the first grasp of each heap (the pad's or its mandrel's),
// closed in the simulated cell, holds its part.
TEST(Pipeline, ASuctionPadFindsGraspsInAHeapThatHold) {
  const auto suction = heap();
  ASSERT_EQ(suction.gripper.kind, GripperKind::kSuction);
  StationConfig parallel = suction;
  parallel.gripper.kind = GripperKind::kParallel;
  auto pad = Pipeline::create(pipelineOptionsFrom(suction), suction.parts);
  auto fingers = Pipeline::create(pipelineOptionsFrom(parallel), parallel.parts);
  ASSERT_TRUE(pad && fingers);
  sim::SimCell cell(suction);
  size_t pad_grasps = 0, finger_grasps = 0;
  for (uint64_t seed : {1, 2, 3}) {
    cell.generate(Scenario::kPile, suction.sim.part_count, suction.sim.part_index, seed);
    auto by_pad = perceiveScene(cell, *pad.value(), suction, suction.sim.part_index, seed);
    auto by_fingers = perceiveScene(cell, *fingers.value(), parallel, parallel.sim.part_index, seed);
    ASSERT_TRUE(by_pad && by_fingers);
    pad_grasps += by_pad->grasps.size();
    finger_grasps += by_fingers->grasps.size();
    ASSERT_FALSE(by_pad->grasps.empty()) << "seed " << seed << ": " << by_pad->reason;
    const sim::GraspReport r = cell.close(by_pad->grasps[0].base_T_grasp, suction.cycle.approach_mm);
    EXPECT_EQ(r.outcome, sim::GraspOutcome::kHolding) << "seed " << seed << ": " << sim::name(r.outcome) << " " << r.detail;
  }
  EXPECT_GT(pad_grasps, finger_grasps);
}

// Cheese bobbins standing on their ends show no flank for the pad, only the mouths of their core
// tubes. heap.yaml's tool carries a mandrel on the pad's axis: each standing bobbin gets a tube
// grasp, and the first, closed in the simulated cell, holds it. Without the mandrel none is
// graspable.
TEST(Pipeline, BobbinsStandingOnTheirEndsAreTakenByTheirCoreTubes) {
  auto c = heap();
  ASSERT_GT(c.gripper.mandrel_diameter_mm, 0);
  constexpr int kCheese = 1;
  ASSERT_EQ(c.parts[kCheese].name, "cheese_bobbin");
  std::vector<sim::SimPart> standing;
  for (const Eigen::Vector3d& at : {Eigen::Vector3d(-150, -90, 0), Eigen::Vector3d(20, 100, 0), Eigen::Vector3d(170, -40, 0)}) {
    sim::SimPart p;
    p.type = kCheese;
    p.base_T_part = c.bin.base_T_bin * Pose(Eigen::Translation3d(at + Eigen::Vector3d(0, 0, 80.5)));
    standing.push_back(p);
  }
  sim::SimCell cell(c);
  cell.setParts(standing);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline);
  auto r = perceiveScene(cell, *pipeline.value(), c, kCheese, 5);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->objects.size(), 3u) << r->reason;
  std::set<int> with_tube;
  for (const auto& g : r->grasps)
    if (g.name.rfind("tube_", 0) == 0) with_tube.insert(g.object);
  EXPECT_EQ(with_tube.size(), 3u);
  ASSERT_FALSE(r->grasps.empty());
  const sim::GraspReport held = cell.close(r->grasps[0].base_T_grasp, c.cycle.approach_mm);
  EXPECT_EQ(held.outcome, sim::GraspOutcome::kHolding) << sim::name(held.outcome) << " " << held.detail;

  c.gripper.mandrel_diameter_mm = 0;
  sim::SimCell bare(c);
  bare.setParts(standing);
  auto without = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(without);
  r = perceiveScene(bare, *without.value(), c, kCheese, 5);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->objects.size(), 3u) << r->reason;
  EXPECT_TRUE(r->grasps.empty());
}

// One part is contents, whatever recognition makes of it: with a recipe that cannot match it
// (a cube recognized as a cheese bobbin), the bin is occupied, not empty.
TEST(Pipeline, OnePartUnrecognizedIsStillContents) {
  const auto c = station();
  sim::SimCell cell(c);
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline);
  constexpr int kCube = 2, kCheese = 0;
  cell.generate(Scenario::kSeparated, 1, kCube, 3);
  auto r = perceiveScene(cell, *pipeline.value(), c, kCheese, 3);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->objects.empty());
  EXPECT_EQ(r->contents, BinContents::kOccupied);
  EXPECT_NEAR(r->heap_height_mm, 50, 5);
  // Seen from above a 50 mm cube covers 2500 mm2, and its sides a little more.
  EXPECT_GT(r->occupied_area_mm2, 2000);
  EXPECT_LT(r->occupied_area_mm2, 6000);
}

// The configured floor refined from the depths near it, for a calibration that is off: the bin
// said to stand 8 mm higher and tilted half a degree is found where it is.
TEST(BinFloor, RefinesAFloorTheCalibrationMisplaces) {
  const auto c = station();
  sim::SimCell cell(c);
  cell.generate(Scenario::kSeparated, 0, 0, 1);
  DepthFrame f;
  auto cloud = renderedCloud(cell, c, 1, f);
  ASSERT_TRUE(cloud);
  const Pose camera_T_bin = c.camera.base_T_camera.inverse() * c.bin.base_T_bin;
  FloorOptions o;
  o.camera_T_bin = c.camera.base_T_camera.inverse() * c.bin.base_T_bin *
                   poseFromXyzRpyDeg({0, 0, 8}, {0.5, 0, 0});
  o.search_mm = 15;
  const FloorResult r = binFloor(*cloud->cloud, o);
  ASSERT_TRUE(r.refined);
  const Eigen::Vector4d truth = binFloorPlane(camera_T_bin);
  EXPECT_NEAR(r.coefficients.head<3>().dot(camera_T_bin.translation()) + r.coefficients[3], 0, 1.0);
  EXPECT_LT(angleBetweenDeg(r.coefficients.head<3>(), truth.head<3>()), 0.2);
  // Off: the configured floor as it is.
  o.search_mm = 0;
  const FloorResult off = binFloor(*cloud->cloud, o);
  EXPECT_FALSE(off.refined);
  EXPECT_TRUE(off.coefficients.isApprox(binFloorPlane(o.camera_T_bin)));
}

TEST(Pipeline, BadInputIsAnError) {
  const auto c = station();
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline);
  DepthFrame f;
  f.intrinsics = c.camera.intrinsics;
  f.depth.assign(10, 0);  // wrong size
  auto r = pipeline.value()->perceive(f, c.camera.base_T_camera, 0);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("512x424"), std::string::npos) << r.error().message;
  f.depth.assign(512 * 424, 0);
  EXPECT_FALSE(pipeline.value()->perceive(f, c.camera.base_T_camera, 7));
  // No depth at all inside the configured bin: the camera cannot see it, which is not "empty".
  auto blind = pipeline.value()->perceive(f, c.camera.base_T_camera, 0);
  ASSERT_FALSE(blind);
  EXPECT_NE(blind.error().message.find("no depth data inside the configured bin"), std::string::npos)
      << blind.error().message;
}

// The height map on a synthetic cloud, camera 1 m above the bin floor looking down: a 40 x 40 mm
// block 15 mm high covers its area; points lower than empty_height_mm, outside the map and
// without data do not count.
TEST(BinOccupancy, CoversWhatStandsAboveTheFloor) {
  const Pose camera_T_bin = poseFromXyzRpyDeg({0, 0, 1000}, {180, 0, 0});
  Cloud cloud;
  const auto add = [&](double x, double y, double z_above_floor) {  // bin frame
    const Eigen::Vector3d c = camera_T_bin * Eigen::Vector3d(x, y, z_above_floor);
    Point p;
    p.getVector3fMap() = c.cast<float>();
    cloud.push_back(p);
  };
  for (double x = -200; x < 200; x += 2)
    for (double y = -150; y < 150; y += 2) {
      const bool block = x >= 0 && x < 40 && y >= 0 && y < 40;
      add(x, y, block ? 15.0 : ((static_cast<int>(x + y) % 3) - 1) * 2.0);  // floor with +-2 mm noise
    }
  for (double x = 300; x < 340; x += 2) add(x, 0, 50);  // beyond the map
  Point nan;
  nan.x = nan.y = nan.z = std::numeric_limits<float>::quiet_NaN();
  cloud.push_back(nan);
  OccupancyOptions o;
  o.camera_T_bin = camera_T_bin;
  o.half_size_mm = {250, 200};
  o.min_height_mm = 10;
  o.cell_mm = 5;
  const OccupancyResult r = binOccupancy(cloud, binFloorPlane(camera_T_bin), o);
  EXPECT_NEAR(r.occupied_area_mm2, 1600, 300);
  EXPECT_NEAR(r.max_height_mm, 15, 0.01);
  o.min_height_mm = 20;  // the block is lower than that
  EXPECT_EQ(binOccupancy(cloud, binFloorPlane(camera_T_bin), o).occupied_cells, 0);
}

// Two block tops side by side at the same height, a one-pixel gap between them at a depth mixed
// between the tops and the floor: two surfaces, the gap and the floor on none. With no gap the
// tops are one surface.
TEST(SmoothSurfaces, AGapOfMixedPixelsPartsTwoTopsAtOneHeight) {
  const auto image = [](bool gap) {
    Cloud c(60, 40);
    for (int v = 0; v < 40; ++v)
      for (int u = 0; u < 60; ++u) {
        const bool top = v >= 10 && v < 30 && u >= 8 && u < 52;
        float z = top ? 950.0f + static_cast<float>((u + v) % 3) : 1000.0f;  // the tops +-1 mm
        if (gap && top && u == 30) z = 968.0f;  // a pixel half on a top, half on the floor
        c.at(u, v).getVector3fMap() = Eigen::Vector3f((u - 30) * 2.7f, (v - 20) * 2.7f, z);
      }
    return c;
  };
  const Eigen::Vector4d floor(0, 0, -1, 1000);  // z = 1000, its normal towards the camera
  const SurfaceLabels two = smoothSurfaces(image(true), floor, 5.0, 6.0);
  EXPECT_EQ(two.count, 2);
  EXPECT_NE(two.at(15, 20), two.at(45, 20));
  EXPECT_GT(two.at(15, 20), 0);
  EXPECT_GT(two.at(45, 20), 0);
  EXPECT_EQ(two.at(30, 20), 0);  // the gap
  EXPECT_EQ(two.at(2, 2), 0);    // the floor
  const SurfaceLabels one = smoothSurfaces(image(false), floor, 5.0, 6.0);
  EXPECT_EQ(one.count, 1);
  EXPECT_EQ(one.at(15, 20), one.at(45, 20));
}

// Cubes flat on the floor a few millimetres apart come as one cluster. Split by the smooth
// surfaces of the image and by the area they cover, over three heaps of 30 cubes many more are
// found than split in two, and few poses 10 mm or more from every cube.
TEST(Pipeline, BlocksSideBySideAreSplitOneEach) {
  const auto c = heap();
  constexpr int kCube = 2;  // heap.yaml's parts
  ASSERT_EQ(c.parts[kCube].name, "cube_block");
  PipelineOptions halves = pipelineOptionsFrom(c);
  halves.split_blocks = false;
  auto split = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  auto in_two = Pipeline::create(halves, c.parts);
  ASSERT_TRUE(split && in_two);
  Match by_count, by_halves;
  int visible = 0;
  sim::SimCell cell(c);
  for (uint64_t seed : {7000, 7001, 7002}) {
    cell.generate(Scenario::kPile, 30, kCube, seed);
    cell.computeVisibility();
    for (const auto& p : cell.parts()) visible += p.in_bin && p.visible_fraction >= 0.5;
    for (auto [pipeline, total] : {std::pair{split.value().get(), &by_count}, std::pair{in_two.value().get(), &by_halves}}) {
      auto r = perceiveScene(cell, *pipeline, c, kCube, seed);
      ASSERT_TRUE(r) << r.error().message;
      const Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
      total->found += m.found;
      total->false_positives += m.false_positives;
    }
  }
  std::printf("of %d cubes at least half visible: split by count %d found (%d false positives), in two %d (%d)\n", visible,
              by_count.found, by_count.false_positives, by_halves.found, by_halves.false_positives);
  EXPECT_GE(by_count.found, by_halves.found + visible / 5);
  EXPECT_GE(by_count.found, visible * 8 / 10);
  EXPECT_LE(by_count.false_positives, 6);
}

// What a bin is left with as it empties: tower bobbins lying on the floor side by side, head to
// foot, all but touching along their flanks (0.5-4 mm apart), come as one cluster with no necks. Split
// by how many outlines of a lying tower the area it covers holds, each is found; split in two,
// not one of them.
TEST(Pipeline, BobbinsLyingSideBySideAreSplitOneEach) {
  const auto c = heap();
  constexpr int kTower = 0;
  ASSERT_EQ(c.parts[kTower].name, "tower_bobbin");
  const auto mesh = loadMesh(c.parts[kTower].mesh_path);
  ASSERT_TRUE(mesh) << mesh.error().message;
  const auto samples = sampleSurface(mesh.value(), 2.0);
  // Lying on its flank: the axis along the bin's x (wide end first or last), tilted by the taper
  // so that a line of the flank lies along the floor, lowered onto it.
  const auto lying = [&](double y, bool wide_first) {
    const double taper = std::atan2(55.0 - 32.0, 150.0);
    Pose bin_T_part(Eigen::AngleAxisd(wide_first ? M_PI : 0.0, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(M_PI / 2 + taper, Eigen::Vector3d::UnitY()));
    bin_T_part.translation() = Eigen::Vector3d(20, y, 0);
    double lowest = 1e9;
    for (const auto& q : samples.points) lowest = std::min(lowest, (bin_T_part * q.cast<double>()).z());
    bin_T_part.translation().z() = 0.5 - lowest;
    sim::SimPart p;
    p.type = kTower;
    p.base_T_part = c.bin.base_T_bin * bin_T_part;
    return p;
  };
  sim::SimCell cell(c);
  cell.setParts({lying(-87.5, true), lying(0, false), lying(87.5, true)});
  PipelineOptions halves = pipelineOptionsFrom(c);
  halves.split_lying = false;
  auto split = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  auto in_two = Pipeline::create(halves, c.parts);
  ASSERT_TRUE(split && in_two);
  auto r = perceiveScene(cell, *split.value(), c, kTower, 3);
  ASSERT_TRUE(r) << r.error().message;
  Match m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
  EXPECT_EQ(m.found, 3) << r->reason;
  EXPECT_EQ(m.false_positives, 0);
  EXPECT_LE(m.max_position_mm, 3.0);
  EXPECT_LE(m.max_axis_deg, 2.0);
  r = perceiveScene(cell, *in_two.value(), c, kTower, 3);
  ASSERT_TRUE(r) << r.error().message;
  m = compare(r.value(), cell.parts(), c.camera.base_T_camera);
  EXPECT_EQ(m.found, 0);
}

// The free-space check on a rendered bobbin: its true pose is not contradicted; slid along its
// axis or across, the camera sees the floor where the pose puts the part.
TEST(FreeSpace, TheTruePosePassesAndASlidOneDoesNot) {
  const auto c = station();
  sim::SimCell cell(c);
  cell.generate(Scenario::kSeparated, 1, 0, 4);
  ASSERT_EQ(cell.partsInBin(), 1);
  DepthFrame f;
  auto cloud = renderedCloud(cell, c, 4, f);
  ASSERT_TRUE(cloud);
  auto model = buildPartModel(c.parts[0], 3.0);
  ASSERT_TRUE(model) << model.error().message;
  const Pose camera_T_part = c.camera.base_T_camera.inverse() * cell.parts()[0].base_T_part;
  const FreeSpaceOptions o;
  const FreeSpaceResult truth = freeSpaceCheck(model.value(), camera_T_part, *cloud->cloud, f.intrinsics, o);
  EXPECT_GT(truth.facing, 500u);
  EXPECT_LT(truth.violation(), 0.005);
  EXPECT_GT(truth.supported, truth.facing / 3);  // elsewhere a neighbouring pixel sees nearer
  for (const Eigen::Vector3d& shift : {Eigen::Vector3d(0, 0, 25), Eigen::Vector3d(30, 0, 0)}) {
    Pose slid = camera_T_part;
    slid.translation() += camera_T_part.linear() * shift;
    const FreeSpaceResult r = freeSpaceCheck(model.value(), slid, *cloud->cloud, f.intrinsics, o);
    EXPECT_GT(r.violation(), c.perception.max_free_space_violation) << "shifted " << shift.transpose() << " mm";
  }
  // A frame of another size is no evidence at all.
  Cloud small;
  small.width = 2, small.height = 2;
  small.points.resize(4);
  EXPECT_EQ(freeSpaceCheck(model.value(), camera_T_part, small, f.intrinsics, o).facing, 0u);
}

// A bobbin with another lying across it: the lower one is covered, and not grasped; the upper one
// is not covered, and is.
TEST(FreeSpace, APartUnderAnotherIsCoveredAndNotGrasped) {
  const auto c = station();
  sim::SimCell cell(c);
  const auto lying = [&](double yaw_deg, double z) {
    sim::SimPart p;
    p.type = 0;
    p.base_T_part = c.bin.base_T_bin * poseFromXyzRpyDeg({0, 0, z}, {90, 0, yaw_deg});
    return p;
  };
  cell.setParts({lying(0, 60.5), lying(90, 181.5)});
  DepthFrame f;
  auto cloud = renderedCloud(cell, c, 2, f);
  ASSERT_TRUE(cloud);
  auto model = buildPartModel(c.parts[0], 3.0);
  ASSERT_TRUE(model) << model.error().message;
  const auto parts = cell.parts();
  ASSERT_EQ(parts.size(), 2u);
  std::vector<PerceivedPart> found(2);
  for (size_t i = 0; i < 2; ++i) {
    found[i].camera_T_part = c.camera.base_T_camera.inverse() * parts[i].base_T_part;
    found[i].symmetric = true;
    found[i].covered = freeSpaceCheck(model.value(), found[i].camera_T_part, *cloud->cloud, f.intrinsics, {}).covered();
  }
  EXPECT_GT(found[0].covered, 0.1);
  EXPECT_LT(found[1].covered, c.perception.max_covered);
  GraspOptions go;
  go.max_covered = c.perception.max_covered;
  const GraspResult g = selectGrasps(found, model.value(), *cloud->cloud, c.camera.base_T_camera, go);
  EXPECT_EQ(g.rejected_covered, 1);
  ASSERT_FALSE(g.grasps.empty());
  for (const auto& grasp : g.grasps) EXPECT_EQ(grasp.object, 1);
}

// A bobbin left standing near a corner of the bin, 60 mm from the walls, the last of a bin (what the 10,000-pick soak ended
// bins with): seen obliquely, the pose a pixel off puts its own rim over its flank, which is the
// part hiding itself, not a part lying on it. It is found, not covered, and grasped.
TEST(FreeSpace, ABobbinStandingInACornerIsNotUnderAnother) {
  const auto c = station();
  auto pipeline = Pipeline::create(pipelineOptionsFrom(c), c.parts);
  ASSERT_TRUE(pipeline) << pipeline.error().message;
  auto mesh = loadMesh(c.parts[0].mesh_path);
  ASSERT_TRUE(mesh) << mesh.error().message;
  const double radius = std::max(mesh->maxCorner().x(), mesh->maxCorner().y());
  const double half_x = c.bin.inner_size_mm[0] / 2, half_y = c.bin.inner_size_mm[1] / 2;
  int corners = 0;
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1), Eigen::Vector2d(1, -1),
                                       Eigen::Vector2d(-1, -1)}) {
    sim::SimCell cell(c);
    sim::SimPart p;
    p.type = 0;
    p.base_T_part = c.bin.base_T_bin * poseFromXyzRpyDeg({corner.x() * (half_x - radius - 60), corner.y() * (half_y - radius - 60),
                                                          -mesh->minCorner().z() + 0.5},
                                                         {0, 0, 0});
    cell.setParts({p});
    cell.computeVisibility();
    const auto frame = cell.render(true, 7 + static_cast<uint64_t>(corners));
    DepthFrame f;
    f.intrinsics = c.camera.intrinsics;
    f.depth = frame.depth;
    auto r = pipeline.value()->perceive(f, c.camera.base_T_camera, 0);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_EQ(r->objects.size(), 1u) << "corner " << corner.transpose();
    EXPECT_LT(r->objects[0].covered, c.perception.max_covered) << "corner " << corner.transpose();
    EXPECT_FALSE(r->grasps.empty()) << "corner " << corner.transpose() << ": " << r->reason;
    ++corners;
  }
  EXPECT_EQ(corners, 4);
}

}  // namespace
}  // namespace picker::perception
