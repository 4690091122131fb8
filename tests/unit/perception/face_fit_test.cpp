// The face fit: a block's flat faces from its mesh, and its pose refined against its top face's
// outline in rendered depth images (the simulator's sensor, every noise on).
#include "perception/face_fit.hpp"

#include <gtest/gtest.h>

#include "core/config.hpp"
#include "sim/depth_renderer.hpp"

namespace picker::perception {
namespace {

TriangleMesh block() {
  auto m = loadMesh(PICKER_SOURCE_DIR "/firmware_cfg/models/cube_block.ply");
  EXPECT_TRUE(m) << m.error().message;
  return m.value();
}

TEST(FaceFit, FindsTheSixSidesOfABlock) {
  const auto faces = flatConvexFaces(block(), 400);
  ASSERT_EQ(faces.size(), 6u);
  for (const auto& f : faces) {
    EXPECT_NEAR(f.area_mm2, 2500, 1e-6);
    ASSERT_EQ(f.outline.size(), 4u);
    // On the face's plane, 25 mm out, counter-clockwise seen from outside.
    for (const auto& p : f.outline) EXPECT_NEAR(p.dot(f.normal), 25, 1e-6);
    EXPECT_GT((f.outline[1] - f.outline[0]).cross(f.outline[2] - f.outline[1]).dot(f.normal), 0);
  }
  EXPECT_TRUE(flatConvexFaces(block(), 2600).empty());  // all smaller than that
}

TEST(FaceFit, FindsNoFaceOnARing) {
  // A flat square ring: 60 mm outside, a 30 mm hole (eight triangles, one normal).
  TriangleMesh ring;
  for (const float s : {30.f, 15.f})
    for (const auto& c : {Eigen::Vector2f(-1, -1), Eigen::Vector2f(1, -1), Eigen::Vector2f(1, 1), Eigen::Vector2f(-1, 1)})
      ring.vertices.emplace_back(s * c.x(), s * c.y(), 0.f);
  for (uint32_t i = 0; i < 4; ++i) {
    const uint32_t j = (i + 1) % 4;
    ring.triangles.push_back({i, j, 4 + j});
    ring.triangles.push_back({i, 4 + j, 4 + i});
  }
  EXPECT_TRUE(flatConvexFaces(ring, 400).empty());
}

TEST(FaceFit, FindsNoFaceOnABobbin) {
  // Their ends are rings; their flanks are facets a few degrees apart, a curve, not faces.
  for (const char* name : {"cheese_bobbin", "tower_bobbin"}) {
    auto m = loadMesh(std::string(PICKER_SOURCE_DIR "/firmware_cfg/models/") + name + ".ply");
    ASSERT_TRUE(m) << m.error().message;
    EXPECT_TRUE(flatConvexFaces(m.value(), 400).empty()) << name;
  }
}

// The station's camera 1 m above a floor, a block on it, rendered with the station's noise.
struct Bench {
  StationConfig config;
  TriangleMesh cube = block(), floor;
  std::vector<ModelFace> faces = flatConvexFaces(cube, 400);
  sim::DepthRenderer renderer;
  std::shared_ptr<const PixelRays> rays;
  Pose camera_T_part;

  explicit Bench(const Pose& base_T_part) {
    auto c = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
    EXPECT_TRUE(c) << c.error().message;
    config = c.value();
    for (const auto& v : {Eigen::Vector3f(0, -500, 0), Eigen::Vector3f(1000, -500, 0), Eigen::Vector3f(1000, 500, 0),
                          Eigen::Vector3f(0, 500, 0)})
      floor.vertices.push_back(v);
    floor.triangles = {{0, 1, 2}, {0, 2, 3}};
    sim::RenderInstance f, p;
    f.mesh = &floor;
    p.mesh = &cube;
    p.base_T_mesh = base_T_part;
    p.label = 0;
    renderer.setScene({f, p}, config.camera.base_T_camera);
    rays = pixelRays(config.camera.intrinsics);
    camera_T_part = config.camera.base_T_camera.inverse() * base_T_part;
  }
  Cloud cloud(uint64_t frame_seed) const {
    const auto& k = config.camera.intrinsics;
    const auto out = renderer.render(k, config.camera.min_range_mm, config.camera.max_range_mm, config.camera.noise, true,
                                     frame_seed);
    DepthFrame frame;
    frame.intrinsics = k;
    frame.depth = out.depth;
    CloudFromDepthOptions o;
    o.normals = false;
    o.rays = rays;
    auto r = cloudFromDepth(frame, o);
    EXPECT_TRUE(r) << r.error().message;
    return *r->cloud;
  }
};

// Position error split: towards the point under the camera (negative) and across that.
struct Error {
  double towards_mm, across_mm, rotation_deg;
};
Error errorOf(const Pose& found, const Pose& truth) {
  Eigen::Vector3d out = truth.translation();
  out.z() = 0;
  out.normalize();
  Eigen::Vector3d d = found.translation() - truth.translation();
  d.z() = 0;
  return {d.dot(out), (d - d.dot(out) * out).norm(),
          Eigen::AngleAxisd(found.linear() * truth.linear().transpose()).angle() * 180 / M_PI};
}

// Started 1.5 mm towards or away from the camera, 0.8 mm across and turned 1.5 deg either way.
Pose startedOff(const Pose& camera_T_part, double sign) {
  Pose start = camera_T_part;
  const Eigen::Vector3d t = camera_T_part.translation();
  const Eigen::Vector3d out = Eigen::Vector3d(t.x(), t.y(), 0).normalized();
  start.translation() += sign * 1.5 * out + 0.8 * Eigen::Vector3d(-out.y(), out.x(), 0);
  start.linear() = Eigen::AngleAxisd(sign * 1.5 * M_PI / 180, Eigen::Vector3d::UnitZ()) * start.linear();
  return start;
}

TEST(FaceFit, BringsABlockBackToItsTopFaceFromEitherSide) {
  // 250 mm out from under the camera, turned 20 deg: its side face towards the camera is measured,
  // its far edge borders the floor 50 mm below, where mixed pixels appear.
  Bench b(poseFromXyzRpyDeg({750, 100, 25}, {0, 0, 20}));
  double towards = 0, across = 0, turned = 0;
  int fits = 0;
  for (uint64_t frame = 1; frame <= 8; ++frame) {
    const Cloud cloud = b.cloud(frame);
    const FaceFitResult from_out = fitFace(cloud, *b.rays, b.faces, startedOff(b.camera_T_part, 1), FaceFitOptions{});
    const FaceFitResult from_in = fitFace(cloud, *b.rays, b.faces, startedOff(b.camera_T_part, -1), FaceFitOptions{});
    for (const FaceFitResult* r : {&from_out, &from_in}) {
      ASSERT_TRUE(r->fitted) << r->why_not;
      EXPECT_GT(r->on_face, 250);
      EXPECT_GT(r->off_face, 250);
      const Error e = errorOf(r->camera_T_part, b.camera_T_part);
      EXPECT_LT(std::abs(e.towards_mm), 2.0) << "frame " << frame;
      EXPECT_LT(e.across_mm, 1.0) << "frame " << frame;
      EXPECT_LT(e.rotation_deg, 2.5) << "frame " << frame;
      // The pixels allow about a third of a millimetre and a degree.
      EXPECT_LT(r->sigma.head<2>().maxCoeff(), 0.5);
      EXPECT_LT(r->sigma.z(), 1.5);
      towards += e.towards_mm, across += e.across_mm, turned += e.rotation_deg;
      ++fits;
    }
    // The same outline from either side: the fit does not stop where it started.
    EXPECT_LT((from_out.camera_T_part.translation() - from_in.camera_T_part.translation()).norm(), 0.2) << "frame " << frame;
  }
  // Registration left such blocks 0.84 mm towards the camera on average; the starts were 0.8 mm
  // across and 1.5 deg turned.
  EXPECT_LT(std::abs(towards / fits), 0.8);
  EXPECT_LT(across / fits, 0.5);
  EXPECT_LT(turned / fits, 1.2);
}

TEST(FaceFit, ReadsTheDepthsOfTheSidesItSees) {
  // 350 and 400 mm out from under the camera the sides facing out are measured, steeply; under the
  // camera none is.
  double towards[2] = {0, 0};
  int fits = 0;
  for (const Eigen::Vector3d& at : {Eigen::Vector3d(850, 100, 25), Eigen::Vector3d(800, -200, 25)}) {
    Bench b(poseFromXyzRpyDeg(at, {0, 0, 20}));
    for (uint64_t frame = 1; frame <= 8; ++frame) {
      const Cloud cloud = b.cloud(frame);
      for (const double sign : {1.0, -1.0}) {
        for (const bool sides : {false, true}) {
          FaceFitOptions o;
          o.side_depths = sides;
          const FaceFitResult r = fitFace(cloud, *b.rays, b.faces, startedOff(b.camera_T_part, sign), o);
          ASSERT_TRUE(r.fitted) << r.why_not;
          if (sides)
            EXPECT_GT(r.side_pixels, 25) << "frame " << frame;
          else
            EXPECT_EQ(r.side_pixels, 0);
          towards[sides] += std::abs(errorOf(r.camera_T_part, b.camera_T_part).towards_mm);
        }
        ++fits;
      }
    }
  }
  // The outline alone left these blocks 0.58 mm from the truth towards or away from the camera on
  // average; with the sides 0.16 mm.
  EXPECT_LT(towards[1] / fits, 0.3);
  EXPECT_GT((towards[0] - towards[1]) / fits, 0.2);

  Bench under(poseFromXyzRpyDeg({520, 20, 25}, {0, 0, 20}));
  const FaceFitResult r = fitFace(under.cloud(1), *under.rays, under.faces, under.camera_T_part, FaceFitOptions{});
  ASSERT_TRUE(r.fitted) << r.why_not;
  EXPECT_EQ(r.side_pixels, 0);
}

TEST(FaceFit, RefitsTheFacesPlaneWhenAsked) {
  Bench b(poseFromXyzRpyDeg({700, -80, 25}, {0, 0, 35}));
  Pose tipped = b.camera_T_part;
  tipped.linear() = Eigen::AngleAxisd(1.5 * M_PI / 180, Eigen::Vector3d::UnitX()) * tipped.linear();
  tipped.translation().z() += 2;
  FaceFitOptions o;
  o.fit_plane = true;
  for (uint64_t frame = 1; frame <= 4; ++frame) {
    const FaceFitResult r = fitFace(b.cloud(frame), *b.rays, b.faces, tipped, o);
    ASSERT_TRUE(r.fitted) << r.why_not;
    // The top's normal and height back from its pixels (1.5 deg and 2 mm off at the start).
    const Eigen::Vector3d up = b.camera_T_part.linear().col(2), found = r.camera_T_part.linear().col(2);
    EXPECT_LT(angleBetweenDeg(up, found), 0.8) << "frame " << frame;
    EXPECT_LT(std::abs(r.camera_T_part.translation().z() - b.camera_T_part.translation().z()), 0.5) << "frame " << frame;
  }
}

TEST(FaceFit, LeavesThePoseAloneWhenItCannotFit) {
  Bench b(poseFromXyzRpyDeg({600, -50, 25}, {0, 0, 0}));
  const Cloud cloud = b.cloud(1);
  {
    FaceFitOptions o;
    o.min_face_pixels = 100000;
    const FaceFitResult r = fitFace(cloud, *b.rays, b.faces, b.camera_T_part, o);
    EXPECT_FALSE(r.fitted);
    EXPECT_EQ(r.why_not, "too few pixels on the face");
    EXPECT_FALSE(r.too_far);
    EXPECT_TRUE(r.camera_T_part.isApprox(b.camera_T_part));
  }
  {
    // A corner towards the camera: its three faces 55 deg from it.
    Pose tipped = b.camera_T_part;
    tipped.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d(1, 1, 1).normalized(),
                                                         -b.camera_T_part.translation().normalized())
                          .toRotationMatrix();
    const FaceFitResult r = fitFace(cloud, *b.rays, b.faces, tipped, FaceFitOptions{});
    EXPECT_FALSE(r.fitted);
    EXPECT_EQ(r.why_not, "no flat face towards the camera");
  }
  {
    // 3 mm off, and no more than 1 mm allowed.
    Pose off = b.camera_T_part;
    off.translation().x() += 3;
    FaceFitOptions o;
    o.max_shift_mm = 1;
    const FaceFitResult r = fitFace(cloud, *b.rays, b.faces, off, o);
    EXPECT_FALSE(r.fitted);
    EXPECT_NE(r.why_not.find("moved the pose too far"), std::string::npos) << r.why_not;
    EXPECT_TRUE(r.too_far);
    EXPECT_TRUE(r.camera_T_part.isApprox(off));
  }
  {
    const FaceFitResult r = fitFace(Cloud(), *b.rays, b.faces, b.camera_T_part, FaceFitOptions{});
    EXPECT_EQ(r.why_not, "the cloud is not the camera's image");
  }
}

TEST(FaceFit, LaysABlockOnTheFloorFlat) {
  const auto faces = flatConvexFaces(block(), 400);
  // The floor 1 m below a camera looking straight down: z = 1000 in the camera frame, its normal
  // towards the camera.
  const Eigen::Vector4d floor(0, 0, -1, 1000);
  // A block on it found tipped 1.5 deg about an axis across it, its bottom corners within 0.7 mm.
  Pose found = poseFromXyzRpyDeg({120, -40, 974.5}, {180, 0, 30});
  const Eigen::Vector3d top = found * Eigen::Vector3d(0, 0, 25);
  const Eigen::Matrix3d tip = Eigen::AngleAxisd(1.5 * M_PI / 180, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  found.translation() = top + tip * (found.translation() - top);
  found.linear() = tip * found.linear();

  const FloorRest r = restOnFloor(faces, found, floor, FloorRestOptions{});
  ASSERT_TRUE(r.rests);
  EXPECT_NEAR(r.turn_deg, 1.5, 1e-6);
  // Its bottom now parallel to the floor; the top's centre, the camera's measurement, where it was.
  EXPECT_NEAR(angleBetweenDeg(r.camera_T_part.linear() * Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, 0, 1)), 0, 1e-6);
  EXPECT_LT((r.camera_T_part * Eigen::Vector3d(0, 0, 25) - top).norm(), 1e-9);
  // Its turn about the floor's normal kept.
  const Eigen::Vector3d x = r.camera_T_part.linear().col(0), x0 = poseFromXyzRpyDeg({0, 0, 0}, {180, 0, 30}).linear().col(0);
  EXPECT_NEAR(angleBetweenDeg(x, x0), 0, 1e-6);

  {
    // Tipped more than 3 deg: leaning on something, left as found.
    Pose leaning = found;
    leaning.linear() = Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix() * found.linear();
    const FloorRest l = restOnFloor(faces, leaning, floor, FloorRestOptions{});
    EXPECT_FALSE(l.rests);
    EXPECT_TRUE(l.camera_T_part.isApprox(leaning));
  }
  {
    // 5 mm above the floor: on another part.
    Pose above = found;
    above.translation().z() -= 5;
    EXPECT_FALSE(restOnFloor(faces, above, floor, FloorRestOptions{}).rests);
    FloorRestOptions wide;
    wide.contact_mm = 7;  // its corners 4.6-6.4 mm above
    EXPECT_TRUE(restOnFloor(faces, above, floor, wide).rests);
  }
  EXPECT_FALSE(restOnFloor({}, found, floor, FloorRestOptions{}).rests);  // no flat faces: a bobbin
}

}  // namespace
}  // namespace picker::perception
