// Stages against real recordings with published answers (tests/data, see its MANIFEST.md).
#include <gtest/gtest.h>
#include <pcl/common/common.h>
#include <pcl/io/pcd_io.h>
#include <pcl/search/kdtree.h>

#include <map>
#include <random>
#include <set>
#include <tuple>

#include <opencv2/imgcodecs.hpp>

#include "perception/cloud_stages.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {
namespace {

const std::string kData = PICKER_DATA_DIR;

Cloud::Ptr load(const std::string& rel) {
  Cloud::Ptr c(new Cloud);
  pcl::PointCloud<pcl::PointXYZ> xyz;
  EXPECT_EQ(pcl::io::loadPCDFile(kData + "/" + rel, xyz), 0) << rel;
  for (const auto& p : xyz.points) {
    Point q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    c->push_back(q);
  }
  return c;
}

TEST(ReferenceData, MsacFindsThePublishedPlane) {
  const auto cloud = load("pcl/sac_plane_test.pcd");
  ASSERT_EQ(cloud->size(), 3283u);
  for (bool ransac : {false, true}) {
    PlaneOptions o;
    o.threshold_mm = 0.03;  // this file is in metres
    o.ransac = ransac;
    const auto r = fitPlane(*cloud, o);
    ASSERT_TRUE(r.found);
    EXPECT_GT(r.inliers.size(), 2000u);
    const Eigen::Vector4d c = r.coefficients;
    EXPECT_NEAR(c[0] / c[3], -0.8964, 0.1);
    EXPECT_NEAR(c[1] / c[3], -0.5868, 0.1);
    EXPECT_NEAR(c[2] / c[3], -1.208, 0.1);
  }
}

TEST(ReferenceData, IcpBunnyMatchesThePublishedMatrix) {
  const auto bun0 = load("pcl/bun0.pcd");
  const auto bun4 = load("pcl/bun4.pcd");
  ASSERT_EQ(bun0->size(), 397u);
  ASSERT_EQ(bun4->size(), 361u);
  IcpOptions o;
  o.max_correspondence = 0.05;
  o.iterations = 50;
  o.inlier = 0.005;
  const auto r = icp(*bun0, *bun4, o);
  ASSERT_TRUE(r.converged);
  Eigen::Matrix4d published;
  published << 0.8806, 0.0365, -0.4724, 0.03453, -0.02354, 0.9992, 0.03326, -0.001519, 0.4732, -0.01817, 0.8808,
      0.04116, 0, 0, 0, 1;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(r.target_T_source(i, j), published(i, j), 1e-3) << i << "," << j;
  EXPECT_GT(r.fitness, 0.5);
}

TEST(ReferenceData, TableSceneHasOneDominantPlaneAndOneObjectOnIt) {
  const auto cloud = load("pcl/table_scene_mug_stereo_textured.pcd");
  CropOptions valid;
  auto finite = cropBox(*cloud, valid);
  auto voxel = voxelDownsample(*finite.cloud, {0.005});
  PlaneOptions po;
  po.threshold_mm = 0.01;
  const auto plane = fitPlane(*voxel.cloud, po);
  ASSERT_TRUE(plane.found);
  EXPECT_GT(plane.inliers.size(), voxel.cloud->size() / 3);
  // Objects on the table: above it, and over it (within the table's extent in the image).
  auto above = abovePlane(*voxel.cloud, plane.coefficients, 0.01);
  Eigen::Vector4f tlo, thi;
  pcl::PointCloud<Point> table;
  for (int i : plane.inliers) table.push_back(voxel.cloud->points[static_cast<size_t>(i)]);
  pcl::getMinMax3D(table, tlo, thi);
  CropOptions over;
  over.min_mm = Eigen::Vector3d(tlo.x(), tlo.y(), -1e9);
  over.max_mm = Eigen::Vector3d(thi.x(), thi.y(), 1e9);
  above = cropBox(*above.cloud, over);
  above = abovePlane(*above.cloud, plane.coefficients, 0.01);
  {
    auto near = cropBox(*above.cloud, CropOptions{});
    Cloud keep;
    for (const auto& p : near.cloud->points)
      if (plane.coefficients.head<3>().cast<float>().dot(p.getVector3fMap()) + plane.coefficients[3] < 0.3) keep.push_back(p);
    *above.cloud = keep;
  }
  ClusterOptions co;
  co.tolerance_mm = 0.02;
  co.min_points = 100;
  const auto clusters = euclideanClusters(*above.cloud, co);
  ASSERT_GE(clusters.clusters.size(), 1u);
  // A mug-sized object (5 to 25 cm across) stands on the table.
  int mugs = 0;
  for (const auto& c : clusters.clusters) {
    Eigen::Vector4f lo, hi;
    pcl::getMinMax3D(*c, lo, hi);
    const float extent = (hi - lo).head<3>().norm();
    mugs += extent > 0.05f && extent < 0.25f;
  }
  EXPECT_EQ(mugs, 1);
}

// A PrimeSense frame of PCL's grabber sequence: 16-bit depth TIFF in mm, intrinsics.xml: fx = fy =
// 525, cx = 320, cy = 240. Empty depth when the file is unreadable or not 16-bit.
DepthFrame grabberFrame(const std::string& stamp) {
  DepthFrame f;
  const cv::Mat tiff = cv::imread(kData + "/pcl/grabber_sequences/tiff/" + stamp + "_depth.tiff", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(tiff.type(), CV_16UC1) << stamp;
  if (tiff.type() != CV_16UC1) return f;
  f.intrinsics.width = tiff.cols;
  f.intrinsics.height = tiff.rows;
  f.intrinsics.fx = f.intrinsics.fy = 525;
  f.intrinsics.cx = 320;
  f.intrinsics.cy = 240;
  f.depth.assign(tiff.begin<uint16_t>(), tiff.end<uint16_t>());
  return f;
}

TEST(ReferenceData, GrabberDepthFramesBackProjectToTheRecordedClouds) {
  for (const std::string stamp : {"frame_20121214T142255.814212", "frame_20121214T142256.332395"}) {
    const DepthFrame f = grabberFrame(stamp);
    ASSERT_FALSE(f.depth.empty());
    CloudFromDepthOptions o;
    o.normals = false;
    o.min_depth_mm = 1;
    o.max_depth_mm = 65535;
    auto ours = cloudFromDepth(f, o);
    ASSERT_TRUE(ours) << ours.error().message;
    pcl::PointCloud<pcl::PointXYZRGBA> recorded;
    ASSERT_EQ(pcl::io::loadPCDFile(kData + "/pcl/grabber_sequences/pcd/" + stamp + ".pcd", recorded), 0);
    ASSERT_EQ(recorded.size(), ours->cloud->size());
    size_t both = 0;
    for (size_t i = 0; i < recorded.size(); ++i) {
      const auto& r = recorded[i];
      const auto& p = ours->cloud->points[i];
      ASSERT_EQ(std::isfinite(r.z), std::isfinite(p.z)) << i;
      if (!std::isfinite(r.z)) continue;
      ASSERT_NEAR(p.x / 1000.0, r.x, 1e-5) << i;
      ASSERT_NEAR(p.y / 1000.0, r.y, 1e-5) << i;
      ASSERT_NEAR(p.z / 1000.0, r.z, 1e-5) << i;
      ++both;
    }
    EXPECT_GT(both, 100000u);
  }
}

// PCL's real Kinect scene (metres), its valid points through a voxel grid.
Cloud::Ptr kinectScene(double voxel_m) {
  const Cloud::Ptr recorded = load("pcl/milk_cartoon_all_small_clorox.pcd");
  Cloud::Ptr scene(new Cloud);
  for (const auto& p : recorded->points)
    if (std::isfinite(p.z)) scene->push_back(p);
  return voxelDownsample(*scene, {voxel_m}).cloud;
}

// Euclidean clustering on both cores (either side of the median x, joined across the cut): on the
// Kinect scene the same clusters, point for point, as PCL's extraction in one piece.
TEST(ReferenceData, ClustersOnTwoCoresAreTheClustersOnOne) {
  Cloud::Ptr scene = kinectScene(0.005);
  ASSERT_GT(scene->size(), 10000u);
  ClusterOptions o;
  o.tolerance_mm = 0.012;  // the cloud's unit
  o.min_points = 50;
  o.two_threads = false;
  const auto one = euclideanClusters(*scene, o);
  o.two_threads = true;
  const auto two = euclideanClusters(*scene, o);
  ASSERT_GE(one.clusters.size(), 3u);
  ASSERT_EQ(one.clusters.size(), two.clusters.size());
  std::vector<float> xs;
  for (const auto& p : scene->points) xs.push_back(p.x);
  std::nth_element(xs.begin(), xs.begin() + static_cast<long>(xs.size() / 2), xs.end());
  const float cut = xs[xs.size() / 2];
  size_t across = 0;  // clusters with points either side of the cut: joined from two halves
  for (size_t k = 0; k < one.clusters.size(); ++k) {
    const Cloud& a = *one.clusters[k];
    const Cloud& b = *two.clusters[k];
    ASSERT_EQ(a.size(), b.size()) << "cluster " << k;
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a.points[i].x, b.points[i].x) << "cluster " << k << " point " << i;
      ASSERT_EQ(a.points[i].y, b.points[i].y) << "cluster " << k << " point " << i;
      ASSERT_EQ(a.points[i].z, b.points[i].z) << "cluster " << k << " point " << i;
    }
    const auto [lo, hi] = std::minmax_element(a.points.begin(), a.points.end(),
                                              [](const Point& p, const Point& q) { return p.x < q.x; });
    if (lo->x < cut && hi->x >= cut) ++across;
  }
  EXPECT_GE(across, 1u);
}

// Groups too small to keep join the nearest cluster within attach_mm, on one core and on two; a
// group farther than that is still dropped, and two clusters never join this way.
TEST(Clusters, SmallGroupsJoinTheNearestClusterWithinReach) {
  Cloud cloud;
  const auto add = [&](float x, float y, float z) {
    Point p;
    p.x = x, p.y = y, p.z = z;
    cloud.push_back(p);
  };
  // Two patches, points 2 mm apart, 9 mm between them: 50 x 25 points, then 60 x 25 (the larger,
  // so the first cluster, has the later indices).
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 25; ++j) add(2.0f * i, 57.0f + 2.0f * j, 900);
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 25; ++j) add(2.0f * i, 2.0f * j, 900);
  for (int i = 0; i < 10; ++i) add(80.0f + 2.0f * i, -8.0f, 900);  // a row 8 mm off the larger patch
  for (int i = 0; i < 10; ++i) add(2.0f * i, -30.0f, 900);         // a row 30 mm off it
  ClusterOptions o;
  o.tolerance_mm = 6.0;
  o.min_points = 60;
  for (bool two : {false, true}) {
    o.two_threads = two;
    o.attach_mm = 0;
    const auto dropped = euclideanClusters(cloud, o);
    ASSERT_EQ(dropped.clusters.size(), 2u);
    EXPECT_EQ(dropped.clusters[0]->size() + dropped.clusters[1]->size(), 2750u);
    o.attach_mm = 10;
    const auto joined = euclideanClusters(cloud, o);
    ASSERT_EQ(joined.clusters.size(), 2u) << "two threads " << two;
    EXPECT_EQ(joined.clusters[0]->size(), 1510u);  // the larger patch and the near row
    EXPECT_EQ(joined.clusters[1]->size(), 1250u);
    for (const auto& p : joined.clusters[0]->points) EXPECT_LT(p.y, 50.0f);
  }
}

// Two parts touching at a corner come as one cluster joined by a neck a point wide: peeling the
// points with few neighbours parts them, and every point returns to its side's piece. One part
// alone, and two side by side along a whole edge, are not split. (On this regular 3 mm grid,
// points have 8 neighbours within 4.5 mm inside, 5 on an edge, 3 at a corner.)
TEST(Clusters, SplitAtANarrowNeckOnly) {
  const auto patch = [](Cloud& c, float x0, float y0, int nx, int ny) {
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        Point p;
        p.x = x0 + 3.0f * static_cast<float>(i), p.y = y0 + 3.0f * static_cast<float>(j), p.z = 900;
        c.push_back(p);
      }
  };
  NeckOptions o;
  o.radius_mm = 4.5;
  Cloud corners;
  patch(corners, 0, 0, 20, 20);    // 57 mm squares, as the voxel grid leaves a face
  patch(corners, 60, 60, 20, 20);  // its corner 4.2 mm from the first's: one cluster
  const auto pieces = splitAtNecks(corners, o);
  ASSERT_EQ(pieces.size(), 2u);
  EXPECT_EQ(pieces[0]->size(), 400u);
  EXPECT_EQ(pieces[1]->size(), 400u);
  for (const auto& piece : pieces) {
    const bool first = piece->points[0].x < 58;
    for (const auto& p : piece->points) EXPECT_EQ(p.x < 58, first);
  }
  Cloud one;
  patch(one, 0, 0, 20, 40);
  EXPECT_TRUE(splitAtNecks(one, o).empty());
  Cloud side_by_side;
  patch(side_by_side, 0, 0, 20, 20);
  patch(side_by_side, 60, 0, 20, 20);  // 3 mm apart along a whole edge
  EXPECT_TRUE(splitAtNecks(side_by_side, o).empty());
}

// Statistical outlier removal on both cores (each half of the points with its own threshold,
// against the whole cloud's neighbours): on PCL's real Kinect scene it keeps nearly the same
// points as PCL's filter in one piece, and both drop scattered flying points.
TEST(ReferenceData, OutlierRemovalOnTwoCoresKeepsWhatOneKeeps) {
  Cloud::Ptr scene = kinectScene(0.004);
  ASSERT_GT(scene->size(), 10000u);
  const size_t real = scene->size();
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> spread(-0.5f, 0.5f);
  for (int i = 0; i < 100; ++i) {  // flying points, far from any surface
    Point p;
    p.x = spread(rng);
    p.y = spread(rng);
    p.z = 8.5f + spread(rng);  // behind everything the Kinect saw
    scene->push_back(p);
  }
  OutlierOptions o;
  o.two_threads = false;
  const auto one = removeOutliers(*scene, o).cloud;
  o.two_threads = true;
  const auto two = removeOutliers(*scene, o).cloud;
  const auto flying_left = [&](const Cloud& c) {
    return std::count_if(c.points.begin(), c.points.end(), [](const Point& p) { return p.z > 7.9f; });
  };
  EXPECT_LE(flying_left(*one), 2);
  EXPECT_LE(flying_left(*two), 2);
  // The same points, give or take a few near either threshold.
  const auto key = [](const Point& p) { return std::make_tuple(p.x, p.y, p.z); };
  std::set<std::tuple<float, float, float>> kept_one;
  for (const auto& p : one->points) kept_one.insert(key(p));
  size_t common = 0;
  for (const auto& p : two->points) common += kept_one.count(key(p));
  EXPECT_GE(common, std::min(one->size(), two->size()) * 995 / 1000);
  EXPECT_NEAR(static_cast<double>(two->size()), static_cast<double>(one->size()), real * 0.005);
  EXPECT_LT(one->size(), scene->size());
}

// A block on a floor, seen from above, with one mixed pixel on its edge, a speck in front of the
// floor, and a ramp steeper than the tolerance: the mixed pixel goes onto the block's top, the speck
// is dropped, and every other pixel (the ramp too) stays as measured.
TEST(CloudFromDepth, PutsMixedPixelsOnTheNearerSurfaceAndDropsSpecks) {
  DepthFrame f;
  f.intrinsics.width = 64, f.intrinsics.height = 48;
  f.intrinsics.fx = f.intrinsics.fy = 60, f.intrinsics.cx = 32, f.intrinsics.cy = 24;
  const auto at = [&](int u, int v) { return static_cast<size_t>(v) * 64 + static_cast<size_t>(u); };
  f.depth.assign(64 * 48, 1000);
  for (int v = 15; v < 35; ++v)
    for (int u = 20; u < 40; ++u) f.depth[at(u, v)] = 950;
  for (int v = 0; v < 48; ++v)  // 12 mm a pixel, the whole image high
    for (int u = 45; u < 60; ++u) f.depth[at(u, v)] = static_cast<uint16_t>(1000 - 12 * (u - 45));
  f.depth[at(39, 25)] = 965;  // the block's right edge, between its top and the floor
  f.depth[at(10, 10)] = 700;  // nothing near it
  CloudFromDepthOptions o;
  o.normals = false;
  const auto raw = cloudFromDepth(f, o);
  o.flying_pixel_mm = 10;
  const auto fixed = cloudFromDepth(f, o);
  ASSERT_TRUE(raw && fixed);
  EXPECT_FLOAT_EQ(raw->cloud->points[at(39, 25)].z, 965.0f);  // off, every pixel is kept as measured
  EXPECT_EQ(raw->mixed_repaired + raw->mixed_dropped, 0u);
  EXPECT_EQ(fixed->mixed_repaired, 1u);
  EXPECT_EQ(fixed->mixed_dropped, 1u);
  EXPECT_EQ(fixed->valid_points, raw->valid_points - 1);
  const Point& moved = fixed->cloud->points[at(39, 25)];
  EXPECT_FLOAT_EQ(moved.z, 950.0f);
  EXPECT_NEAR(moved.x, (39 - 32) * 950.0 / 60, 1e-3);  // along its own ray
  EXPECT_FALSE(std::isfinite(fixed->cloud->points[at(10, 10)].z));
  for (size_t i = 0; i < f.depth.size(); ++i) {
    if (i == at(39, 25) || i == at(10, 10)) continue;
    ASSERT_EQ(raw->cloud->points[i].z, fixed->cloud->points[i].z) << "pixel " << i % 64 << ", " << i / 64;
  }
}

// On a real Kinect frame the pass touches few pixels, and only where the depth jumps.
TEST(CloudFromDepth, TouchesFewPixelsOfARealFrameAllAtDepthEdges) {
  const DepthFrame f = grabberFrame("frame_20121214T142255.814212");
  ASSERT_FALSE(f.depth.empty());
  CloudFromDepthOptions o;
  o.normals = false;
  o.flying_pixel_mm = 10;
  const auto r = cloudFromDepth(f, o);
  ASSERT_TRUE(r);
  const size_t touched = r->mixed_repaired + r->mixed_dropped;
  EXPECT_GT(touched, 0u);
  EXPECT_LT(touched, r->valid_points / 50);
  const int w = f.intrinsics.width;
  for (int v = 1; v + 1 < f.intrinsics.height; ++v)
    for (int u = 1; u + 1 < w; ++u) {
      const size_t i = static_cast<size_t>(v * w + u);
      if (f.depth[i] == 0 || (std::isfinite(r->cloud->points[i].z) && r->cloud->points[i].z == f.depth[i])) continue;
      int jump = 0;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) jump = std::max(jump, std::abs(f.depth[static_cast<size_t>((v + dv) * w + u + du)] - f.depth[i]));
      ASSERT_GT(jump, 10) << "pixel " << u << ", " << v << " changed on a smooth surface";
    }
  std::printf("real frame: %zu of %zu pixels put on the nearer surface, %zu dropped\n", r->mixed_repaired, r->valid_points,
              r->mixed_dropped);
}

// Normals are computed in two bands of rows on the two cores: on a real frame, every pixel's
// normal and curvature are exactly those of the whole image in one piece.
// A camera's pixel rays kept between frames give the cloud computed afresh; a table made for other
// intrinsics is not used.
TEST(ReferenceData, KeptPixelRaysGiveTheSameCloud) {
  DepthFrame f = grabberFrame("frame_20121214T142255.814212");
  ASSERT_FALSE(f.depth.empty());
  f.intrinsics.k1 = 0.09, f.intrinsics.k2 = -0.27, f.intrinsics.k3 = 0.09;  // a Kinect V2's lens, roughly
  CloudFromDepthOptions o;
  o.normals = false;
  const auto fresh = cloudFromDepth(f, o);
  CameraIntrinsics other = f.intrinsics;
  other.k1 = 0;
  for (const auto& rays : {pixelRays(f.intrinsics), pixelRays(other)}) {
    o.rays = rays;
    const auto kept = cloudFromDepth(f, o);
    ASSERT_TRUE(fresh && kept);
    ASSERT_EQ(fresh->valid_points, kept->valid_points);
    size_t compared = 0;
    for (size_t i = 0; i < fresh->cloud->size(); ++i) {
      const auto& a = fresh->cloud->points[i];
      const auto& b = kept->cloud->points[i];
      if (!std::isfinite(a.z)) continue;
      ASSERT_EQ(a.x, b.x) << "pixel " << i;
      ASSERT_EQ(a.y, b.y) << "pixel " << i;
      ++compared;
    }
    EXPECT_GT(compared, fresh->cloud->size() / 2);
  }
  EXPECT_FALSE(pixelRays(other)->fits(f.intrinsics));
}

// Bit for bit the same normal.
testing::AssertionResult sameNormal(const Point& a, const Point& b) {
  if (a.normal_x == b.normal_x && a.normal_y == b.normal_y && a.normal_z == b.normal_z) return testing::AssertionSuccess();
  return testing::AssertionFailure() << "normal (" << a.normal_x << ", " << a.normal_y << ", " << a.normal_z << ") against ("
                                     << b.normal_x << ", " << b.normal_y << ", " << b.normal_z << ")";
}

TEST(ReferenceData, NormalsInTwoBandsEqualTheWholeImages) {
  const DepthFrame f = grabberFrame("frame_20121214T142255.814212");
  ASSERT_FALSE(f.depth.empty());
  CloudFromDepthOptions o;
  o.two_threads = false;
  auto whole = cloudFromDepth(f, o);
  o.two_threads = true;
  // Nor a word on stderr: a band of rows is no projective image, and PCL's default neighbour search
  // for an organized cloud (which integral-image normals never use) says so at every frame.
  testing::internal::CaptureStderr();
  auto bands = cloudFromDepth(f, o);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  ASSERT_TRUE(whole && bands);
  size_t with_normal = 0;
  for (size_t i = 0; i < whole->cloud->size(); ++i) {
    const auto& a = whole->cloud->points[i];
    const auto& b = bands->cloud->points[i];
    ASSERT_EQ(std::isfinite(a.normal_x), std::isfinite(b.normal_x)) << "pixel " << i;
    if (!std::isfinite(a.normal_x)) continue;
    ++with_normal;
    ASSERT_TRUE(sameNormal(a, b)) << "pixel " << i;
    ASSERT_TRUE(a.curvature == b.curvature || (std::isnan(a.curvature) && std::isnan(b.curvature))) << "pixel " << i;
  }
  EXPECT_GT(with_normal, whole->cloud->size() / 2);
}

// Normals only around a region of interest: there the whole image's, bit for bit, in one band or
// two; outside the rectangle around the region's pixels, none.
TEST(ReferenceData, NormalsAroundARegionAreTheWholeImagesThere) {
  const DepthFrame f = grabberFrame("frame_20121214T142255.814212");
  ASSERT_FALSE(f.depth.empty());
  CloudFromDepthOptions o;
  auto whole = cloudFromDepth(f, o);
  ASSERT_TRUE(whole);
  Box region;  // a block of the scene off to one side of the camera's axis
  region.min_mm = Eigen::Vector3d(50, -200, 0);
  region.max_mm = Eigen::Vector3d(350, 100, 1e9);
  o.normals_within = region;
  for (bool two : {false, true}) {
    o.two_threads = two;
    auto part = cloudFromDepth(f, o);
    ASSERT_TRUE(part);
    const auto w = static_cast<size_t>(f.intrinsics.width);
    size_t u0 = w, u1 = 0, v0 = SIZE_MAX, v1 = 0, inside = 0, checked = 0, dropped = 0;
    for (size_t i = 0; i < whole->cloud->size(); ++i) {
      const auto& p = whole->cloud->points[i];
      if (!std::isfinite(p.z) || p.x < 50 || p.x > 350 || p.y < -200 || p.y > 100) continue;
      ++inside;
      u0 = std::min(u0, i % w), u1 = std::max(u1, i % w), v0 = std::min(v0, i / w), v1 = std::max(v1, i / w);
    }
    ASSERT_GT(inside, 1000u);
    for (size_t i = 0; i < whole->cloud->size(); ++i) {
      const auto& a = whole->cloud->points[i];
      const auto& b = part->cloud->points[i];
      const size_t u = i % w, v = i / w;
      if (u < u0 || u > u1 || v < v0 || v > v1) {
        ASSERT_FALSE(std::isfinite(b.normal_x)) << "pixel " << i << " is outside the region's rectangle";
        dropped += std::isfinite(a.normal_x);
        continue;
      }
      ASSERT_EQ(std::isfinite(a.normal_x), std::isfinite(b.normal_x)) << "pixel " << i;
      if (!std::isfinite(a.normal_x)) continue;
      ++checked;
      ASSERT_TRUE(sameNormal(a, b)) << "pixel " << i;
    }
    EXPECT_GT(checked, inside / 2);
    EXPECT_GT(dropped, whole->cloud->size() / 2) << "most of the image gets no normal";
  }
}

}  // namespace
}  // namespace picker::perception

namespace picker::perception {
namespace {

// Purity of a segmentation against the MOSD labels: for each segment, the share of its points
// that belong to its most common object (label / 10; labels below 20 are table or no data).
struct Purity {
  int segments = 0, mixed = 0;  // mixed: below 90 % one object
  double worst = 1.0;
};

Purity purity(const std::vector<Cloud::Ptr>& segments, const pcl::PointCloud<pcl::PointXYZRGBL>& labelled,
              const pcl::search::KdTree<pcl::PointXYZ>& tree) {
  Purity p;
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  for (const auto& s : segments) {
    std::map<int, int> objects;
    int total = 0;
    for (const auto& q : s->points) {
      if (tree.nearestKSearch(pcl::PointXYZ(q.x / 1000.0f, q.y / 1000.0f, q.z / 1000.0f), 1, idx, d2) != 1) continue;
      const int label = static_cast<int>(labelled[static_cast<size_t>(idx[0])].label);
      if (label < 20) continue;  // table
      ++objects[label / 10];
      ++total;
    }
    if (total < 50) continue;
    int top = 0;
    for (const auto& [o, n] : objects) top = std::max(top, n);
    const double share = static_cast<double>(top) / total;
    ++p.segments;
    p.mixed += share < 0.9;
    p.worst = std::min(p.worst, share);
  }
  return p;
}

TEST(ReferenceData, RegionGrowingSplitsStackedBoxesThatEuclideanClusteringMerges) {
  // MOSD test16: real Kinect scene of stacked boxes with a per-point object label.
  pcl::PointCloud<pcl::PointXYZRGBL> labelled;
  ASSERT_EQ(pcl::io::loadPCDFile(kData + "/mosd/test/test16.pcd", labelled), 0);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::PointXYZRGBL> valid;
  Cloud::Ptr cloud(new Cloud);
  for (const auto& p : labelled.points) {
    if (!std::isfinite(p.z)) continue;
    valid.push_back(p);
    xyz->push_back(pcl::PointXYZ(p.x, p.y, p.z));
    Point q;
    q.getVector3fMap() = p.getVector3fMap() * 1000.0f;
    cloud->push_back(q);
  }
  pcl::search::KdTree<pcl::PointXYZ> tree;
  tree.setInputCloud(xyz);
  auto voxel = voxelDownsample(*cloud, {4.0});
  estimateNormals(*voxel.cloud, 15);
  PlaneOptions po;
  po.threshold_mm = 10.0;
  const auto table = fitPlane(*voxel.cloud, po);
  ASSERT_TRUE(table.found);
  const auto above = abovePlane(*voxel.cloud, table.coefficients, 15.0);

  ClusterOptions eo;
  eo.tolerance_mm = 8.0;
  eo.min_points = 50;
  const auto euclid = euclideanClusters(*above.cloud, eo);
  RegionGrowingOptions ro;
  ro.min_points = 50;
  const auto grown = regionGrowingClusters(*above.cloud, ro);
  const Purity pe = purity(euclid.clusters, valid, tree), pr = purity(grown.clusters, valid, tree);
  std::printf("Euclidean: %d segments, %d mixing objects (worst %.0f %%), %.0f ms; region growing: %d segments, "
              "%d mixing (worst %.0f %%), %.0f ms\n",
              pe.segments, pe.mixed, 100 * pe.worst, euclid.elapsed_ms, pr.segments, pr.mixed, 100 * pr.worst,
              grown.elapsed_ms);
  EXPECT_GE(pe.mixed, 1) << "stacked boxes touch: distance alone merges them";
  EXPECT_EQ(pr.mixed, 0) << "every region lies on one box";
  EXPECT_GE(pr.segments, pe.segments);
}

}  // namespace
}  // namespace picker::perception
