// The sorting cell's pipeline (ISS3D, SHOT, geometric consistency, ICP, verification) on PCL's
// real Kinect scene: the milk carton at its published pose (tests/data/MANIFEST.md).
#include "perception/feature_recognition.hpp"

#include <gtest/gtest.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/common/transforms.h>
#include <pcl/io/pcd_io.h>

#include <chrono>

namespace picker::perception {
namespace {

const std::string kData = PICKER_DATA_DIR;

// A PCD in metres as a cloud in millimetres, without the points that have no data.
Cloud::Ptr loadMm(const std::string& rel) {
  pcl::PointCloud<pcl::PointXYZ> xyz;
  EXPECT_EQ(pcl::io::loadPCDFile(kData + "/" + rel, xyz), 0) << rel;
  Cloud::Ptr c(new Cloud);
  for (const auto& p : xyz.points) {
    if (!std::isfinite(p.z)) continue;
    Point q;
    q.getVector3fMap() = p.getVector3fMap() * 1000.0f;
    c->push_back(q);
  }
  return c;
}

Cloud::Ptr voxel(const Cloud::Ptr& in, float leaf_mm) {
  Cloud::Ptr out(new Cloud);
  pcl::VoxelGrid<Point> v;
  v.setInputCloud(in);
  v.setLeafSize(leaf_mm, leaf_mm, leaf_mm);
  v.filter(*out);
  return out;
}

// Normals of a model cut from a capture: away from its centroid (its frame is not the camera's).
void orientOutwards(Cloud& c) {
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  for (const auto& p : c.points) centroid += p.getVector3fMap();
  centroid /= static_cast<float>(c.size());
  for (auto& p : c.points) {
    Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    if (n.dot(p.getVector3fMap() - centroid) < 0) {
      p.normal_x = -n.x();
      p.normal_y = -n.y();
      p.normal_z = -n.z();
    }
  }
}

// MANIFEST.md gives the carton at R = [0.968 -0.148 0.201; ...], t = (-0.171, -0.204, 0.043) m,
// PCL's tutorial output. In these files the model is a cut of this very scene: every one of its
// 13,704 points lies within 5 mm of a scene point at the identity pose and none at the published
// one. The test moves the model by a known transform first, so the answer is that transform's
// inverse and the pipeline starts nowhere near it.
Pose knownMove() { return poseFromXyzRpyDeg({250, -120, 80}, {35, -20, 60}); }

struct Method {
  std::string descriptor, grouping;
  double max_descriptor_distance;
};

class MilkCarton : public ::testing::TestWithParam<Method> {};

TEST_P(MilkCarton, IsFoundWhereItIs) {
  Cloud::Ptr cut = voxel(loadMm("pcl/milk.pcd"), 3.0f);
  Cloud::Ptr model_pts(new Cloud);
  pcl::transformPointCloud(*cut, *model_pts, knownMove().matrix().cast<float>());
  estimateNormals(*model_pts, 12);
  orientOutwards(*model_pts);
  const PartModel model = modelFromCloud("milk", model_pts, Symmetry::kNone);
  Cloud::Ptr all = voxel(loadMm("pcl/milk_cartoon_all_small_clorox.pcd"), 3.0f);
  estimateNormals(*all, 12);  // towards the camera at the origin
  // The table goes first, as in the station's pipeline.
  PlaneOptions po;
  po.threshold_mm = 8.0;
  const auto table = fitPlane(*all, po);
  ASSERT_TRUE(table.found);
  Cloud::Ptr scene = abovePlane(*all, table.coefficients, 10.0).cloud;

  FeatureOptions o;
  o.descriptor = *parseName<Descriptor>(GetParam().descriptor);
  o.grouping = *parseName<Grouping>(GetParam().grouping);
  o.max_descriptor_distance = GetParam().max_descriptor_distance;
  o.visible_side_only = false;  // the model is itself one view of the carton
  o.min_support = 0.6;
  auto features = buildFeatureModel(model, o);
  ASSERT_TRUE(features) << features.error().message;
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = recognizeByFeatures(*scene, model, features.value(), o);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%s + %s: %zu model keypoints, %zu scene keypoints, %zu correspondences, %d hypotheses, %zu verified, "
              "%.0f ms (keypoints %.0f, descriptors %.0f, matching %.0f, grouping %.0f, refine %.0f)\n",
              name(o.descriptor), name(o.grouping), features->keypoints->size(), r.scene_keypoints, r.correspondences, r.hypotheses,
              r.instances.size(), ms, r.keypoints_ms, r.descriptors_ms, r.matching_ms, r.grouping_ms, r.refine_ms);
  ASSERT_FALSE(r.instances.empty());
  const Pose truth = knownMove().inverse();
  const Pose& found = r.instances.front().camera_T_part;
  const double dt = (found.translation() - truth.translation()).norm();
  const double da = Eigen::AngleAxisd(found.linear().transpose() * truth.linear()).angle() * 180 / M_PI;
  std::printf("milk carton: %.1f mm and %.2f deg from its pose, support %.2f, RMSE %.2f mm\n", dt, da,
              r.instances.front().support, r.instances.front().rmse_mm);
  EXPECT_LT(dt, 10.0);
  EXPECT_LT(da, 5.0);
  // Exactly one carton in the scene: every other verified hypothesis is the same one.
  for (size_t i = 1; i < r.instances.size(); ++i)
    EXPECT_LT((r.instances[i].camera_T_part.translation() - found.translation()).norm(), 10.0) << i;
}

INSTANTIATE_TEST_SUITE_P(Methods, MilkCarton,
                         ::testing::Values(Method{"shot", "gc", 0.25}, Method{"shot", "hough", 0.25},
                                           Method{"fpfh", "gc", 200}),
                         [](const auto& info) { return info.param.descriptor + "_" + info.param.grouping; });

}  // namespace
}  // namespace picker::perception
