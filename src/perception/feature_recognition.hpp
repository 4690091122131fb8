#pragma once
// Recognition by the sorting cell's method: ISS3D keypoints, SHOT descriptors (FPFH as option)
// on model and scene, nearest-neighbour matching in descriptor space (kd-tree), correspondence
// grouping by geometric consistency (Hough 3D voting as option), ICP refinement of every
// hypothesis, then hypothesis verification.
//
// Verification is ours, not PCL's: PCL 1.13.0's GlobalHypothesesVerification rejects every
// hypothesis (addModel tests isNormalFinite the wrong way round) and the z-buffer occlusion step
// it shares with GreedyVerification reads an uninitialised buffer. Each refined hypothesis is
// scored by the share of its model (or of its camera-facing side) that scene points support and
// by its RMSE; hypotheses are accepted greedily, best first, unless most of the scene points they
// explain are already explained by an accepted one.
#include <pcl/point_types.h>

#include <string>
#include <vector>

#include "perception/cloud_stages.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {

struct FeatureOptions {
  // ISS3D: saliency and non-maximum-suppression radii, and the neighbour count a keypoint needs.
  double iss_salient_radius_mm = 12.0;
  double iss_non_max_radius_mm = 8.0;
  int iss_min_neighbors = 5;
  Descriptor descriptor = Descriptor::kShot;
  double descriptor_radius_mm = 25.0;
  // Descriptor matches kept: squared L2 distance below this (SHOT is normalised: 0.25 as in PCL's
  // tutorial; FPFH sub-histograms sum to 100 each, so its distances are larger: 200 works).
  double max_descriptor_distance = 0.25;
  Grouping grouping = Grouping::kGeometricConsistency;
  double group_size_mm = 10.0;
  int group_threshold = 5;
  double lrf_radius_mm = 20.0;  // hough: BOARD local reference frames
  // Refinement and verification.
  IcpOptions icp{.max_correspondence = 10.0, .iterations = 50, .point_to_plane = false, .inlier = 3.0};
  int icp_source_points = 500;  // model subsample that drives ICP
  double inlier_mm = 4.0;
  double min_support = 0.5;       // share of the (visible) model supported by the scene
  bool visible_side_only = true;  // a full CAD model: only its camera-facing side can be seen
  double max_explained_overlap = 0.5;
  int max_hypotheses = 10;  // the groups with most correspondences are refined
};

// Keypoints and descriptors of a model, computed once at start-up.
struct FeatureModel {
  Cloud::Ptr keypoints;
  pcl::PointCloud<pcl::SHOT352>::Ptr shot;
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr fpfh;
  pcl::PointCloud<pcl::ReferenceFrame>::Ptr lrf;
};

struct FeatureMatch {
  Pose camera_T_part = Pose::Identity();
  int correspondences = 0;  // in its group
  double support = 0, rmse_mm = 0;
  bool converged = false;
};

struct FeatureRecognitionResult : StageTime {
  std::vector<FeatureMatch> instances;  // verified, best first
  size_t scene_keypoints = 0, correspondences = 0;
  int hypotheses = 0, rejected = 0;
  double keypoints_ms = 0, descriptors_ms = 0, matching_ms = 0, grouping_ms = 0, refine_ms = 0, verify_ms = 0;
};

// Keypoints on a cloud with normals (ISS3D), and their descriptors against the whole cloud.
Cloud::Ptr issKeypoints(const Cloud& cloud, const FeatureOptions& o);

Expected<FeatureModel> buildFeatureModel(const PartModel& model, const FeatureOptions& o);

// `scene`: points with normals, camera frame, mm (the floor removed is faster and safer).
FeatureRecognitionResult recognizeByFeatures(const Cloud& scene, const PartModel& model, const FeatureModel& features,
                                             const FeatureOptions& o);

}  // namespace picker::perception
