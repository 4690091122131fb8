#pragma once
// Point-cloud stages as free functions: Result stage(const Input&, const Options&). Every result
// carries its output, quality figures and elapsed time. Units: millimetres, camera frame
// (x right, y down, z forward) unless a frame is named.
#include <pcl/ModelCoefficients.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "camera/camera.hpp"
#include "core/config.hpp"
#include "core/pose.hpp"

namespace picker::perception {

using Point = pcl::PointNormal;
using Cloud = pcl::PointCloud<Point>;

struct StageTime {
  double elapsed_ms = 0;
};
// Milliseconds since t0, for the stages' elapsed_ms and the pipeline's timing.
inline double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Each pixel's undistorted ray (x/z, y/z), row by row, for one camera's intrinsics: the same
// for every frame of a camera, so a caller keeps it (with distortion it costs about 20 ms).
struct PixelRays {
  CameraIntrinsics intrinsics;
  std::vector<Eigen::Vector2f> xy;
  bool fits(const CameraIntrinsics& k) const;
};
std::shared_ptr<const PixelRays> pixelRays(const CameraIntrinsics& k);
// A camera-frame point's pixel, with the camera's lens distortion (the Brown-Conrady model);
// false when it lies behind the camera or outside the image.
bool projectToPixel(const CameraIntrinsics& k, const Eigen::Vector3f& p, int& u, int& v);

// An axis-aligned box of a frame: frame_T_camera maps camera points into it.
struct Box {
  Pose frame_T_camera = Pose::Identity();
  Eigen::Vector3d min_mm{-1e9, -1e9, -1e9}, max_mm{1e9, 1e9, 1e9};
};

// 1. Depth image to an organized cloud with normals (integral-image normals); no data -> NaN.
struct CloudFromDepthOptions {
  double min_depth_mm = 100, max_depth_mm = 10000;
  bool normals = true;
  bool two_threads = true;  // normals in two bands of rows, one per core (the same result)
  std::shared_ptr<const PixelRays> rays;  // used when it fits the frame's intrinsics
  // Normals only where they are used: in the image rectangle around the pixels whose points lie
  // in this box (a region of interest), the same there as the whole image's; NaN elsewhere.
  std::optional<Box> normals_within;
  // Mixed ("flying") pixels: a time-of-flight pixel that straddles an edge reports a depth
  // between the near surface and the far one, a point in the air behind the edge. A pixel with
  // fewer than two of its 8 neighbours within this depth of its own, and on no ramp steep enough
  // to measure, goes onto the nearer surface it borders, or is dropped when it borders none; 0
  // keeps every pixel as measured.
  double flying_pixel_mm = 0;
};
struct CloudResult : StageTime {
  Cloud::Ptr cloud;
  size_t valid_points = 0;
  size_t mixed_repaired = 0, mixed_dropped = 0;  // flying pixels put on the nearer surface, or dropped
};
Expected<CloudResult> cloudFromDepth(const DepthFrame& frame, const CloudFromDepthOptions& options);

// Normals for an unorganized cloud (k nearest neighbours, oriented towards the camera).
void estimateNormals(Cloud& cloud, int k);

// 2. Keep points inside an axis-aligned box of a frame.
struct CropOptions : Box {
  bool keep_organized = false;  // points outside become NaN instead of being dropped
};
struct CropResult : StageTime {
  Cloud::Ptr cloud;
};
CropResult cropBox(const Cloud& in, const CropOptions& options);

struct VoxelOptions {
  double leaf_mm = 2.5;
};
CropResult voxelDownsample(const Cloud& in, const VoxelOptions& options);

struct OutlierOptions {
  int mean_k = 12;
  double stddev_mul = 2.0;
  // Every other point's neighbours searched on the second core: each half's mean distances give its
  // own threshold, a near-equal estimate of the whole cloud's.
  bool two_threads = true;
};
CropResult removeOutliers(const Cloud& in, const OutlierOptions& options);

// 3. Dominant plane by MSAC (RANSAC as option).
struct PlaneOptions {
  double threshold_mm = 3.0;
  bool ransac = false;
  int max_iterations = 500;
  // When set, only planes whose normal is within max_angle_deg of this axis are accepted.
  std::optional<Eigen::Vector3d> axis;
  double max_angle_deg = 15.0;
  // Larger clouds: the consensus search runs on an even subsample of this many points, then every
  // point within the threshold of the plane found is an inlier.
  size_t max_fit_points = 20000;
};
struct PlaneResult : StageTime {
  bool found = false;
  Eigen::Vector4d coefficients{0, 0, 0, 0};  // a x + b y + c z + d = 0, normal towards the camera
  std::vector<int> inliers;
};
PlaneResult fitPlane(const Cloud& in, const PlaneOptions& options);

// The configured bin's floor in the camera frame, as fitPlane gives a plane.
Eigen::Vector4d binFloorPlane(const Pose& camera_T_bin);

// The known floor refined from the depths near it: a plane fitted to the points within search_mm
// of it, taken only when at least min_inliers lie on it and it stays within max_angle_deg and
// search_mm of the known one at the bin's centre. A heap that hides the floor keeps the known one.
struct FloorOptions {
  Pose camera_T_bin = Pose::Identity();
  double search_mm = 15.0;
  double threshold_mm = 3.0;
  double max_angle_deg = 3.0;
  size_t min_inliers = 300;
};
struct FloorResult : StageTime {
  Eigen::Vector4d coefficients{0, 0, 0, 0};
  bool refined = false;  // false: the configured floor
  size_t inliers = 0;
};
FloorResult binFloor(const Cloud& in, const FloorOptions& options);

// How much of a bin's floor its contents cover, seen from the camera: a height map over the
// floor in cells; a cell is covered when min_points of its points stand higher than
// min_height_mm above the floor.
struct OccupancyOptions {
  Pose camera_T_bin = Pose::Identity();
  Eigen::Vector2d half_size_mm{200, 150};
  double min_height_mm = 10.0;
  double cell_mm = 5.0;
  int min_points = 2;
};
struct OccupancyResult : StageTime {
  double occupied_area_mm2 = 0;
  double max_height_mm = 0;
  int occupied_cells = 0;
};
OccupancyResult binOccupancy(const Cloud& in, const Eigen::Vector4d& floor, const OccupancyOptions& options);

// Points farther than min_height_mm above the plane (on the camera's side).
CropResult abovePlane(const Cloud& in, const Eigen::Vector4d& plane, double min_height_mm, bool keep_organized = false);

// 4. Euclidean clustering.
struct ClusterOptions {
  double tolerance_mm = 5.0;
  int min_points = 60;
  int max_points = 200000;
  // PCL's extraction on each side of the median x on its own core, then the clusters that points
  // within the tolerance of each other join across the cut: the same clusters as on one core.
  bool two_threads = true;
  // Above 0 (euclideanClusters only): the points of groups under min_points join the cluster of
  // the nearest clustered point within this distance instead of being dropped (a curved flank
  // seen at 70-80 deg comes as rows of points farther apart than the tolerance). Clusters never
  // join one another this way.
  double attach_mm = 0;
};
struct ClusterResult : StageTime {
  std::vector<Cloud::Ptr> clusters;
};
ClusterResult euclideanClusters(const Cloud& in, const ClusterOptions& options);
// The same on an organized cloud (NaN where there is nothing): neighbouring pixels closer than
// the tolerance join (PCL's organized connected components), in one pass over the image.
ClusterResult organizedClusters(const Cloud& organized, const ClusterOptions& options);

// Region growing on normals and curvature (the cloud's own normals): neighbours join a region
// while their normals turn less than smoothness_deg; points flatter than max_curvature seed
// further growth. Touching and stacked parts split where their surfaces meet at an edge.
struct RegionGrowingOptions {
  double smoothness_deg = 10.0;
  double max_curvature = 0.05;
  int neighbours = 20;
  int min_points = 60;
  int max_points = 200000;
};
ClusterResult regionGrowingClusters(const Cloud& in, const RegionGrowingOptions& options);

// A cluster taken apart at its narrow necks, as two parts touching at a point or an edge join:
// points with fewer than min_neighbours others within radius_mm are peeled off (the rim, and the
// few points of a neck), the rest is clustered at tolerance_mm, and each peeled point joins the
// piece of its nearest kept point. Fewer than two pieces of min_points: none (no neck).
struct NeckOptions {
  double radius_mm = 6.0;
  int min_neighbours = 6;
  double tolerance_mm = 6.0;
  int min_points = 30;
};
std::vector<Cloud::Ptr> splitAtNecks(const Cloud& cluster, const NeckOptions& options);

// The bin found without configuration: its rim is the cluster that encloses the others.
struct BinDetection : StageTime {
  bool found = false;
  Pose camera_T_bin = Pose::Identity();  // floor centre, z towards the camera (up)
  Eigen::Vector2d inner_size_mm{0, 0};
};
BinDetection detectBin(const Cloud& above_floor, const Eigen::Vector4d& floor_plane);

}  // namespace picker::perception
