// Registration's building blocks: the nearest-point grid against an exact kd-tree search, and ICP
// recovering a known displacement of a part seen from one side; grasps rejected by the scene.
#include <gtest/gtest.h>
#include <pcl/common/io.h>
#include <pcl/common/centroid.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <random>

#include "core/config.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {
namespace {

PartModel shippedModel(size_t part) {  // 0 cheese bobbin, 1 tower bobbin, 2 cube
  auto c = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  EXPECT_TRUE(c) << c.error().message;
  auto m = buildPartModel(c->parts.at(part), 3.0);
  EXPECT_TRUE(m) << m.error().message;
  return std::move(m.value());
}
PartModel towerModel() { return shippedModel(1); }

TEST(PartModel, KnowsACylinderFromACone) {
  EXPECT_TRUE(shippedModel(0).end_symmetric);   // the cheese bobbin
  EXPECT_FALSE(shippedModel(1).end_symmetric);  // the tower bobbin tapers
  EXPECT_FALSE(shippedModel(2).end_symmetric);  // the cube has no symmetry axis configured
}

TEST(PartModel, SamplesItsMeshTwiceAsDenselyForTheTightStage) {
  const PartModel model = towerModel();
  ASSERT_TRUE(model.dense && model.dense_grid);
  const double ratio = static_cast<double>(model.dense->size()) / static_cast<double>(model.points->size());
  EXPECT_NEAR(ratio, 4.0, 0.2);  // half the spacing over the same area
  // The dense samples lie on the surface the 3 mm samples describe: near them on average, and
  // none farther than the widest gap between 3 mm samples.
  double sum = 0, worst = 0;
  for (const auto& p : model.dense->points) {
    const int i = model.grid->lookup(p.getVector3fMap(), true);
    ASSERT_GE(i, 0);
    const double d = (model.grid->points[static_cast<size_t>(i)] - p.getVector3fMap()).norm();
    sum += d, worst = std::max(worst, d);
  }
  EXPECT_LT(sum / static_cast<double>(model.dense->size()), 1.5);
  EXPECT_LT(worst, 6.0);
  EXPECT_EQ(model.dense_grid->points.size(), model.dense->size());
}

TEST(Registration, TriesACylinderOneWayRoundAndFindsIt) {
  PartModel model = shippedModel(0);
  Pose camera_T_part = Pose::Identity();
  camera_T_part.linear() = Eigen::AngleAxisd(1.3, Eigen::Vector3d(0.2, 1, 0).normalized()).toRotationMatrix();
  camera_T_part.translation() = Eigen::Vector3d(-60, 30, 880);
  const Cloud::Ptr cluster = visibleSide(model, camera_T_part);
  const RegistrationResult one_way = registerCluster(*cluster, model, {});
  model.end_symmetric = false;
  const RegistrationResult both_ways = registerCluster(*cluster, model, {});
  EXPECT_LT(one_way.hypotheses, both_ways.hypotheses);
  for (const auto* r : {&one_way, &both_ways}) {
    EXPECT_TRUE(r->converged);
    EXPECT_LT((r->camera_T_part.translation() - camera_T_part.translation()).norm(), 0.3);
    const double cos = std::abs(r->camera_T_part.linear().col(2).dot(camera_T_part.linear().col(2)));
    EXPECT_GT(cos, std::cos(0.3 * M_PI / 180));
  }
}

TEST(NearestPointGrid, AgreesWithAnExactSearchNearTheSurface) {
  const PartModel model = towerModel();
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud(*model.points, *xyz);
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(xyz);
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> pick(0, model.points->size() - 1);
  std::normal_distribution<float> offset(0.f, 4.f);
  int exact = 0, near_and_inexact = 0, worse_by_more_than_a_mm = 0;
  float worst = 0, worst_near = 0;
  constexpr int kQueries = 20000;
  for (int k = 0; k < kQueries; ++k) {
    const Eigen::Vector3f q = model.points->points[pick(rng)].getVector3fMap() +
                              Eigen::Vector3f(offset(rng), offset(rng), offset(rng));
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    ASSERT_EQ(tree.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, idx, d2), 1);
    const int g = model.grid->lookup(q);
    ASSERT_GE(g, 0) << "a point " << std::sqrt(d2[0]) << " mm from the model is outside the grid";
    const float dg = (model.grid->points[static_cast<size_t>(g)] - q).norm();
    exact += dg <= std::sqrt(d2[0]) + 1e-4f;
    // Within 6 mm of the surface (the fine stages' pairings) the grid is all but exact; farther
    // out, where only the coarse stage looks, it may pick a neighbour of the nearest point.
    if (std::sqrt(d2[0]) < 6.f) worst_near = std::max(worst_near, dg - std::sqrt(d2[0]));
    near_and_inexact += std::sqrt(d2[0]) < 6.f && dg > std::sqrt(d2[0]) + 0.05f;
    worse_by_more_than_a_mm += dg > std::sqrt(d2[0]) + 1.f;
    worst = std::max(worst, dg - std::sqrt(d2[0]));
  }
  EXPECT_GE(exact, kQueries * 95 / 100);
  EXPECT_LE(near_and_inexact, kQueries / 1000);
  EXPECT_LT(worst_near, 0.25f);
  EXPECT_EQ(worse_by_more_than_a_mm, 0) << "worst by " << worst << " mm";
}

TEST(NearestPointGrid, FarPointsHaveNoNeighbour) {
  const PartModel model = towerModel();
  EXPECT_EQ(model.grid->lookup(Eigen::Vector3f(0, 0, 1000)), -1);
  const Eigen::Vector3f out =
      model.centroid.cast<float>() + Eigen::Vector3f::UnitZ() * static_cast<float>(model.radius_mm + model.grid->margin_mm + 10);
  EXPECT_EQ(model.grid->lookup(out), -1);
}

// The visible side of the tower seen from the camera, registered from scratch: tilted near the
// image centre, and upside down at a bin corner (only its wide end and a sliver of its side seen).
struct Seen {
  const char* name;
  Eigen::Vector3d axis;
  double angle_rad;
  Eigen::Vector3d position_mm;
};
class Refinement : public ::testing::TestWithParam<std::tuple<bool, Seen>> {};

TEST_P(Refinement, FindsThePoseFromTheVisibleSideAlone) {
  const auto& [point_to_plane, seen] = GetParam();
  const PartModel model = towerModel();
  Pose camera_T_part = Pose::Identity();
  camera_T_part.linear() = Eigen::AngleAxisd(seen.angle_rad, seen.axis.normalized()).toRotationMatrix();
  camera_T_part.translation() = seen.position_mm;
  Cloud::Ptr cluster = visibleSide(model, camera_T_part);
  ASSERT_GT(cluster->size(), 300u);
  RegistrationOptions o;
  o.point_to_plane = point_to_plane;
  const RegistrationResult r = registerCluster(*cluster, model, o);
  ASSERT_TRUE(r.converged);
  EXPECT_GT(r.fitness, 0.95);
  // Symmetric part: the axis and the origin.
  EXPECT_LT((r.camera_T_part.translation() - camera_T_part.translation()).norm(), 0.3);
  EXPECT_LT(angleBetweenDeg(r.camera_T_part.linear().col(2), camera_T_part.linear().col(2)), 0.3);
}

// A pose that puts the part through the floor is not kept: the same tilted tower registers with
// its floor just under it, and comes back unconverged (nothing kept) with the floor 20 mm into it.
TEST(Registration, KeepsNoPoseThatSinksThePartIntoTheFloor) {
  const PartModel model = towerModel();
  Pose camera_T_part = Pose::Identity();
  camera_T_part.linear() = Eigen::AngleAxisd(1.2, Eigen::Vector3d(1, 0.3, 0).normalized()).toRotationMatrix();
  camera_T_part.translation() = Eigen::Vector3d(40, -20, 900);
  Cloud::Ptr cluster = visibleSide(model, camera_T_part);
  // The floor faces the camera (n.p + d > 0 on the camera's side), just below the part's lowest point.
  const Eigen::Vector3d n(0, 0, -1);
  double lowest = INFINITY;
  for (const auto& q : model.points->points)
    lowest = std::min(lowest, n.dot(camera_T_part * q.getVector3fMap().cast<double>()));
  RegistrationOptions o;
  o.floor = Eigen::Vector4d(n.x(), n.y(), n.z(), -lowest + 1.0);  // 1 mm under the part
  const RegistrationResult on = registerCluster(*cluster, model, o);
  EXPECT_TRUE(on.converged);
  EXPECT_LT((on.camera_T_part.translation() - camera_T_part.translation()).norm(), 0.3);
  o.floor = Eigen::Vector4d(n.x(), n.y(), n.z(), -lowest - 20.0);  // 20 mm into it
  const RegistrationResult through = registerCluster(*cluster, model, o);
  EXPECT_FALSE(through.converged);
  EXPECT_EQ(through.fitness, 0);
}

// One cluster tried twice, first without the floor's guesses and then with them, as the pipeline
// tries what the first try cannot explain: each try returns what a try of its own would, though the
// second reuses the first's subsamples and the coarse hypotheses they share.
TEST(Registration, ASecondTryOfAClusterReturnsWhatATryOfItsOwnReturns) {
  const PartModel model = towerModel();
  Pose camera_T_part = Pose::Identity();  // standing, tilted a little, its narrow end up
  camera_T_part.linear() = Eigen::AngleAxisd(M_PI - 0.2, Eigen::Vector3d(1, 0.4, 0).normalized()).toRotationMatrix();
  camera_T_part.translation() = Eigen::Vector3d(30, -40, 850);
  const Cloud::Ptr cluster = visibleSide(model, camera_T_part);
  RegistrationOptions first;
  first.floor = Eigen::Vector4d(0, 0, -1, 1000.0);
  RegistrationOptions second = first;
  second.up = Eigen::Vector3d(0, 0, -1);
  // Then options the shared subsamples or coarse hypotheses depend on, each changed in turn.
  RegistrationOptions tighter = second;  // the coarse hypotheses paired differently
  tighter.coarse_correspondence_mm = 4.0;
  RegistrationOptions stricter = tighter;  // both subsamples scored at another distance
  stricter.inlier_mm = 1.5;
  RegistrationOptions fewer = stricter;  // another ICP subsample
  fewer.max_source_points = 100;
  RegistrationOptions scene = fewer;  // coverage from other points than the cluster's own
  Cloud::Ptr half(new Cloud);
  for (size_t i = 0; i < cluster->size(); i += 2) half->push_back(cluster->points[i]);
  scene.scene_support = std::make_shared<const SupportCells>(*half, supportRadiusMm(scene.inlier_mm));
  ClusterRegistration tries(*cluster, model);
  const std::vector<RegistrationOptions> in_turn = {first, second, tighter, stricter, fewer, scene};
  for (size_t k = 0; k < in_turn.size(); ++k) {
    SCOPED_TRACE("try " + std::to_string(k + 1));
    const RegistrationResult shared = tries.run(in_turn[k]), own = registerCluster(*cluster, model, in_turn[k]);
    EXPECT_EQ(shared.hypotheses, own.hypotheses);
    EXPECT_EQ(shared.converged, own.converged);
    EXPECT_EQ(shared.fitness, own.fitness);
    EXPECT_EQ(shared.coverage, own.coverage);
    EXPECT_EQ(shared.rmse_mm, own.rmse_mm);
    EXPECT_TRUE(shared.camera_T_part.matrix() == own.camera_T_part.matrix());
  }
  EXPECT_GT(tries.run(second).hypotheses, tries.run(first).hypotheses);  // the floor's guesses were added
}

TEST(Registration, RefinesNoGuessTheCoarseStageFoundPoor) {
  const PartModel model = towerModel();
  // A flat patch far wider than the part: no pose explains it.
  Cloud::Ptr patch(new Cloud);
  for (double x = -90; x <= 90; x += 3)
    for (double y = -90; y <= 90; y += 3) {
      Point p;
      p.x = static_cast<float>(x), p.y = static_cast<float>(y), p.z = 900.0f;
      p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
      patch->push_back(p);
    }
  RegistrationOptions o;
  const RegistrationResult refined = registerCluster(*patch, model, o);
  EXPECT_TRUE(refined.converged);  // without a limit the fine stage runs (and explains little)
  EXPECT_LT(refined.fitness, 0.6);
  o.min_coarse_quality = 0.5;
  const RegistrationResult gated = registerCluster(*patch, model, o);
  EXPECT_GT(gated.hypotheses, 0);
  EXPECT_FALSE(gated.converged);
  EXPECT_EQ(gated.fitness, 0);
  // The part itself passes the same limit.
  Pose camera_T_part = Pose::Identity();
  camera_T_part.linear() = Eigen::AngleAxisd(1.2, Eigen::Vector3d(1, 0.3, 0).normalized()).toRotationMatrix();
  camera_T_part.translation() = Eigen::Vector3d(40, -20, 900);
  const RegistrationResult part = registerCluster(*visibleSide(model, camera_T_part), model, o);
  EXPECT_TRUE(part.converged);
  EXPECT_LT((part.camera_T_part.translation() - camera_T_part.translation()).norm(), 0.3);
}

// A tower standing narrow end up off to the side of the camera, as a cluster holds it when its
// flank's sparse rows did not join: only the top 70 mm. Its bottom stands on the floor.
struct StandingTop {
  PartModel model = towerModel();
  Pose camera_T_part = Pose::Identity();
  Cloud::Ptr seen, top{new Cloud};
  RegistrationOptions o;
  StandingTop() {
    camera_T_part.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // part z to the camera
    camera_T_part.translation() = Eigen::Vector3d(200, 120, 919);
    seen = visibleSide(model, camera_T_part);
    const Pose part_T_camera = camera_T_part.inverse();
    for (const auto& p : seen->points)
      if ((part_T_camera * p.getVector3fMap().cast<double>()).z() > 75 - 70) top->push_back(p);
    // The floor faces the camera (n.p + d > 0 on its side) at the part's lowest point: its tube's
    // end, z = -80 (at the flange's z = -75 the true pose would sink 5 mm, the tolerance itself).
    o.floor = Eigen::Vector4d(0, 0, -1, camera_T_part.translation().z() + 80);
    o.up = Eigen::Vector3d(0, 0, -1);
  }
  bool found(const RegistrationResult& r) const {
    return r.converged && (r.camera_T_part.translation() - camera_T_part.translation()).norm() < 1.0 &&
           angleBetweenDeg(r.camera_T_part.linear().col(2), camera_T_part.linear().col(2)) < 0.5;
  }
};

TEST(Registration, CountsCoverageFromTheWholeSceneWhenGivenIt) {
  StandingTop t;
  ASSERT_GT(t.top->size(), 100u);
  ASSERT_LT(t.top->size(), t.seen->size() * 3 / 4);
  const RegistrationResult own = registerCluster(*t.top, t.model, t.o);
  t.o.scene_support = std::make_shared<const SupportCells>(*t.seen, supportRadiusMm(t.o.inlier_mm));
  const RegistrationResult scene = registerCluster(*t.top, t.model, t.o);
  ASSERT_TRUE(t.found(scene));
  EXPECT_GT(scene.coverage, 0.9);
  // From its own points, the flank the camera should see below them counts as missing (0.60).
  EXPECT_LT(own.coverage, scene.coverage - 0.25);
  EXPECT_GT(scene.fitness, 0.95);
}

TEST(Registration, StandsAStandingPartOnTheFloor) {
  StandingTop t;
  t.o.scene_support = std::make_shared<const SupportCells>(*t.seen, supportRadiusMm(t.o.inlier_mm));
  EXPECT_TRUE(t.found(registerCluster(*t.top, t.model, t.o)));
}

// A tower lying across the view, tilted a little, at each of these places (camera frame).
const Eigen::Vector3d kLyingAt[] = {{30, -40, 900}, {-150, 90, 880}, {120, 160, 910}};
Pose lyingAcross(const Eigen::Vector3d& at) {
  Pose camera_T_part = Pose::Identity();
  camera_T_part.linear() =
      (Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(0.15, Eigen::Vector3d::UnitY())).toRotationMatrix();
  camera_T_part.translation() = at;
  return camera_T_part;
}

// Guesses are placed by the centroid of the visible side. Through z-buffer cells as wide as the
// 3 mm samples' spacing, some cells of the near side hold no sample and the far side shows
// through; wider cells keep most of it out. The reference: samples four times as dense.
TEST(Registration, PlacesGuessesByAVisibleSideWithoutHoles) {
  const PartModel model = towerModel();
  for (const Eigen::Vector3d& at : kLyingAt) {
    const Pose camera_T_part = lyingAcross(at);
    const auto centroid = [&](const Cloud& samples, double cell_mm) {
      Eigen::Vector4f c;
      pcl::compute3DCentroid(*visibleSide(samples, camera_T_part, cell_mm), c);
      return Eigen::Vector3d(c.head<3>().cast<double>());
    };
    const Eigen::Vector3d reference = centroid(*model.dense, 3.0);
    const double placed = (centroid(*model.points, kPlacementZBufferCellMm) - reference).norm();
    const double holes = (centroid(*model.points, 3.0) - reference).norm();
    EXPECT_LT(placed, holes - 2.0) << "at " << at.transpose();  // 2.8-3.5 mm against 6.1-6.8
  }
}

// A tower lying across the view, seen by its wide half's flank only (1.5 mm samples), as a
// neighbour lying over the rest would leave it: only the taper says where it is along its axis.
// The guesses place it about 20 mm off, and plain ICP's steps along the axis shrink below its
// stopping size there; taking the rest of each run of steps at once gets it 7-11 mm nearer.
TEST(Registration, SlidesAHalfSeenTaperedPartFurtherAlongItsAxis) {
  const PartModel model = towerModel();
  for (const Eigen::Vector3d& at : kLyingAt) {
    const Pose camera_T_part = lyingAcross(at);
    const Pose part_T_camera = camera_T_part.inverse();
    Cloud::Ptr half(new Cloud);
    const Cloud::Ptr seen = visibleSide(*model.dense, camera_T_part, 1.5);  // held: the loop reads its points
    for (const auto& p : seen->points) {
      const double z = (part_T_camera * p.getVector3fMap().cast<double>()).z();
      if (z > -65 && z < 0) half->push_back(p);  // the flank of the wide half, no end face
    }
    ASSERT_GT(half->size(), 500u);
    const Eigen::Vector3d axis = camera_T_part.linear().col(2);
    const auto along = [&](const RegistrationResult& r) {
      EXPECT_TRUE(r.converged);
      return std::abs((r.camera_T_part.translation() - camera_T_part.translation()).dot(axis));
    };
    RegistrationOptions o;
    const double accelerated = along(registerCluster(*half, model, o));
    o.accelerate = false;
    const double plain = along(registerCluster(*half, model, o));
    EXPECT_GT(plain, 15.0) << "at " << at.transpose();
    EXPECT_LT(accelerated, plain - 5.0) << "at " << at.transpose();
  }
}

// A cube under a camera looking straight down: the grasp from above passes on an empty scene, is
// rejected when a neighbour stands where a finger sweeps, and the same holds in a scene metres
// wide (the scene's cells are capped in number, never narrower than the search radius).
TEST(Grasps, AFingerThatWouldHitANeighbourRejectsTheGrasp) {
  const PartModel model = shippedModel(2);
  PerceivedPart cube;
  cube.camera_T_part.translation() = Eigen::Vector3d(30, -20, 900);
  cube.score = 0.9;
  Pose base_T_camera = Pose::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const GraspOptions o;
  const GraspResult free = selectGrasps({cube}, model, Cloud(), base_T_camera, o);
  ASSERT_EQ(free.grasps.size(), 1u);  // the other faces' approaches leave the cone
  EXPECT_EQ(free.rejected_collision, 0);
  const Pose& camera_T_grasp = free.grasps[0].camera_T_grasp;
  // A neighbour's points beside one finger, 30 mm above the grasp point (grasp frame: x across
  // the stroke, z along the approach).
  Cloud neighbour;
  for (double y = -15; y <= 15; y += 3)
    for (double z = -40; z <= -20; z += 3) {
      Point p;
      p.getVector3fMap() = (camera_T_grasp * Eigen::Vector3d(o.stroke_mm / 2 + 5, y, z)).cast<float>();
      neighbour.push_back(p);
    }
  const GraspResult blocked = selectGrasps({cube}, model, neighbour, base_T_camera, o);
  EXPECT_TRUE(blocked.grasps.empty());
  EXPECT_EQ(blocked.rejected_collision, 1);

  // One scene point within the clearance of a finger's outer face is enough.
  Cloud touching;
  Point t;
  t.getVector3fMap() =
      (camera_T_grasp * Eigen::Vector3d(o.stroke_mm / 2 + o.finger_thickness_mm + o.clearance_mm - 1, 0, -30)).cast<float>();
  touching.push_back(t);
  EXPECT_TRUE(selectGrasps({cube}, model, touching, base_T_camera, o).grasps.empty());

  Cloud far;  // scene points 10 m away on every side: no collision, a huge extent
  for (double d : {-10000.0, 10000.0}) {
    Point p;
    p.getVector3fMap() = Eigen::Vector3f::Constant(static_cast<float>(d));
    far.push_back(p);
  }
  EXPECT_EQ(selectGrasps({cube}, model, far, base_T_camera, o).grasps.size(), 1u);
  Cloud wide = far;
  wide += neighbour;
  const GraspResult wide_blocked = selectGrasps({cube}, model, wide, base_T_camera, o);
  EXPECT_TRUE(wide_blocked.grasps.empty());
  EXPECT_EQ(wide_blocked.rejected_collision, 1);
}

// A part whose pose the image's outline disputes is grasped last, however high it lies: the
// others are taken first, topmost first.
TEST(Grasps, APartWhoseOutlineDisagreesIsGraspedLast) {
  const PartModel model = shippedModel(2);
  Pose base_T_camera = Pose::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const auto cubeAt = [](double x, double depth, bool disputed) {
    PerceivedPart c;
    c.camera_T_part.translation() = Eigen::Vector3d(x, 0, depth);
    c.score = 0.9;
    c.outline_disagrees = disputed;
    return c;
  };
  // Nearest the camera (topmost) first: 0, then 2, then 1; the disputed one after them all.
  const std::vector<PerceivedPart> cubes = {cubeAt(-120, 850, true), cubeAt(0, 900, false), cubeAt(120, 880, false)};
  const GraspResult r = selectGrasps(cubes, model, Cloud(), base_T_camera, GraspOptions{});
  ASSERT_EQ(r.grasps.size(), 3u);
  EXPECT_EQ(r.grasps[0].object, 2);
  EXPECT_EQ(r.grasps[1].object, 1);
  EXPECT_EQ(r.grasps[2].object, 0);
  // Most visible first: the same, the disputed one last though it shows the most.
  std::vector<PerceivedPart> seen = cubes;
  for (size_t i = 0; i < seen.size(); ++i) seen[i].points = static_cast<int>(300 - 100 * i);
  GraspOptions most_visible;
  most_visible.order = GraspOrder::kMostVisible;
  const GraspResult v = selectGrasps(seen, model, Cloud(), base_T_camera, most_visible);
  ASSERT_EQ(v.grasps.size(), 3u);
  EXPECT_EQ(v.grasps[0].object, 1);
  EXPECT_EQ(v.grasps[1].object, 2);
  EXPECT_EQ(v.grasps[2].object, 0);
  // Left alone, it is grasped.
  const GraspResult alone = selectGrasps({cubes[0]}, model, Cloud(), base_T_camera, GraspOptions{});
  ASSERT_EQ(alone.grasps.size(), 1u);
  EXPECT_EQ(alone.grasps[0].object, 0);
}

// Of grasps that approach equally steeply, the one the wrist turns least to from the tool's
// orientation: a standing bobbin's top grasp is spun to it, a parallel grasp is taken turned half a
// turn about its approach when that is nearer.
TEST(Grasps, OfEquallySteepGraspsTheWristTurnsLeast) {
  Pose base_T_camera = Pose::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const auto toolYawed = [&](double deg) {  // pointing down, turned about the vertical
    const Eigen::Matrix3d base_R_tool = (Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                         Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                                            .toRotationMatrix();
    return Eigen::Matrix3d(base_T_camera.linear().transpose() * base_R_tool);
  };
  const auto turnDeg = [](const GraspResult& g, const Eigen::Matrix3d& tool) {
    EXPECT_EQ(g.grasps.size(), 1u);
    if (g.grasps.empty()) return 999.0;
    return Eigen::AngleAxisd(tool.transpose() * g.grasps[0].camera_T_grasp.linear()).angle() * 180 / M_PI;
  };
  // A cheese bobbin standing (its axis up, towards the camera): 24 spins of its top grasp.
  PerceivedPart bobbin;
  bobbin.camera_T_part.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  bobbin.camera_T_part.translation() = Eigen::Vector3d(0, 0, 900);
  bobbin.symmetric = true;
  GraspOptions o;
  const Eigen::Matrix3d tool = toolYawed(37);
  EXPECT_GT(turnDeg(selectGrasps({bobbin}, shippedModel(0), Cloud(), base_T_camera, o), tool), 20.0)
      << "without the tool's orientation, the first spin";
  o.camera_R_tool = tool;
  EXPECT_LE(turnDeg(selectGrasps({bobbin}, shippedModel(0), Cloud(), base_T_camera, o), tool), 7.5 + 1e-6)
      << "within half a spin step";
  // A cube lying turned 170 deg about the vertical: its grasp from above, turned half a turn.
  PerceivedPart cube;
  cube.camera_T_part.linear() = (Eigen::AngleAxisd(170 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  cube.camera_T_part.translation() = Eigen::Vector3d(30, -20, 900);
  GraspOptions c;
  const Eigen::Matrix3d straight = toolYawed(0);
  EXPECT_NEAR(turnDeg(selectGrasps({cube}, shippedModel(2), Cloud(), base_T_camera, c), straight), 170.0, 1e-6);
  c.camera_R_tool = straight;
  EXPECT_NEAR(turnDeg(selectGrasps({cube}, shippedModel(2), Cloud(), base_T_camera, c), straight), 10.0, 1e-6);
}

// A standing bobbin no grasp reaches is pushed over: the tool comes down beside it on the side away
// from the way it is pushed, its tip below the top, and goes on through where it stands. It is
// pushed the way it leans, or, upright, towards the bin's middle; a tool that would come down on
// something takes another side; a part under another is not pushed; the topmost is pushed first,
// one whose outline disagrees last.
TEST(Pushes, AStandingPartIsPushedFromTheSideWhereTheToolFindsRoom) {
  const PartModel model = shippedModel(0);  // cheese bobbin: 120 mm across, 160 mm long with its tube
  Pose base_T_camera = Pose::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  base_T_camera.translation() = Eigen::Vector3d(0, 0, 1000);
  const Pose camera_T_base = base_T_camera.inverse();
  PushOptions o;
  o.tool_radius_mm = 15;
  o.camera_T_bin = camera_T_base;  // the bin's floor at the base's origin
  o.bin_inner_mm = {600, 420};
  const auto partAt = [&](const Eigen::Vector3d& base_position, const Eigen::Matrix3d& base_R_part) {
    PerceivedPart p;
    Pose base_T_part = Pose::Identity();
    base_T_part.linear() = base_R_part;
    base_T_part.translation() = base_position;
    p.camera_T_part = camera_T_base * base_T_part;
    p.symmetric = true;
    return p;
  };
  const auto sceneOf = [&](const PerceivedPart& p) {
    Cloud scene;
    for (const auto& q : model.points->points) {
      Point s;
      s.getVector3fMap() = (p.camera_T_part * q.getVector3fMap().cast<double>()).cast<float>();
      scene.push_back(s);
    }
    return scene;
  };
  const auto column = [&](Cloud& scene, double x, double y) {  // something 200 mm tall there
    for (double z = 0; z <= 200; z += 4)
      for (int k = 0; k < 12; ++k) {
        Point s;
        s.getVector3fMap() =
            (camera_T_base * Eigen::Vector3d(x + 10 * std::cos(k * M_PI / 6), y + 10 * std::sin(k * M_PI / 6), z)).cast<float>();
        scene.push_back(s);
      }
  };

  const PerceivedPart upright = partAt({100, 0, 80}, Eigen::Matrix3d::Identity());
  Cloud scene = sceneOf(upright);
  auto pushes = planPushes({upright}, model, scene, base_T_camera, o);
  ASSERT_EQ(pushes.size(), 1u);
  const Eigen::Vector3d start = pushes[0].base_T_start.translation(), end = pushes[0].base_T_end.translation();
  // Towards the bin's middle (-x): the tool's edge starts at least 2 clearances beyond the bobbin's
  // far side (x 160), and ends distance_mm past it.
  EXPECT_NEAR(start.z(), 160 - o.below_top_mm, 1.0);
  EXPECT_NEAR(end.z(), start.z(), 1e-9);
  EXPECT_GE(start.x() - 15, 160 + 2 * o.clearance_mm - 1.0);
  EXPECT_LE(start.x() - 15, 160 + 2 * o.clearance_mm + 5.0);
  EXPECT_NEAR(end.x() - 15, 160 - o.distance_mm, 2.0);
  EXPECT_NEAR(start.y(), 0, 1.0);
  EXPECT_NEAR(end.y(), 0, 1.0);
  EXPECT_LT(angleBetweenDeg(pushes[0].base_T_start.linear().col(2), -Eigen::Vector3d::UnitZ()), 1e-6);

  // Something where the tool would come down: another side.
  column(scene, start.x(), start.y());
  pushes = planPushes({upright}, model, scene, base_T_camera, o);
  ASSERT_EQ(pushes.size(), 1u);
  EXPECT_GT((pushes[0].base_T_start.translation() - start).norm(), 50.0);
  // Something on every side: no push.
  for (int k = 0; k < 8; ++k) column(scene, 100 + 95 * std::cos(k * M_PI / 4), 95 * std::sin(k * M_PI / 4));
  EXPECT_TRUE(planPushes({upright}, model, scene, base_T_camera, o).empty());

  // Leaning 30 deg towards +y (its top over +y): pushed that way.
  const PerceivedPart leaning =
      partAt({100, 0, 100}, Eigen::AngleAxisd(-30 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix());
  pushes = planPushes({leaning}, model, sceneOf(leaning), base_T_camera, o);
  ASSERT_EQ(pushes.size(), 1u);
  const Eigen::Vector3d way = pushes[0].base_T_end.translation() - pushes[0].base_T_start.translation();
  EXPECT_GT(way.y(), 0.99 * way.norm());

  // Against the bin's wall (its far side 10 mm from it): the tool cannot come down there, so the
  // push comes from elsewhere, inside the walls.
  const PerceivedPart by_wall = partAt({-230, 0, 80}, Eigen::Matrix3d::Identity());
  pushes = planPushes({by_wall}, model, sceneOf(by_wall), base_T_camera, o);
  ASSERT_EQ(pushes.size(), 1u);
  for (const Pose& p : {pushes[0].base_T_start, pushes[0].base_T_end})
    EXPECT_LE(std::abs(p.translation().x()) + 15, 300.0);

  // No bin known: nothing keeps a push inside one, so none.
  PushOptions no_bin = o;
  no_bin.camera_T_bin.reset();
  EXPECT_TRUE(planPushes({upright}, model, sceneOf(upright), base_T_camera, no_bin).empty());

  // Under another: not pushed.
  PerceivedPart covered = upright;
  covered.covered = 0.5;
  o.max_covered = 0.3;
  EXPECT_TRUE(planPushes({covered}, model, sceneOf(covered), base_T_camera, o).empty());

  // Two standing apart, the higher first; its outline disputed, it comes last.
  PerceivedPart higher = partAt({100, 100, 100}, Eigen::Matrix3d::Identity()), lower = partAt({-100, -100, 80}, Eigen::Matrix3d::Identity());
  Cloud both = sceneOf(higher);
  both += sceneOf(lower);
  pushes = planPushes({lower, higher}, model, both, base_T_camera, o);
  ASSERT_EQ(pushes.size(), 2u);
  EXPECT_EQ(pushes[0].object, 1);
  higher.outline_disagrees = true;
  pushes = planPushes({lower, higher}, model, both, base_T_camera, o);
  ASSERT_EQ(pushes.size(), 2u);
  EXPECT_EQ(pushes[0].object, 0);
}

INSTANTIATE_TEST_SUITE_P(
    Poses, Refinement,
    ::testing::Combine(::testing::Bool(),
                       ::testing::Values(Seen{"tilted", {1, 0.3, 0}, 1.2, {40, -20, 900}},
                                         Seen{"upside_down_in_a_corner", {1, 0, 0}, 0.0, {-382, -258, 920}})),
    [](const auto& info) {
      return std::string(std::get<1>(info.param).name) + (std::get<0>(info.param) ? "_point_to_plane" : "_point_to_point");
    });

}  // namespace
}  // namespace picker::perception
