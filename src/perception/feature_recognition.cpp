#include "perception/feature_recognition.hpp"

#include <pcl/common/transforms.h>
#include <pcl/features/board.h>
#include <pcl/features/fpfh_omp.h>
#include <pcl/features/shot_omp.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/keypoints/iss_3d.h>
#include <pcl/recognition/cg/geometric_consistency.h>
#include <pcl/recognition/cg/hough_3d.h>
#include <pcl/recognition/impl/cg/hough_3d.hpp>  // PointNormal is not among the precompiled types

#include <algorithm>
#include <chrono>
#include <unordered_set>

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

template <typename Descriptor>
typename pcl::PointCloud<Descriptor>::Ptr describe(const Cloud::Ptr& keypoints, const Cloud::Ptr& surface,
                                                  const FeatureOptions& o) {
  typename pcl::PointCloud<Descriptor>::Ptr out(new pcl::PointCloud<Descriptor>);
  auto run = [&](auto&& est) {
    est.setRadiusSearch(o.descriptor_radius_mm);
    est.setInputCloud(keypoints);
    est.setInputNormals(surface);
    est.setSearchSurface(surface);
    est.compute(*out);
  };
  if constexpr (std::is_same_v<Descriptor, pcl::SHOT352>)
    run(pcl::SHOTEstimationOMP<Point, Point, pcl::SHOT352>(2));
  else
    run(pcl::FPFHEstimationOMP<Point, Point, pcl::FPFHSignature33>(2));
  return out;
}

template <typename Descriptor>
bool finite(const Descriptor& d) {
  if constexpr (std::is_same_v<Descriptor, pcl::SHOT352>) return std::isfinite(d.descriptor[0]);
  else return std::isfinite(d.histogram[0]);
}

// Each scene descriptor's nearest model descriptor, kept when close enough.
template <typename Descriptor>
pcl::CorrespondencesPtr match(const typename pcl::PointCloud<Descriptor>::Ptr& model,
                              const typename pcl::PointCloud<Descriptor>::Ptr& scene, double max_distance) {
  pcl::CorrespondencesPtr corr(new pcl::Correspondences);
  if (model->empty() || scene->empty()) return corr;
  pcl::KdTreeFLANN<Descriptor> tree;
  tree.setInputCloud(model);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  for (size_t i = 0; i < scene->size(); ++i) {
    if (!finite((*scene)[i])) continue;
    if (tree.nearestKSearch((*scene)[i], 1, idx, d2) == 1 && d2[0] < max_distance)
      corr->push_back(pcl::Correspondence(idx[0], static_cast<int>(i), d2[0]));
  }
  return corr;
}

pcl::PointCloud<pcl::ReferenceFrame>::Ptr referenceFrames(const Cloud::Ptr& keypoints, const Cloud::Ptr& surface,
                                                         double radius) {
  pcl::PointCloud<pcl::ReferenceFrame>::Ptr rf(new pcl::PointCloud<pcl::ReferenceFrame>);
  pcl::BOARDLocalReferenceFrameEstimation<Point, Point, pcl::ReferenceFrame> est;
  est.setFindHoles(true);
  est.setRadiusSearch(radius);
  est.setInputCloud(keypoints);
  est.setInputNormals(surface);
  est.setSearchSurface(surface);
  est.compute(*rf);
  return rf;
}

}  // namespace

Cloud::Ptr issKeypoints(const Cloud& cloud, const FeatureOptions& o) {
  Cloud::Ptr in(new Cloud(cloud));
  Cloud::Ptr out(new Cloud);
  pcl::ISSKeypoint3D<Point, Point, Point> iss;
  iss.setSearchMethod(pcl::search::KdTree<Point>::Ptr(new pcl::search::KdTree<Point>));
  iss.setSalientRadius(o.iss_salient_radius_mm);
  iss.setNonMaxRadius(o.iss_non_max_radius_mm);
  iss.setThreshold21(0.975);
  iss.setThreshold32(0.975);
  iss.setMinNeighbors(o.iss_min_neighbors);
  iss.setNumberOfThreads(2);
  iss.setInputCloud(in);
  iss.compute(*out);
  // ISS returns positions only; the keypoints take the normals of their nearest surface points.
  pcl::search::KdTree<Point> tree;
  tree.setInputCloud(in);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  for (auto& k : out->points)
    if (tree.nearestKSearch(k, 1, idx, d2) == 1) k = (*in)[idx[0]];
  return out;
}

Expected<FeatureModel> buildFeatureModel(const PartModel& model, const FeatureOptions& o) {
  FeatureModel f;
  f.keypoints = issKeypoints(*model.points, o);
  if (f.keypoints->size() < 3)
    return Error{"feature recognition: model " + model.name + " gives only " + std::to_string(f.keypoints->size()) +
                 " ISS keypoints; lower perception feature radii"};
  if (o.descriptor == Descriptor::kShot) f.shot = describe<pcl::SHOT352>(f.keypoints, model.points, o);
  else f.fpfh = describe<pcl::FPFHSignature33>(f.keypoints, model.points, o);
  if (o.grouping == Grouping::kHough) f.lrf = referenceFrames(f.keypoints, model.points, o.lrf_radius_mm);
  return f;
}

FeatureRecognitionResult recognizeByFeatures(const Cloud& scene_in, const PartModel& model,
                                             const FeatureModel& features, const FeatureOptions& o) {
  const auto t0 = Clock::now();
  FeatureRecognitionResult r;
  Cloud::Ptr scene(new Cloud);
  for (const auto& p : scene_in.points)
    if (std::isfinite(p.x) && std::isfinite(p.normal_x)) scene->push_back(p);
  if (scene->size() < 10) {
    r.elapsed_ms = msSince(t0);
    return r;
  }
  auto t = Clock::now();
  Cloud::Ptr keys = issKeypoints(*scene, o);
  r.scene_keypoints = keys->size();
  r.keypoints_ms = msSince(t);

  t = Clock::now();
  pcl::CorrespondencesPtr corr;
  if (o.descriptor == Descriptor::kShot) {
    auto d = describe<pcl::SHOT352>(keys, scene, o);
    r.descriptors_ms = msSince(t);
    t = Clock::now();
    corr = match<pcl::SHOT352>(features.shot, d, o.max_descriptor_distance);
  } else {
    auto d = describe<pcl::FPFHSignature33>(keys, scene, o);
    r.descriptors_ms = msSince(t);
    t = Clock::now();
    corr = match<pcl::FPFHSignature33>(features.fpfh, d, o.max_descriptor_distance);
  }
  r.correspondences = corr->size();
  r.matching_ms = msSince(t);

  t = Clock::now();
  std::vector<Eigen::Matrix4f, Eigen::aligned_allocator<Eigen::Matrix4f>> poses;
  std::vector<pcl::Correspondences> groups;
  if (corr->size() >= 3) {
    if (o.grouping == Grouping::kGeometricConsistency) {
      pcl::GeometricConsistencyGrouping<Point, Point> gc;
      gc.setGCSize(o.group_size_mm);
      gc.setGCThreshold(o.group_threshold);
      gc.setInputCloud(features.keypoints);
      gc.setSceneCloud(keys);
      gc.setModelSceneCorrespondences(corr);
      gc.recognize(poses, groups);
    } else {
      auto scene_rf = referenceFrames(keys, scene, o.lrf_radius_mm);
      pcl::Hough3DGrouping<Point, Point, pcl::ReferenceFrame, pcl::ReferenceFrame> h;
      h.setHoughBinSize(o.group_size_mm);
      h.setHoughThreshold(o.group_threshold);
      h.setUseInterpolation(true);
      h.setUseDistanceWeight(false);
      h.setInputCloud(features.keypoints);
      h.setInputRf(features.lrf);
      h.setSceneCloud(keys);
      h.setSceneRf(scene_rf);
      h.setModelSceneCorrespondences(corr);
      h.recognize(poses, groups);
    }
  }
  r.grouping_ms = msSince(t);

  // Strongest groups first; each hypothesis refined by ICP of the model onto the scene near it.
  std::vector<size_t> order(poses.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return groups[a].size() > groups[b].size(); });
  if (order.size() > static_cast<size_t>(o.max_hypotheses)) order.resize(static_cast<size_t>(o.max_hypotheses));
  r.hypotheses = static_cast<int>(order.size());

  t = Clock::now();
  pcl::search::KdTree<Point> scene_tree;
  scene_tree.setInputCloud(scene);
  struct Candidate {
    FeatureMatch m;
    std::vector<int> explained;  // scene point indices
  };
  std::vector<Candidate> cands;
  for (size_t gi : order) {
    Pose pose(poses[gi].cast<double>());
    // The scene near the hypothesis is ICP's target.
    const Eigen::Vector3f c = (pose * model.centroid).cast<float>();
    Point centre;
    centre.getVector3fMap() = c;
    std::vector<int> near;
    std::vector<float> near_d2;
    scene_tree.radiusSearch(centre, static_cast<float>(model.radius_mm * 1.2), near, near_d2);
    if (near.size() < 10) continue;
    Cloud::Ptr region(new Cloud);
    for (int i : near) region->push_back((*scene)[i]);
    // A subsample of the model drives ICP (every point still counts for support below).
    Cloud::Ptr sparse(new Cloud), placed(new Cloud);
    const size_t step = std::max<size_t>(1, model.points->size() / static_cast<size_t>(o.icp_source_points));
    for (size_t i = 0; i < model.points->size(); i += step) sparse->push_back((*model.points)[i]);
    pcl::transformPointCloudWithNormals(*sparse, *placed, pose.matrix().cast<float>());
    const IcpResult fit = icp(*placed, *region, o.icp);
    pose = Pose(fit.target_T_source) * pose;
    // Support: the model (or its camera-facing side) with scene points at hand.
    Cloud::Ptr check = o.visible_side_only ? visibleSide(model, pose) : Cloud::Ptr(new Cloud);
    if (!o.visible_side_only) pcl::transformPointCloudWithNormals(*model.points, *check, pose.matrix().cast<float>());
    if (check->empty()) continue;
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    size_t in = 0;
    double sum = 0;
    std::unordered_set<int> explained;
    for (const auto& p : check->points) {
      if (scene_tree.nearestKSearch(p, 1, idx, d2) == 1 && d2[0] <= o.inlier_mm * o.inlier_mm) {
        ++in;
        sum += d2[0];
        explained.insert(idx[0]);
      }
    }
    Candidate cand;
    cand.m.camera_T_part = pose;
    cand.m.correspondences = static_cast<int>(groups[gi].size());
    cand.m.support = static_cast<double>(in) / static_cast<double>(check->size());
    cand.m.rmse_mm = in ? std::sqrt(sum / static_cast<double>(in)) : 1e9;
    cand.m.converged = fit.converged;
    cand.explained.assign(explained.begin(), explained.end());
    cands.push_back(std::move(cand));
  }
  r.refine_ms = msSince(t);

  t = Clock::now();
  std::sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) { return a.m.support > b.m.support; });
  std::unordered_set<int> taken;
  for (auto& c : cands) {
    if (c.m.support < o.min_support || c.explained.empty()) {
      ++r.rejected;
      continue;
    }
    size_t overlap = 0;
    for (int i : c.explained) overlap += taken.count(i);
    if (static_cast<double>(overlap) / static_cast<double>(c.explained.size()) > o.max_explained_overlap) {
      ++r.rejected;
      continue;
    }
    taken.insert(c.explained.begin(), c.explained.end());
    r.instances.push_back(c.m);
  }
  r.verify_ms = msSince(t);
  r.elapsed_ms = msSince(t0);
  return r;
}

}  // namespace picker::perception
