#include "perception/cloud_stages.hpp"

#include <pcl/features/integral_image_normal.h>
#include <pcl/features/normal_3d.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/brute_force.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/euclidean_cluster_comparator.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/organized_connected_component_segmentation.h>
#include <pcl/segmentation/region_growing.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/two_threads.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;
// Whether a camera point lies in the box (the same test for the crop and the normals' region).
struct InBox {
  Eigen::Isometry3f frame_T_camera;
  Eigen::Vector3f lo, hi;
  explicit InBox(const Box& b)
      : frame_T_camera(b.frame_T_camera.cast<float>()), lo(b.min_mm.cast<float>()), hi(b.max_mm.cast<float>()) {}
  bool operator()(const Point& p) const {
    const Eigen::Vector3f q = frame_T_camera * p.getVector3fMap();
    return (q.array() >= lo.array()).all() && (q.array() <= hi.array()).all();
  }
};
}  // namespace

bool PixelRays::fits(const CameraIntrinsics& k) const {
  const auto& i = intrinsics;
  return i.width == k.width && i.height == k.height && i.fx == k.fx && i.fy == k.fy && i.cx == k.cx && i.cy == k.cy &&
         i.k1 == k.k1 && i.k2 == k.k2 && i.p1 == k.p1 && i.p2 == k.p2 && i.k3 == k.k3 &&
         xy.size() == static_cast<size_t>(k.width) * static_cast<size_t>(k.height);
}

bool projectToPixel(const CameraIntrinsics& k, const Eigen::Vector3f& p, int& u, int& v) {
  if (!(p.z() > 0)) return false;
  double x = p.x() / p.z(), y = p.y() / p.z();
  if (k.hasDistortion()) {
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    const double xd = x * radial + 2 * k.p1 * x * y + k.p2 * (r2 + 2 * x * x);
    const double yd = y * radial + k.p1 * (r2 + 2 * y * y) + 2 * k.p2 * x * y;
    x = xd, y = yd;
  }
  u = static_cast<int>(std::lround(k.fx * x + k.cx));
  v = static_cast<int>(std::lround(k.fy * y + k.cy));
  return u >= 0 && v >= 0 && u < k.width && v < k.height;
}

std::shared_ptr<const PixelRays> pixelRays(const CameraIntrinsics& k) {
  auto out = std::make_shared<PixelRays>();
  out->intrinsics = k;
  if (k.width <= 0 || k.height <= 0) return out;
  std::vector<cv::Point2f> pixels, rays;
  pixels.reserve(static_cast<size_t>(k.width) * static_cast<size_t>(k.height));
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) pixels.emplace_back(static_cast<float>(u), static_cast<float>(v));
  if (k.hasDistortion()) {
    // cv::undistortPoints handles the distortion model.
    const cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
    const std::vector<double> D = {k.k1, k.k2, k.p1, k.p2, k.k3};
    cv::undistortPoints(pixels, rays, K, D);
  } else {
    rays.resize(pixels.size());
    for (size_t i = 0; i < pixels.size(); ++i)
      rays[i] = {static_cast<float>((pixels[i].x - k.cx) / k.fx), static_cast<float>((pixels[i].y - k.cy) / k.fy)};
  }
  out->xy.reserve(rays.size());
  for (const auto& r : rays) out->xy.emplace_back(r.x, r.y);
  return out;
}

namespace {
// A surface, however steep, continues into some neighbouring pixels at about the pixel's own depth
// (along its depth contours). A mixed pixel hangs between the two surfaces of an edge and meets
// neither, or only another mixed pixel: fewer than two of its 8 neighbours are within tolerance_mm
// of its depth. It goes onto the nearer surface it borders (the median depth of its neighbours
// nearer than it by more than the tolerance, when there are two), else it is dropped. Dropping
// them all eats into a part's outline only where it borders something farther, its side away from
// the camera, and pulls a pose held by its outline towards the camera. Cube blocks, 20 bins (with
// the mixed pixels kept, 0.84 mm of their 1.24 mm error is towards the camera): kept 1.24 / 1.27
// mm, dropped 1.28 / 1.29, put on the nearer surface 1.12 / 1.17. Decisions read the measured
// depths only, so they do not depend on the order the pixels are visited in.
constexpr double kSteepestStep = 5.67;  // tan(80 deg): depth change per unit of lateral distance

// r.cloud is the frame's; r's counts and valid points follow what is changed.
void repairMixedPixels(const DepthFrame& frame, double tolerance_mm, const PixelRays& rays, CloudResult& r) {
  Cloud& cloud = *r.cloud;
  const auto& k = frame.intrinsics;
  const auto width = static_cast<size_t>(k.width), height = static_cast<size_t>(k.height);
  const auto tol = static_cast<int>(std::lround(tolerance_mm / k.depth_unit_mm));
  // The measured depths, 0 where the cloud has no point (out of range too); the image's outer
  // pixels are left as they are.
  std::vector<uint16_t> depth(frame.depth.size(), 0);
  for (size_t i = 0; i < depth.size(); ++i)
    if (std::isfinite(cloud.points[i].z)) depth[i] = frame.depth[i];
  const long w = static_cast<long>(width);
  const long around[8] = {-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1};
  const auto at = [&](size_t i, long offset) -> int { return depth[static_cast<size_t>(static_cast<long>(i) + offset)]; };
  std::vector<std::pair<size_t, int>> moves;  // pixel, new depth in counts (0: dropped)
  for (size_t v = 1; v + 1 < height; ++v)
    for (size_t u = 1; u + 1 < width; ++u) {
      const size_t i = v * width + u;
      const int d = depth[i];
      if (d == 0) continue;
      int alike = 0;
      for (long o : around) {
        const int e = at(i, o);
        if (e != 0 && std::abs(e - d) <= tol && ++alike == 2) break;
      }
      if (alike >= 2) continue;
      // Or on a straight ramp between two opposite neighbours, no steeper than a surface the
      // camera can measure (80 deg from the ray): the end of a contour on a steep surface. A
      // mixed pixel half way between two surfaces farther apart than that is still one.
      const double max_step = 2 * d * kSteepestStep / k.fx;
      bool ramp = false;
      for (int l = 0; l < 4 && !ramp; ++l) {
        const int a = at(i, around[l]), b = at(i, -around[l]);
        ramp = a != 0 && b != 0 && (a - d) * (b - d) < 0 && std::abs(a + b - 2 * d) <= tol && std::abs(a - b) <= max_step;
      }
      if (ramp) continue;
      int nearer[8], count = 0;
      for (long o : around) {
        const int e = at(i, o);
        if (e != 0 && e < d - tol) nearer[count++] = e;
      }
      if (count < 2) {
        moves.emplace_back(i, 0);
        continue;
      }
      std::nth_element(nearer, nearer + count / 2, nearer + count);
      moves.emplace_back(i, nearer[count / 2]);
    }
  for (const auto& [i, counts] : moves) {
    Point& p = cloud.points[i];
    if (counts == 0) {
      p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
      ++r.mixed_dropped;
      --r.valid_points;
      continue;
    }
    const double z = counts * k.depth_unit_mm;
    p.x = static_cast<float>(rays.xy[i].x() * z);
    p.y = static_cast<float>(rays.xy[i].y() * z);
    p.z = static_cast<float>(z);
    ++r.mixed_repaired;
  }
}
}  // namespace

Expected<CloudResult> cloudFromDepth(const DepthFrame& frame, const CloudFromDepthOptions& options) {
  const auto t0 = Clock::now();
  const auto& k = frame.intrinsics;
  if (k.width <= 0 || k.height <= 0 || frame.depth.size() != static_cast<size_t>(k.width) * k.height)
    return Error{"depth image is " + std::to_string(frame.depth.size()) + " pixels, camera says " +
                 std::to_string(k.width) + "x" + std::to_string(k.height)};
  CloudResult r;
  r.cloud.reset(new Cloud(static_cast<uint32_t>(k.width), static_cast<uint32_t>(k.height)));
  r.cloud->is_dense = false;
  const auto rays = options.rays && options.rays->fits(k) ? options.rays : pixelRays(k);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < frame.depth.size(); ++i) {
    Point& p = r.cloud->points[i];
    const double z = frame.depth[i] * k.depth_unit_mm;
    if (frame.depth[i] == 0 || z < options.min_depth_mm || z > options.max_depth_mm) {
      p.x = p.y = p.z = nan;
      p.normal_x = p.normal_y = p.normal_z = nan;
      continue;
    }
    p.x = static_cast<float>(rays->xy[i].x() * z);
    p.y = static_cast<float>(rays->xy[i].y() * z);
    p.z = static_cast<float>(z);
    ++r.valid_points;
  }
  if (options.flying_pixel_mm > 0) repairMixedPixels(frame, options.flying_pixel_mm, *rays, r);
  if (options.normals) {
    // Integral-image normals over rows [first, last) and columns [c0, c1) of the image, written back
    // for rows [keep_first, keep_last) and columns [u0, u1). A pixel's normal depends on its
    // smoothing window and the depth-change distance map, both capped at kSmoothing pixels: a band
    // reaching kOverlap rows and columns past the pixels it keeps gives them exactly the whole
    // image's normals.
    constexpr float kSmoothing = 6.0f;
    constexpr int kOverlap = 16;
    const int width = k.width, height = k.height;
    const auto w = static_cast<size_t>(width);
    // The pixels that get normals: [u0, u1) x [v0, v1), the whole image or the rectangle around the
    // points in the region.
    int u0 = 0, u1 = width, v0 = 0, v1 = height;
    if (options.normals_within) {
      const InBox inside(*options.normals_within);
      u0 = width, u1 = 0, v0 = height, v1 = 0;
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
          const Point& p = r.cloud->points[static_cast<size_t>(v) * w + static_cast<size_t>(u)];
          if (!std::isfinite(p.z) || !inside(p)) continue;
          u0 = std::min(u0, u), u1 = std::max(u1, u + 1), v0 = std::min(v0, v), v1 = std::max(v1, v + 1);
        }
      if (u0 >= u1) u0 = u1 = v0 = v1 = 0;
    }
    const int c0 = std::max(0, u0 - kOverlap), c1 = std::min(width, u1 + kOverlap);
    const auto band = [&](int first, int last, int keep_first, int keep_last) {
      const auto cols = static_cast<size_t>(c1 - c0);
      Cloud::Ptr part(new Cloud(static_cast<uint32_t>(cols), static_cast<uint32_t>(last - first)));
      for (int v = first; v < last; ++v) {
        const auto row = r.cloud->points.begin() + static_cast<long>(w * static_cast<size_t>(v));
        std::copy(row + c0, row + c1, part->points.begin() + static_cast<long>(cols * static_cast<size_t>(v - first)));
      }
      pcl::IntegralImageNormalEstimation<Point, Point> ne;
      // Integral images need no neighbour search, but PCL's Feature sets one up: for an organized
      // cloud the default estimates a projection matrix (and complains that a band of rows is no
      // projective image). Brute force only keeps the pointer.
      ne.setSearchMethod(pcl::search::BruteForce<Point>::Ptr(new pcl::search::BruteForce<Point>));
      ne.setNormalEstimationMethod(ne.AVERAGE_3D_GRADIENT);
      ne.setMaxDepthChangeFactor(0.02f);
      ne.setNormalSmoothingSize(kSmoothing);
      ne.setInputCloud(part);
      pcl::PointCloud<Point> with_normals;
      ne.compute(with_normals);
      for (int v = keep_first; v < keep_last; ++v)
        for (int u = u0; u < u1; ++u) {
          Point& p = r.cloud->points[static_cast<size_t>(v) * w + static_cast<size_t>(u)];
          const Point& q = with_normals.points[static_cast<size_t>(v - first) * cols + static_cast<size_t>(u - c0)];
          p.normal_x = q.normal_x;
          p.normal_y = q.normal_y;
          p.normal_z = q.normal_z;
          p.curvature = q.curvature;
        }
    };
    if (u0 < u1) {
      const int cut = (v0 + v1) / 2;
      if (options.two_threads && v1 - v0 >= 4 * kOverlap) {
        onTwoThreads(2, [&](size_t i) {
          i == 0 ? band(std::max(0, v0 - kOverlap), cut + kOverlap, v0, cut)
                 : band(cut - kOverlap, std::min(height, v1 + kOverlap), cut, v1);
        });
      } else {
        band(std::max(0, v0 - kOverlap), std::min(height, v1 + kOverlap), v0, v1);
      }
    }
    // Outside the rectangle (only with a region): no normal.
    for (int v = 0; v < height && options.normals_within; ++v)
      for (int u = 0; u < width; ++u) {
        if (u >= u0 && u < u1 && v >= v0 && v < v1) continue;
        Point& p = r.cloud->points[static_cast<size_t>(v) * w + static_cast<size_t>(u)];
        p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
      }
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

void estimateNormals(Cloud& cloud, int k) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud(cloud, *xyz);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(xyz);
  ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  ne.setKSearch(k);
  ne.setViewPoint(0, 0, 0);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  for (size_t i = 0; i < cloud.size(); ++i) {
    cloud[i].normal_x = normals[i].normal_x;
    cloud[i].normal_y = normals[i].normal_y;
    cloud[i].normal_z = normals[i].normal_z;
    cloud[i].curvature = normals[i].curvature;
  }
}

namespace {
// The points that pass keep(p): the others dropped, or (keep_organized) set to NaN in place so the
// image's grid survives.
template <typename Keep>
Cloud::Ptr selectPoints(const Cloud& in, bool keep_organized, const Keep& keep) {
  Cloud::Ptr out(new Cloud);
  if (keep_organized) *out = in;
  for (size_t i = 0; i < in.size(); ++i) {
    const auto& p = in.points[i];
    const bool kept = std::isfinite(p.z) && keep(p);
    if (keep_organized && !kept)
      out->points[i].x = out->points[i].y = out->points[i].z = std::numeric_limits<float>::quiet_NaN();
    else if (!keep_organized && kept)
      out->push_back(p);
  }
  return out;
}
}  // namespace

CropResult cropBox(const Cloud& in, const CropOptions& o) {
  const auto t0 = Clock::now();
  CropResult r;
  r.cloud = selectPoints(in, o.keep_organized, InBox(o));
  r.elapsed_ms = msSince(t0);
  return r;
}

CropResult voxelDownsample(const Cloud& in, const VoxelOptions& o) {
  const auto t0 = Clock::now();
  CropResult r;
  r.cloud.reset(new Cloud);
  pcl::VoxelGrid<Point> vg;
  vg.setInputCloud(Cloud::ConstPtr(new Cloud(in)));
  const float leaf = static_cast<float>(o.leaf_mm);
  vg.setLeafSize(leaf, leaf, leaf);
  vg.filter(*r.cloud);
  for (auto& p : r.cloud->points) {  // averaged normals: renormalise
    Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    if (std::isfinite(n.x()) && n.norm() > 1e-6f) n.normalize();
    p.normal_x = n.x();
    p.normal_y = n.y();
    p.normal_z = n.z();
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

CropResult removeOutliers(const Cloud& in, const OutlierOptions& o) {
  const auto t0 = Clock::now();
  CropResult r;
  r.cloud.reset(new Cloud);
  const Cloud::ConstPtr cloud(new Cloud(in));
  constexpr size_t kTwoThreadsFrom = 4000;  // points; below, a second kd-tree costs more than it saves
  if (!o.two_threads || in.size() < kTwoThreadsFrom) {
    pcl::StatisticalOutlierRemoval<Point> sor;
    sor.setInputCloud(cloud);
    sor.setMeanK(o.mean_k);
    sor.setStddevMulThresh(o.stddev_mul);
    sor.filter(*r.cloud);
    r.elapsed_ms = msSince(t0);
    return r;
  }
  // Each half (every other point) against the whole cloud's neighbours, on its own core.
  const auto half = [&](size_t first) {
    pcl::IndicesPtr indices(new pcl::Indices);
    for (size_t i = first; i < in.size(); i += 2) indices->push_back(static_cast<pcl::index_t>(i));
    pcl::StatisticalOutlierRemoval<Point> sor;
    sor.setInputCloud(cloud);
    sor.setIndices(indices);
    sor.setMeanK(o.mean_k);
    sor.setStddevMulThresh(o.stddev_mul);
    pcl::Indices kept;
    sor.filter(kept);
    return kept;
  };
  pcl::Indices halves_kept[2];  // even and odd points
  onTwoThreads(2, [&](size_t i) { halves_kept[i] = half(i); });
  pcl::Indices kept;
  kept.reserve(halves_kept[0].size() + halves_kept[1].size());
  std::merge(halves_kept[0].begin(), halves_kept[0].end(), halves_kept[1].begin(), halves_kept[1].end(),
             std::back_inserter(kept));
  pcl::copyPointCloud(in, kept, *r.cloud);
  r.elapsed_ms = msSince(t0);
  return r;
}

PlaneResult fitPlane(const Cloud& in, const PlaneOptions& o) {
  const auto t0 = Clock::now();
  PlaneResult r;
  if (in.size() < 3) {
    r.elapsed_ms = msSince(t0);
    return r;
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud(in, *xyz);
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setMethodType(o.ransac ? pcl::SAC_RANSAC : pcl::SAC_MSAC);
  seg.setDistanceThreshold(o.threshold_mm);
  seg.setMaxIterations(o.max_iterations);
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setInputCloud(xyz);
  const bool subsampled = o.max_fit_points > 0 && xyz->size() > o.max_fit_points;
  if (subsampled) {
    pcl::IndicesPtr subset(new pcl::Indices);
    const double stride = static_cast<double>(xyz->size()) / static_cast<double>(o.max_fit_points);
    for (size_t k = 0; k < o.max_fit_points; ++k) subset->push_back(static_cast<int>(static_cast<double>(k) * stride));
    seg.setIndices(subset);
  }
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeff;
  seg.segment(inliers, coeff);
  if (coeff.values.size() == 4 && !inliers.indices.empty()) {
    Eigen::Vector4d c(coeff.values[0], coeff.values[1], coeff.values[2], coeff.values[3]);
    if (subsampled) {  // every point near the plane, not only the subsample's
      inliers.indices.clear();
      const double norm = c.head<3>().norm();
      for (size_t i = 0; i < xyz->size(); ++i) {
        const auto& p = xyz->points[i];
        if (std::abs(c[0] * p.x + c[1] * p.y + c[2] * p.z + c[3]) / norm <= o.threshold_mm)
          inliers.indices.push_back(static_cast<int>(i));
      }
    }
    if (c[3] < 0) c = -c;  // the camera (origin) on the positive side
    // An expected orientation (the bin floor) is checked after the fit.
    const bool oriented = !o.axis || angleBetweenDeg(c.head<3>(), *o.axis) <= o.max_angle_deg ||
                          angleBetweenDeg(c.head<3>(), -*o.axis) <= o.max_angle_deg;
    r.found = oriented;
    r.coefficients = c;
    r.inliers = inliers.indices;
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

Eigen::Vector4d binFloorPlane(const Pose& camera_T_bin) {
  const Eigen::Vector3d n = camera_T_bin.linear().col(2).normalized();
  Eigen::Vector4d c(n.x(), n.y(), n.z(), -n.dot(camera_T_bin.translation()));
  if (c[3] < 0) c = -c;  // the camera (origin) on the positive side
  return c;
}

FloorResult binFloor(const Cloud& in, const FloorOptions& o) {
  const auto t0 = Clock::now();
  FloorResult r;
  r.coefficients = binFloorPlane(o.camera_T_bin);
  if (o.search_mm <= 0) {
    r.elapsed_ms = msSince(t0);
    return r;
  }
  const Eigen::Vector4f known = r.coefficients.cast<float>();
  Cloud near;
  for (const auto& p : in.points)
    if (std::isfinite(p.x) && std::abs(known[0] * p.x + known[1] * p.y + known[2] * p.z + known[3]) <= o.search_mm)
      near.push_back(p);
  if (near.size() >= o.min_inliers) {
    PlaneOptions po;
    po.threshold_mm = o.threshold_mm;
    po.axis = r.coefficients.head<3>();
    po.max_angle_deg = o.max_angle_deg;
    const PlaneResult fit = fitPlane(near, po);
    const Eigen::Vector3d centre = o.camera_T_bin.translation();
    if (fit.found && fit.inliers.size() >= o.min_inliers &&
        std::abs(fit.coefficients.head<3>().dot(centre) + fit.coefficients[3]) <= o.search_mm) {
      r.coefficients = fit.coefficients;
      r.refined = true;
      r.inliers = fit.inliers.size();
    }
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

OccupancyResult binOccupancy(const Cloud& in, const Eigen::Vector4d& floor, const OccupancyOptions& o) {
  const auto t0 = Clock::now();
  OccupancyResult r;
  const int nx = std::max(1, static_cast<int>(std::ceil(2 * o.half_size_mm.x() / o.cell_mm)));
  const int ny = std::max(1, static_cast<int>(std::ceil(2 * o.half_size_mm.y() / o.cell_mm)));
  std::vector<uint8_t> count(static_cast<size_t>(nx) * static_cast<size_t>(ny), 0);
  const Eigen::Isometry3f bin_T_camera = o.camera_T_bin.inverse().cast<float>();
  const Eigen::Vector4f c = floor.cast<float>();
  for (const auto& p : in.points) {
    if (!std::isfinite(p.x)) continue;
    const float h = c[0] * p.x + c[1] * p.y + c[2] * p.z + c[3];
    if (h <= o.min_height_mm) continue;
    const Eigen::Vector3f q = bin_T_camera * p.getVector3fMap();
    const int ix = static_cast<int>(std::floor((q.x() + o.half_size_mm.x()) / o.cell_mm));
    const int iy = static_cast<int>(std::floor((q.y() + o.half_size_mm.y()) / o.cell_mm));
    if (ix < 0 || iy < 0 || ix >= nx || iy >= ny) continue;
    uint8_t& k = count[static_cast<size_t>(iy) * static_cast<size_t>(nx) + static_cast<size_t>(ix)];
    if (k < 255) ++k;
    if (k >= o.min_points) r.max_height_mm = std::max(r.max_height_mm, static_cast<double>(h));
  }
  for (const uint8_t k : count) r.occupied_cells += k >= o.min_points;
  r.occupied_area_mm2 = r.occupied_cells * o.cell_mm * o.cell_mm;
  r.elapsed_ms = msSince(t0);
  return r;
}

CropResult abovePlane(const Cloud& in, const Eigen::Vector4d& plane, double min_height_mm, bool keep_organized) {
  const auto t0 = Clock::now();
  CropResult r;
  const Eigen::Vector4f c = plane.cast<float>();
  r.cloud = selectPoints(in, keep_organized, [&](const Point& p) {
    return c[0] * p.x + c[1] * p.y + c[2] * p.z + c[3] > min_height_mm;
  });
  r.elapsed_ms = msSince(t0);
  return r;
}

namespace {
std::vector<Cloud::Ptr> clustersFromIndices(const Cloud& cloud, const std::vector<pcl::PointIndices>& idx) {
  std::vector<Cloud::Ptr> out;
  for (const auto& c : idx) {
    Cloud::Ptr part(new Cloud);
    for (int i : c.indices) part->push_back(cloud.points[static_cast<size_t>(i)]);
    out.push_back(part);
  }
  return out;
}

// Clusters within the size limits, largest first (indices ascending); with attach_mm, each point
// of a group under min_points joins the cluster of its nearest clustered point within attach_mm.
std::vector<pcl::PointIndices> keptClusters(const Cloud::Ptr& cloud, std::vector<pcl::PointIndices> groups,
                                            const ClusterOptions& o) {
  std::vector<pcl::PointIndices> idx, crumbs;
  for (auto& c : groups) {
    const auto size = static_cast<int>(c.indices.size());
    if (size == 0 || size > o.max_points) continue;
    (size < o.min_points ? crumbs : idx).push_back(std::move(c));
  }
  if (o.attach_mm > 0 && !idx.empty() && !crumbs.empty()) {
    pcl::IndicesPtr clustered(new pcl::Indices);
    std::vector<size_t> cluster_of(cloud->size());  // by the cloud's index: the tree answers those
    for (size_t k = 0; k < idx.size(); ++k)
      for (int i : idx[k].indices) clustered->push_back(i), cluster_of[static_cast<size_t>(i)] = k;
    pcl::KdTreeFLANN<Point> tree;
    tree.setInputCloud(cloud, clustered);
    pcl::Indices nn(1);
    std::vector<float> d2(1);
    const float limit = static_cast<float>(o.attach_mm * o.attach_mm);
    std::vector<std::vector<int>> joining(idx.size());
    for (const auto& c : crumbs)
      for (int i : c.indices)
        if (tree.nearestKSearch(cloud->points[static_cast<size_t>(i)], 1, nn, d2) == 1 && d2[0] <= limit)
          joining[cluster_of[static_cast<size_t>(nn[0])]].push_back(i);
    for (size_t k = 0; k < idx.size(); ++k) idx[k].indices.insert(idx[k].indices.end(), joining[k].begin(), joining[k].end());
  }
  for (auto& c : idx) std::sort(c.indices.begin(), c.indices.end());
  std::sort(idx.begin(), idx.end(), [](const pcl::PointIndices& a, const pcl::PointIndices& b) {
    return a.indices.size() != b.indices.size() ? a.indices.size() > b.indices.size() : a.indices[0] < b.indices[0];
  });
  return idx;
}
}  // namespace

ClusterResult euclideanClusters(const Cloud& in, const ClusterOptions& o) {
  const auto t0 = Clock::now();
  ClusterResult r;
  if (in.empty()) return r;
  Cloud::Ptr cloud(new Cloud(in));
  const auto tolerance = static_cast<float>(o.tolerance_mm);
  // PCL's extraction over some of the points, on a tree of its own (unsorted results: PCL only
  // needs the neighbours, not their order).
  const auto extract = [&](const pcl::IndicesPtr& indices, int min_points, int max_points,
                           pcl::search::KdTree<Point>::Ptr& tree) {
    tree.reset(new pcl::search::KdTree<Point>(false));
    pcl::EuclideanClusterExtraction<Point> ec;
    ec.setClusterTolerance(tolerance);
    ec.setMinClusterSize(min_points);
    ec.setMaxClusterSize(max_points);
    ec.setSearchMethod(tree);
    ec.setInputCloud(cloud);
    if (indices) ec.setIndices(indices);
    std::vector<pcl::PointIndices> idx;
    ec.extract(idx);
    return idx;
  };
  // The two sides of the median x (left: below it), each clustered whole (no size limits yet) on
  // its own core; a small cloud, or one with half its points at the least x, on one.
  constexpr size_t kTwoThreadsFrom = 2000;
  pcl::IndicesPtr left(new pcl::Indices), right(new pcl::Indices);
  float cut = 0;
  if (o.two_threads && cloud->size() >= kTwoThreadsFrom) {
    std::vector<float> xs;
    xs.reserve(cloud->size());
    for (const auto& p : cloud->points) xs.push_back(p.x);
    std::nth_element(xs.begin(), xs.begin() + static_cast<long>(xs.size() / 2), xs.end());
    cut = xs[xs.size() / 2];
    for (size_t i = 0; i < cloud->size(); ++i) (cloud->points[i].x < cut ? left : right)->push_back(static_cast<int>(i));
  }
  if (left->empty()) {
    pcl::search::KdTree<Point>::Ptr tree;
    r.clusters = clustersFromIndices(*cloud, o.attach_mm > 0 ? keptClusters(cloud, extract(nullptr, 1, o.max_points, tree), o)
                                                             : extract(nullptr, o.min_points, o.max_points, tree));
    r.elapsed_ms = msSince(t0);
    return r;
  }
  constexpr int kAny = std::numeric_limits<int>::max();
  const pcl::IndicesPtr sides[2] = {right, left};
  std::vector<pcl::PointIndices> side_parts[2];
  pcl::search::KdTree<Point>::Ptr trees[2];
  onTwoThreads(2, [&](size_t i) { side_parts[i] = extract(sides[i], 1, kAny, trees[i]); });
  const pcl::search::KdTree<Point>::Ptr& right_tree = trees[0];
  std::vector<pcl::PointIndices> parts = std::move(side_parts[0]);
  parts.insert(parts.end(), side_parts[1].begin(), side_parts[1].end());
  // Each point's part; then the parts joined by a pair across the cut (union-find). Only a left
  // point within the tolerance of the cut can have a right neighbour.
  std::vector<int> part_of(cloud->size(), -1);
  for (size_t k = 0; k < parts.size(); ++k)
    for (int i : parts[k].indices) part_of[static_cast<size_t>(i)] = static_cast<int>(k);
  std::vector<int> root(parts.size());
  std::iota(root.begin(), root.end(), 0);
  const auto find = [&](int k) {
    while (root[static_cast<size_t>(k)] != k) k = root[static_cast<size_t>(k)] = root[static_cast<size_t>(root[static_cast<size_t>(k)])];
    return k;
  };
  pcl::Indices nn;
  std::vector<float> d2;
  for (int i : *left) {
    const Point& p = cloud->points[static_cast<size_t>(i)];
    if (p.x < cut - tolerance) continue;
    right_tree->radiusSearch(p, tolerance, nn, d2);
    for (int j : nn) {
      const int a = find(part_of[static_cast<size_t>(i)]), b = find(part_of[static_cast<size_t>(j)]);
      if (a != b) root[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
    }
  }
  // Whole clusters as PCL gives them: within the size limits, indices ascending, largest first.
  std::vector<pcl::PointIndices> joined(parts.size());
  for (size_t k = 0; k < parts.size(); ++k) {
    auto& into = joined[static_cast<size_t>(find(static_cast<int>(k)))].indices;
    into.insert(into.end(), parts[k].indices.begin(), parts[k].indices.end());
  }
  r.clusters = clustersFromIndices(*cloud, keptClusters(cloud, std::move(joined), o));
  r.elapsed_ms = msSince(t0);
  return r;
}

ClusterResult organizedClusters(const Cloud& organized, const ClusterOptions& o) {
  const auto t0 = Clock::now();
  ClusterResult r;
  if (organized.empty() || organized.height < 2) return r;
  Cloud::ConstPtr cloud(new Cloud(organized));
  auto comparator = std::make_shared<pcl::EuclideanClusterComparator<Point, pcl::Label>>();
  comparator->setInputCloud(cloud);
  comparator->setDistanceThreshold(static_cast<float>(o.tolerance_mm), false);
  pcl::OrganizedConnectedComponentSegmentation<Point, pcl::Label> segmentation(comparator);
  segmentation.setInputCloud(cloud);
  pcl::PointCloud<pcl::Label> labels;
  std::vector<pcl::PointIndices> components;
  segmentation.segment(labels, components);
  std::vector<pcl::PointIndices> kept;
  for (auto& c : components) {
    const auto n = static_cast<int>(c.indices.size());
    if (n >= o.min_points && n <= o.max_points) kept.push_back(std::move(c));  // NaN pixels join none
  }
  r.clusters = clustersFromIndices(*cloud, kept);
  r.elapsed_ms = msSince(t0);
  return r;
}

std::vector<Cloud::Ptr> splitAtNecks(const Cloud& cluster, const NeckOptions& o) {
  if (cluster.size() < 2 * static_cast<size_t>(o.min_points)) return {};
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(Cloud::ConstPtr(new Cloud(cluster)));
  std::vector<int> idx;
  std::vector<float> d2;
  Cloud core;  // the points with enough neighbours
  for (const auto& p : cluster.points)
    if (tree.radiusSearch(p, o.radius_mm, idx, d2) - 1 >= o.min_neighbours) core.push_back(p);
  ClusterOptions co;
  co.tolerance_mm = o.tolerance_mm;
  co.min_points = o.min_points;
  co.two_threads = false;  // one cluster's points: a piece of one core's work
  const auto pieces = euclideanClusters(core, co).clusters;
  if (pieces.size() < 2) return {};
  // Every point of the cluster goes to the piece of its nearest point in a piece (a kept point
  // is its own nearest).
  Cloud::Ptr placed(new Cloud);
  std::vector<size_t> piece_of;
  for (size_t k = 0; k < pieces.size(); ++k)
    for (const auto& p : pieces[k]->points) placed->push_back(p), piece_of.push_back(k);
  tree.setInputCloud(placed);
  std::vector<Cloud::Ptr> out(pieces.size());
  for (auto& c : out) c.reset(new Cloud);
  for (const auto& p : cluster.points)
    if (tree.nearestKSearch(p, 1, idx, d2) > 0) out[piece_of[static_cast<size_t>(idx[0])]]->push_back(p);
  return out;
}

ClusterResult regionGrowingClusters(const Cloud& in, const RegionGrowingOptions& o) {
  const auto t0 = Clock::now();
  ClusterResult r;
  Cloud::Ptr cloud(new Cloud);
  for (const auto& p : in.points)
    if (std::isfinite(p.x) && std::isfinite(p.normal_x)) cloud->push_back(p);
  if (cloud->empty()) return r;
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::copyPointCloud(*cloud, *normals);
  pcl::search::KdTree<Point>::Ptr tree(new pcl::search::KdTree<Point>);
  pcl::RegionGrowing<Point, pcl::Normal> rg;
  rg.setMinClusterSize(o.min_points);
  rg.setMaxClusterSize(o.max_points);
  rg.setSearchMethod(tree);
  rg.setNumberOfNeighbours(o.neighbours);
  rg.setInputCloud(cloud);
  rg.setInputNormals(normals);
  rg.setSmoothnessThreshold(static_cast<float>(o.smoothness_deg * M_PI / 180.0));
  rg.setCurvatureThreshold(static_cast<float>(o.max_curvature));
  std::vector<pcl::PointIndices> idx;
  rg.extract(idx);
  r.clusters = clustersFromIndices(*cloud, idx);
  r.elapsed_ms = msSince(t0);
  return r;
}

BinDetection detectBin(const Cloud& above_floor, const Eigen::Vector4d& floor) {
  const auto t0 = Clock::now();
  BinDetection r;
  // Floor frame: z = plane normal (towards the camera), x along the camera's x projected.
  const Eigen::Vector3d n = floor.head<3>().normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - n * n.x();
  x.normalize();
  const Eigen::Vector3d y = n.cross(x);
  Pose camera_T_floor = Pose::Identity();
  camera_T_floor.linear() << x, y, n;
  camera_T_floor.translation() = -n * floor[3] / floor.head<3>().norm();
  const Pose floor_T_camera = camera_T_floor.inverse();
  // The rim: tall points. Parts rarely stand as tall as the bin walls near its outline.
  ClusterOptions co;
  co.tolerance_mm = 8;
  co.min_points = 200;
  const auto clusters = euclideanClusters(above_floor, co);
  double best_area = 0;
  for (const auto& c : clusters.clusters) {
    std::vector<cv::Point2f> pts;
    for (const auto& p : c->points) {
      const Eigen::Vector3d q = floor_T_camera * p.getVector3fMap().cast<double>();
      pts.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
    }
    const cv::RotatedRect rect = cv::minAreaRect(pts);
    const double area = static_cast<double>(rect.size.area());
    // A rim is hollow: few of its points lie in its middle.
    size_t inner = 0;
    const double cs = std::cos(rect.angle * M_PI / 180), sn = std::sin(rect.angle * M_PI / 180);
    for (const auto& p : pts) {
      const double dx = p.x - rect.center.x, dy = p.y - rect.center.y;
      const double u = cs * dx + sn * dy, v = -sn * dx + cs * dy;
      if (std::abs(u) < rect.size.width * 0.35 && std::abs(v) < rect.size.height * 0.35) ++inner;
    }
    if (inner > pts.size() / 10 || area < best_area || rect.size.width < 100 || rect.size.height < 100) continue;
    best_area = area;
    r.found = true;
    Pose floor_T_bin = Pose::Identity();
    floor_T_bin.linear() = Eigen::AngleAxisd(rect.angle * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    floor_T_bin.translation() = Eigen::Vector3d(rect.center.x, rect.center.y, 0);
    r.camera_T_bin = camera_T_floor * floor_T_bin;
    r.inner_size_mm = Eigen::Vector2d(rect.size.width, rect.size.height);
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

}  // namespace picker::perception
