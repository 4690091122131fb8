// The depth renderer against analytic shapes: exact without noise; with axial noise, the
// residual sigma matches the Kinect V2 model within 10%.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/depth_renderer.hpp"

#include <opencv2/calib3d.hpp>

namespace picker::sim {
namespace {

TriangleMesh plane(double half) {
  TriangleMesh m;
  m.vertices = {{float(-half), float(-half), 0}, {float(half), float(-half), 0}, {float(half), float(half), 0},
                {float(-half), float(half), 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

TriangleMesh sphere(double r, int slices, int stacks) {
  TriangleMesh m;
  for (int i = 0; i <= stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      m.vertices.emplace_back(float(r * std::sin(th) * std::cos(ph)), float(r * std::sin(th) * std::sin(ph)),
                              float(r * std::cos(th)));
    }
  }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const uint32_t a = i * slices + j, b = i * slices + (j + 1) % slices, c = a + slices, d = b + slices;
      m.triangles.push_back({a, c, b});
      m.triangles.push_back({b, c, d});
    }
  return m;
}

CameraIntrinsics kinect() { return CameraIntrinsics{}; }

// Camera at the base origin looking along +z of the base (identity pose).
TEST(Renderer, PlaneDepthIsExactWithoutNoise) {
  const TriangleMesh p = plane(5000);
  DepthRenderer r;
  r.setScene({{&p, poseFromXyzRpyDeg({0, 0, 1234.5}, {0, 0, 0}), 0}}, Pose::Identity());
  const auto out = r.render(kinect(), 500, 4500, DepthNoiseConfig{}, false, 0);
  for (size_t i = 0; i < out.depth_mm.size(); ++i) ASSERT_NEAR(out.depth_mm[i], 1234.5, 1e-3) << i;
  EXPECT_EQ(out.depth[0], 1235);  // quantised to 1 mm
}

TEST(Renderer, TiltedPlaneFollowsTheRayGeometry) {
  const TriangleMesh p = plane(5000);
  DepthRenderer r;
  // Plane through (0, 0, 1500) tilted 30 degrees about x: z = 1500 + y * tan(30).
  r.setScene({{&p, poseFromXyzRpyDeg({0, 0, 1500}, {30, 0, 0}), 0}}, Pose::Identity());
  const auto k = kinect();
  const auto out = r.render(k, 500, 4500, DepthNoiseConfig{}, false, 0);
  const double t = std::tan(30 * M_PI / 180);
  for (int v = 0; v < k.height; v += 7)
    for (int u = 0; u < k.width; u += 7) {
      const double yn = (v - k.cy) / k.fy;
      const double z = 1500 / (1 - yn * t);
      ASSERT_NEAR(out.depth_mm[static_cast<size_t>(v) * k.width + u], z, 1e-2 * z / 1000) << u << "," << v;
    }
}

TEST(Renderer, SphereDepthMatchesRaySphereIntersection) {
  const double R = 150, D = 1200;
  const TriangleMesh s = sphere(R, 720, 360);
  DepthRenderer r;
  r.setScene({{&s, poseFromXyzRpyDeg({0, 0, D}, {0, 0, 0}), 3}}, Pose::Identity());
  const auto k = kinect();
  const auto out = r.render(k, 500, 4500, DepthNoiseConfig{}, false, 0);
  int hits = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d d = Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1).normalized();
      const double b = d.z() * D, c = D * D - R * R, disc = b * b - c;
      const float got = out.depth_mm[static_cast<size_t>(v) * k.width + u];
      if (disc < 25 * 25) continue;  // stay off the silhouette
      const double t = b - std::sqrt(disc);
      ASSERT_NEAR(got, t * d.z(), 0.05) << u << "," << v;
      EXPECT_EQ(out.label[static_cast<size_t>(v) * k.width + u], 3);
      ++hits;
    }
  EXPECT_GT(hits, 1000);
}

TEST(Renderer, AxialNoiseMatchesTheKinectModel) {
  const TriangleMesh p = plane(8000);
  for (double z : {1000.0, 2000.0}) {
    DepthRenderer r;
    r.setScene({{&p, poseFromXyzRpyDeg({0, 0, z}, {0, 0, 0}), 0}}, Pose::Identity());
    DepthNoiseConfig n;
    n.lateral = n.flying_pixels = n.random_dropouts = n.grazing_dropout = false;
    n.axial = true;
    const auto k = kinect();
    const auto out = r.render(k, 500, 4500, n, true, 5);
    double sum2 = 0, model2 = 0;
    int count = 0;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const Eigen::Vector3d d = Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1).normalized();
        const double theta = std::acos(d.z());
        const double e = out.depth_mm[static_cast<size_t>(v) * k.width + u] - z;
        sum2 += e * e;
        const double s = kinectAxialSigmaMm(z / 1000, theta);
        model2 += s * s;
        ++count;
      }
    const double sigma = std::sqrt(sum2 / count), expected = std::sqrt(model2 / count);
    EXPECT_NEAR(sigma, expected, 0.1 * expected) << "z " << z;
    EXPECT_NEAR(kinectAxialSigmaMm(z / 1000, 0), 1.5 - 0.5 * z / 1000 + 0.3 * z * z / 1e6, 1e-12);
  }
}

TEST(Renderer, GrazingRangeAndDropoutsRemoveData) {
  const TriangleMesh p = plane(8000);
  DepthRenderer r;
  r.setScene({{&p, poseFromXyzRpyDeg({0, 0, 1500}, {85, 0, 0}), 0}}, Pose::Identity());  // nearly edge-on
  DepthNoiseConfig n;
  const auto out = r.render(kinect(), 500, 4500, n, true, 1);
  size_t valid = 0;
  for (float d : out.depth_mm) valid += d > 0;
  EXPECT_LT(valid, out.depth_mm.size() / 20);  // past the grazing angle almost everywhere
  // Out of range: a plane at 5 m is beyond 4.5 m.
  DepthRenderer far;
  far.setScene({{&p, poseFromXyzRpyDeg({0, 0, 5000}, {0, 0, 0}), 0}}, Pose::Identity());
  const auto o2 = far.render(kinect(), 500, 4500, DepthNoiseConfig{}, false, 0);
  for (uint16_t d : o2.depth) ASSERT_EQ(d, 0);
  // Dropouts at the configured rate.
  DepthRenderer flat;
  flat.setScene({{&p, poseFromXyzRpyDeg({0, 0, 1500}, {0, 0, 0}), 0}}, Pose::Identity());
  DepthNoiseConfig d;
  d.axial = d.lateral = d.flying_pixels = d.grazing_dropout = false;
  d.dropout_fraction = 0.05;
  const auto o3 = flat.render(kinect(), 500, 4500, d, true, 2);
  size_t zeros = 0;
  for (uint16_t v : o3.depth) zeros += v == 0;
  EXPECT_NEAR(static_cast<double>(zeros) / o3.depth.size(), 0.05, 0.005);
}

TEST(Renderer, SameSeedSameFrame) {
  const TriangleMesh s = sphere(100, 64, 32);
  DepthRenderer r;
  r.setScene({{&s, poseFromXyzRpyDeg({0, 0, 1000}, {0, 0, 0}), 0}}, Pose::Identity());
  const auto a = r.render(kinect(), 500, 4500, DepthNoiseConfig{}, true, 9);
  const auto b = r.render(kinect(), 500, 4500, DepthNoiseConfig{}, true, 9);
  const auto c = r.render(kinect(), 500, 4500, DepthNoiseConfig{}, true, 10);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_NE(a.depth, c.depth);
}

}  // namespace
}  // namespace picker::sim

namespace picker::sim {
namespace {

// With radial and tangential distortion, each pixel's ray is the undistorted one: a fronto-
// parallel plane then back-projects (with OpenCV's undistortion) to the same depth everywhere,
// and the pixel where a known point appears is where OpenCV's projection puts it.
TEST(Renderer, DistortedCameraMatchesOpenCvProjection) {
  CameraIntrinsics k;
  k.k1 = -0.12;
  k.k2 = 0.03;
  k.p1 = 0.001;
  k.p2 = -0.0005;
  const TriangleMesh p = plane(5000);
  const TriangleMesh s = sphere(20, 64, 32);
  DepthRenderer r;
  // A small sphere off-axis in front of a wall: find its nearest pixel.
  const Eigen::Vector3d centre(180, -120, 900);
  r.setScene({{&p, poseFromXyzRpyDeg({0, 0, 1500}, {0, 0, 0}), 0}, {&s, poseFromXyzRpyDeg(centre, {0, 0, 0}), 1}},
             Pose::Identity());
  const auto out = r.render(k, 500, 4500, DepthNoiseConfig{}, false, 0);
  for (int v = 0; v < k.height; v += 11)
    for (int u = 0; u < k.width; u += 11) {
      const size_t i = static_cast<size_t>(v) * k.width + u;
      if (out.label[i] == 0) {
        ASSERT_NEAR(out.depth_mm[i], 1500, 1e-2);
      }
    }
  double su = 0, sv = 0;
  int n = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u)
      if (out.label[static_cast<size_t>(v) * k.width + u] == 1) su += u, sv += v, ++n;
  ASSERT_GT(n, 20);
  std::vector<cv::Point2d> projected;
  cv::projectPoints(std::vector<cv::Point3d>{{centre.x(), centre.y(), centre.z()}}, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                    cv::Matx33d(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1), std::vector<double>{k.k1, k.k2, k.p1, k.p2, 0},
                    projected);
  EXPECT_NEAR(su / n, projected[0].x, 0.6);
  EXPECT_NEAR(sv / n, projected[0].y, 0.6);
}

}  // namespace
}  // namespace picker::sim
