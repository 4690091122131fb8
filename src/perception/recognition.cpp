#include "perception/recognition.hpp"

#include <pcl/common/transforms.h>

#include <Eigen/Eigenvalues>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <chrono>
#include <cmath>

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

using XYZ = pcl::PointCloud<pcl::PointXYZ>;

Eigen::Matrix3d principalAxes(const std::vector<Eigen::Vector3d>& pts, Eigen::Vector3d* mean_out,
                              Eigen::Vector3d* eigenvalues = nullptr) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(std::max<size_t>(1, pts.size()));
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d axes;
  axes << es.eigenvectors().col(2), es.eigenvectors().col(1), es.eigenvectors().col(0);  // largest first
  if (axes.determinant() < 0) axes.col(2) *= -1;
  if (mean_out) *mean_out = mean;
  if (eigenvalues) *eigenvalues = Eigen::Vector3d(es.eigenvalues()[2], es.eigenvalues()[1], es.eigenvalues()[0]);
  return axes;
}

Eigen::Matrix3d rotationTaking(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  return Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
}

// 24 proper rotations mapping the model's principal frame onto signed permutations of the scene's.
std::vector<Eigen::Matrix3d> frameAmbiguities(const Eigen::Matrix3d& scene_axes, const Eigen::Matrix3d& model_axes) {
  std::vector<Eigen::Matrix3d> out;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms) {
    for (int s = 0; s < 8; ++s) {
      Eigen::Matrix3d F;
      for (int c = 0; c < 3; ++c) F.col(c) = scene_axes.col(p[c]) * ((s >> c) & 1 ? -1.0 : 1.0);
      if (F.determinant() < 0) continue;
      out.push_back(F * model_axes.transpose());
    }
  }
  return out;
}

struct Score {
  double fitness = 0, rmse = 1e9, coverage = 0;
};

// A cluster subsample and its search tree, built once per cluster.
struct ClusterData {
  Cloud::Ptr points;
  XYZ::Ptr xyz;
  pcl::search::KdTree<pcl::PointXYZ> tree;
  explicit ClusterData(Cloud::Ptr p) : points(std::move(p)), xyz(new XYZ) {
    pcl::copyPointCloud(*points, *xyz);
    tree.setInputCloud(xyz);
  }
};

Score scorePose(const ClusterData& c, const PartModel& model, const Pose& camera_T_part, double inlier_mm) {
  Score s;
  if (c.xyz->empty()) return s;
  // Fitness: cluster points near the model surface (model tree, part frame).
  const Eigen::Isometry3f part_T_camera = camera_T_part.inverse().cast<float>();
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  size_t in = 0;
  double sum = 0;
  for (const auto& p : c.xyz->points) {
    const Eigen::Vector3f q = part_T_camera * p.getVector3fMap();
    if (model.tree->nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, idx, d2) == 1 &&
        d2[0] <= inlier_mm * inlier_mm) {
      ++in;
      sum += d2[0];
    }
  }
  s.fitness = static_cast<double>(in) / static_cast<double>(c.xyz->size());
  s.rmse = in ? std::sqrt(sum / static_cast<double>(in)) : 1e9;
  // Coverage: visible model points with a scene point nearby (guards against a model that
  // explains a small cluster while most of it would be seen where nothing is).
  Cloud::Ptr vis = visibleSide(model, camera_T_part);
  if (vis->empty()) return s;
  // A subsample of the visible side is enough for a ratio.
  size_t supported = 0, tested = 0;
  const double r = std::max(2.0 * inlier_mm, 6.0);
  const size_t step = std::max<size_t>(1, vis->size() / 400);
  for (size_t i = 0; i < vis->size(); i += step, ++tested) {
    const auto& p = vis->points[i];
    if (c.tree.nearestKSearch(pcl::PointXYZ(p.x, p.y, p.z), 1, idx, d2) == 1 && d2[0] <= r * r) ++supported;
  }
  s.coverage = static_cast<double>(supported) / static_cast<double>(tested);
  return s;
}

bool better(const Score& a, const Score& b) {
  const double qa = a.fitness * (0.5 + 0.5 * a.coverage), qb = b.fitness * (0.5 + 0.5 * b.coverage);
  if (std::abs(qa - qb) > 0.02) return qa > qb;
  return a.rmse < b.rmse;
}

// ICP of the observed points onto the model, with a shrinking correspondence distance. The
// observed points go to the model (never the model to the scene), so unseen model surface never
// pulls the pose: each observed point pairs with the surface it lies on.
// One ICP run against a prebuilt target tree; returns whether it converged.
template <typename PointT>
bool alignOnto(pcl::IterativeClosestPoint<PointT, PointT>& reg, const typename pcl::PointCloud<PointT>::Ptr& source,
               const typename pcl::PointCloud<PointT>::Ptr& target,
               const std::shared_ptr<pcl::search::KdTree<PointT>>& tree, double corr, int iterations,
               Eigen::Matrix4f* T) {
  reg.setInputSource(source);
  reg.setInputTarget(target);
  reg.setSearchMethodTarget(tree, true);
  reg.setMaxCorrespondenceDistance(corr);
  reg.setMaximumIterations(iterations);
  reg.setTransformationEpsilon(1e-6);
  reg.setEuclideanFitnessEpsilon(1e-6);
  pcl::PointCloud<PointT> aligned;
  reg.align(aligned);
  *T = reg.getFinalTransformation();
  return reg.hasConverged();
}

Pose refine(const ClusterData& c, const PartModel& model, Pose camera_T_part, const std::vector<double>& schedule,
            int iterations, bool point_to_plane, bool* converged) {
  *converged = false;
  for (double corr : schedule) {
    const Eigen::Matrix4f part_T_camera = camera_T_part.inverse().matrix().cast<float>();
    Eigen::Matrix4f T;
    if (point_to_plane) {
      Cloud::Ptr src(new Cloud);
      pcl::transformPointCloudWithNormals(*c.points, *src, part_T_camera);
      for (auto& q : src->points)  // only the target's normals are used; NaNs trip the search
        if (!std::isfinite(q.normal_x) || !std::isfinite(q.normal_y) || !std::isfinite(q.normal_z))
          q.normal_x = q.normal_y = 0, q.normal_z = 1;
      // Levenberg-Marquardt point-to-plane: a symmetric part leaves a rotation unconstrained,
      // which makes the linearised least-squares system singular; LM damps it.
      pcl::IterativeClosestPoint<Point, Point> reg;
      reg.setTransformationEstimation(
          std::make_shared<pcl::registration::TransformationEstimationPointToPlane<Point, Point>>());
      *converged = alignOnto(reg, src, model.points, model.tree_normals, corr, iterations, &T);
    } else {
      XYZ::Ptr src(new XYZ);
      pcl::transformPointCloud(*c.xyz, *src, part_T_camera);
      pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> reg;
      *converged = alignOnto(reg, src, model.xyz, model.tree, corr, iterations, &T);
    }
    if (!*converged) break;
    // T maps observed points (part frame) onto the model: camera_T_part becomes P * T^-1.
    Pose t = Pose::Identity();
    t.matrix() = T.cast<double>();
    camera_T_part = camera_T_part * t.inverse();
    camera_T_part.linear() = orthonormalized(camera_T_part.linear());
  }
  return camera_T_part;
}
}  // namespace

PartModel modelFromCloud(const std::string& name, Cloud::Ptr points, Symmetry symmetry) {
  PartModel m;
  m.name = name;
  m.points = std::move(points);
  m.symmetry = symmetry;
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : m.points->points) pts.push_back(p.getVector3fMap().cast<double>());
  m.principal_axes = principalAxes(pts, &m.centroid);
  for (const auto& p : pts) m.radius_mm = std::max(m.radius_mm, (p - m.centroid).norm());
  m.xyz.reset(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud(*m.points, *m.xyz);
  m.tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  m.tree->setInputCloud(m.xyz);
  m.tree_normals = std::make_shared<pcl::search::KdTree<Point>>();
  m.tree_normals->setInputCloud(m.points);
  return m;
}

Expected<PartModel> buildPartModel(const PartConfig& part, double spacing_mm) {
  auto mesh = loadMesh(part.mesh_path);
  if (!mesh) return mesh.error();
  const SurfaceSample s = sampleSurface(mesh.value(), spacing_mm);
  Cloud::Ptr cloud(new Cloud);
  for (size_t i = 0; i < s.points.size(); ++i) {
    Point p;
    p.getVector3fMap() = s.points[i];
    p.normal_x = s.normals[i].x();
    p.normal_y = s.normals[i].y();
    p.normal_z = s.normals[i].z();
    cloud->push_back(p);
  }
  PartModel m = modelFromCloud(part.name, cloud, part.symmetry);
  m.grasps = part.grasps;
  return m;
}

IcpResult icp(const Cloud& source, const Cloud& target, const IcpOptions& o) {
  const auto t0 = Clock::now();
  IcpResult r;
  if (source.empty() || target.empty()) return r;
  Eigen::Matrix4f T;
  if (o.point_to_plane) {
    Cloud::Ptr src(new Cloud(source)), tgt(new Cloud(target));
    pcl::IterativeClosestPointWithNormals<Point, Point> reg;
    reg.setInputSource(src);
    reg.setInputTarget(tgt);
    reg.setMaxCorrespondenceDistance(o.max_correspondence);
    reg.setMaximumIterations(o.iterations);
    reg.setTransformationEpsilon(1e-10);
    reg.setEuclideanFitnessEpsilon(1e-10);
    Cloud aligned;
    reg.align(aligned);
    r.converged = reg.hasConverged();
    T = reg.getFinalTransformation();
  } else {
    XYZ::Ptr src(new XYZ), tgt(new XYZ);
    pcl::copyPointCloud(source, *src);
    pcl::copyPointCloud(target, *tgt);
    pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> reg;
    reg.setInputSource(src);
    reg.setInputTarget(tgt);
    reg.setMaxCorrespondenceDistance(o.max_correspondence);
    reg.setMaximumIterations(o.iterations);
    reg.setTransformationEpsilon(1e-10);
    reg.setEuclideanFitnessEpsilon(1e-10);
    XYZ aligned;
    reg.align(aligned);
    r.converged = reg.hasConverged();
    T = reg.getFinalTransformation();
  }
  r.target_T_source = T.cast<double>();
  // Quality at the inlier distance, over every source point.
  XYZ::Ptr tgt(new XYZ);
  pcl::copyPointCloud(target, *tgt);
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(tgt);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  size_t in = 0;
  double sum = 0;
  for (const auto& p : source.points) {
    const Eigen::Vector4f q = T * Eigen::Vector4f(p.x, p.y, p.z, 1.f);
    if (tree.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, idx, d2) == 1 && d2[0] <= o.inlier * o.inlier) {
      ++in;
      sum += d2[0];
    }
  }
  r.fitness = static_cast<double>(in) / static_cast<double>(source.size());
  r.rmse = in ? std::sqrt(sum / static_cast<double>(in)) : 0;
  r.elapsed_ms = msSince(t0);
  return r;
}

Cloud::Ptr visibleSide(const PartModel& model, const Pose& camera_T_part) {
  // Back-face culling, then a coarse z-buffer over viewing directions: a concave part (a bobbin's
  // bore) hides some of its camera-facing surface behind itself.
  constexpr float kCellMm = 3.0f, kDepthToleranceMm = 5.0f, kMinIncidenceCos = 0.26f;  // 75 degrees
  const Eigen::Isometry3f T = camera_T_part.cast<float>();
  const Eigen::Matrix3f R = T.linear();
  std::vector<Point> facing;
  facing.reserve(model.points->size() / 2);
  for (const auto& p : model.points->points) {
    const Eigen::Vector3f q = T * p.getVector3fMap();
    const Eigen::Vector3f n = R * Eigen::Vector3f(p.normal_x, p.normal_y, p.normal_z);
    // Faces the camera, and not so obliquely that a time-of-flight sensor returns no data there.
    if (q.z() > 1.0f && n.dot(q) < -kMinIncidenceCos * q.norm()) {
      Point o;
      o.getVector3fMap() = q;
      o.normal_x = n.x();
      o.normal_y = n.y();
      o.normal_z = n.z();
      facing.push_back(o);
    }
  }
  Cloud::Ptr out(new Cloud);
  if (facing.empty()) return out;
  const float depth = std::max(1.0f, static_cast<float>(camera_T_part.translation().z()));
  const float cell = kCellMm / depth;  // angular cell at the part's distance
  int u0 = INT32_MAX, v0 = INT32_MAX, u1 = INT32_MIN, v1 = INT32_MIN;
  std::vector<std::pair<int, int>> cells(facing.size());
  for (size_t i = 0; i < facing.size(); ++i) {
    const auto& q = facing[i];
    const int u = static_cast<int>(std::floor(q.x / q.z / cell)), v = static_cast<int>(std::floor(q.y / q.z / cell));
    cells[i] = {u, v};
    u0 = std::min(u0, u), v0 = std::min(v0, v), u1 = std::max(u1, u), v1 = std::max(v1, v);
  }
  const int w = u1 - u0 + 1, h = v1 - v0 + 1;
  std::vector<float> zbuf(static_cast<size_t>(w) * static_cast<size_t>(h), INFINITY);
  for (size_t i = 0; i < facing.size(); ++i) {
    float& z = zbuf[static_cast<size_t>(cells[i].second - v0) * static_cast<size_t>(w) + static_cast<size_t>(cells[i].first - u0)];
    z = std::min(z, facing[i].z);
  }
  out->reserve(facing.size());
  for (size_t i = 0; i < facing.size(); ++i) {
    const float z = zbuf[static_cast<size_t>(cells[i].second - v0) * static_cast<size_t>(w) + static_cast<size_t>(cells[i].first - u0)];
    // A surface seen obliquely spans more depth within one cell than a face-on one.
    const Eigen::Vector3f q = facing[i].getVector3fMap();
    const float c = std::clamp(-Eigen::Vector3f(facing[i].normal_x, facing[i].normal_y, facing[i].normal_z).dot(q.normalized()), 0.05f, 1.0f);
    const float tolerance = std::min(60.0f, std::max(kDepthToleranceMm, kCellMm * std::sqrt(1 - c * c) / c * 1.5f));
    if (facing[i].z <= z + tolerance) out->push_back(facing[i]);
  }
  return out;
}

Pose canonicalSpin(const Pose& camera_T_part) {
  Pose out = camera_T_part;
  Eigen::Matrix3d R = camera_T_part.linear();
  const Eigen::Vector3d z = R.col(2);
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  if (x.norm() < 1e-3) x = Eigen::Vector3d::UnitY() - z * z.y();
  x.normalize();
  R.col(0) = x;
  R.col(1) = z.cross(x);
  out.linear() = R;
  out.translation() = camera_T_part * Eigen::Vector3d::Zero();
  return out;
}

RegistrationResult registerCluster(const Cloud& cluster, const PartModel& model, const RegistrationOptions& o) {
  const auto t0 = Clock::now();
  RegistrationResult r;
  // A subsample of the cluster drives ICP; every point scores.
  Cloud::Ptr src(new Cloud), quick_pts(new Cloud);
  const size_t step = std::max<size_t>(1, cluster.size() / static_cast<size_t>(o.max_source_points));
  for (size_t i = 0; i < cluster.size(); i += step) src->push_back(cluster.points[i]);
  const size_t qstep = std::max<size_t>(1, cluster.size() / 150);
  for (size_t i = 0; i < cluster.size(); i += qstep) quick_pts->push_back(cluster.points[i]);
  const ClusterData source(src), quick(quick_pts);

  std::vector<Eigen::Vector3d> pts, normals;
  for (const auto& p : cluster.points) {
    pts.push_back(p.getVector3fMap().cast<double>());
    const Eigen::Vector3d n(p.normal_x, p.normal_y, p.normal_z);
    if (n.allFinite() && n.norm() > 0.5) normals.push_back(n.normalized());
  }
  Eigen::Vector3d centroid, spread;
  const Eigen::Matrix3d axes = principalAxes(pts, &centroid, &spread);

  // Rotation hypotheses.
  std::vector<Eigen::Matrix3d> rotations;
  if (model.symmetry == Symmetry::kRotationalZ) {
    // Only the axis matters: PCA axes of the points, and the extremes of the normals' scatter
    // (a cylinder's side normals are perpendicular to its axis; an end face's are parallel).
    std::vector<Eigen::Vector3d> candidates = {axes.col(0), axes.col(1), axes.col(2)};
    if (o.up) {
      const Eigen::Vector3d up = o.up->normalized();
      candidates.push_back(up);
      const Eigen::Vector3d flat = axes.col(0) - up * up.dot(axes.col(0));
      if (flat.norm() > 1e-3) candidates.push_back(flat.normalized());
    }
    if (normals.size() > 10) {
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      for (const auto& n : normals) S += n * n.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
      candidates.push_back(es.eigenvectors().col(0));
      candidates.push_back(es.eigenvectors().col(2));
    }
    std::vector<Eigen::Vector3d> distinct;
    for (const auto& c : candidates) {
      for (double sign : {1.0, -1.0}) {
        const Eigen::Vector3d a = sign * c.normalized();
        bool dup = false;
        for (const auto& d : distinct) dup = dup || a.dot(d) > std::cos(15 * M_PI / 180);
        if (!dup) distinct.push_back(a);
      }
    }
    for (const auto& a : distinct) rotations.push_back(rotationTaking(Eigen::Vector3d::UnitZ(), a));
  } else {
    rotations = frameAmbiguities(axes, model.principal_axes);
    if (spread[1] > 0.6 * spread[0]) {
      // The two largest spreads are alike (a square face seen alone): PCA leaves the in-plane
      // axes to chance. The outline's minimum-area rectangle fixes them, as the bit placer's
      // Canny + minimum-area rectangle does in 2D; the model's own axes are its faces' normals.
      const Eigen::Vector3d n = axes.col(2), u = axes.col(0), v = n.cross(u);
      std::vector<cv::Point2f> flat;
      flat.reserve(pts.size());
      for (const auto& p : pts) {
        const Eigen::Vector3d d = p - centroid;
        flat.emplace_back(static_cast<float>(d.dot(u)), static_cast<float>(d.dot(v)));
      }
      const double a = cv::minAreaRect(flat).angle * M_PI / 180.0;
      Eigen::Matrix3d F;
      F.col(0) = std::cos(a) * u + std::sin(a) * v;
      F.col(2) = n;
      F.col(1) = n.cross(F.col(0));
      rotations = frameAmbiguities(F, Eigen::Matrix3d::Identity());  // instead of PCA's chance axes
    }
  }

  // Coarse: each hypothesis placed so its visible side's centroid meets the cluster's, a short
  // loose ICP, scored on a subsample; the best two are refined.
  struct Hyp {
    Pose pose;
    Score score;
  };
  std::vector<Hyp> hyps;
  for (const auto& R : rotations) {
    Pose p = Pose::Identity();
    p.linear() = R;
    p.translation() = centroid - R * model.centroid;
    for (int k = 0; k < 2; ++k) {  // the visible side depends on the position: iterate twice
      Cloud::Ptr vis = visibleSide(model, p);
      if (vis->empty()) break;
      Eigen::Vector3d vc = Eigen::Vector3d::Zero();
      for (const auto& q : vis->points) vc += q.getVector3fMap().cast<double>();
      vc /= static_cast<double>(vis->size());
      p.translation() += centroid - vc;
    }
    bool conv = false;
    p = refine(quick, model, p, {o.coarse_correspondence_mm}, 10, false, &conv);
    hyps.push_back({p, scorePose(quick, model, p, o.inlier_mm * 2)});
  }
  r.hypotheses = static_cast<int>(hyps.size());
  std::sort(hyps.begin(), hyps.end(), [](const Hyp& a, const Hyp& b) { return better(a.score, b.score); });
  Score best_score;
  // The best coarse hypothesis is refined; the runner-up too when the two are close.
  const size_t refine_count =
      hyps.size() > 1 && !better(hyps[0].score, Score{hyps[1].score.fitness + 0.1, 0, hyps[1].score.coverage + 0.1})
          ? 2
          : 1;
  for (size_t i = 0; i < std::min(refine_count, hyps.size()); ++i) {
    bool conv = false;
    // Point-to-point with a shrinking pairing distance; optionally a point-to-plane last stage.
    Pose p = refine(source, model, hyps[i].pose,
                    {std::max(o.max_correspondence_mm * 2, 12.0), o.max_correspondence_mm, o.max_correspondence_mm / 2},
                    o.iterations, false, &conv);
    if (conv && o.point_to_plane) p = refine(source, model, p, {o.max_correspondence_mm / 2}, o.iterations, true, &conv);
    const Score s = scorePose(source, model, p, o.inlier_mm);
    if (i == 0 || better(s, best_score)) {
      best_score = s;
      r.camera_T_part = p;
      r.converged = conv;
    }
  }
  r.fitness = best_score.fitness;
  r.rmse_mm = best_score.rmse;
  r.coverage = best_score.coverage;
  if (model.symmetry == Symmetry::kRotationalZ) r.camera_T_part = canonicalSpin(r.camera_T_part);
  r.elapsed_ms = msSince(t0);
  return r;
}

GraspResult selectGrasps(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                         const Pose& base_T_camera, const GraspOptions& o) {
  const auto t0 = Clock::now();
  GraspResult r;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  XYZ::Ptr sc(new XYZ);
  pcl::copyPointCloud(scene, *sc);
  if (!sc->empty()) tree.setInputCloud(sc);
  const Eigen::Vector3d down_in_camera = base_T_camera.linear().transpose() * Eigen::Vector3d(0, 0, -1);
  const double s2 = o.stroke_mm / 2, th = o.finger_thickness_mm, w2 = o.finger_width_mm / 2;
  const double zmin = -(o.finger_length_mm + o.approach_mm);

  // Finger boxes (open), swept from the approach pose to the grasp, in the grasp frame.
  const auto collides = [&](const Pose& camera_T_grasp) {
    // Sample the swept boxes; query the scene around each sample.
    const double step = std::max(3.0, o.clearance_mm * 1.5);
    std::vector<int> idx;
    std::vector<float> d2;
    const double radius = step * 0.75 + o.clearance_mm;
    for (double side : {-1.0, 1.0}) {
      for (double z = zmin; z <= 0.0; z += step) {
        for (double y = -w2; y <= w2 + 1e-9; y += step) {
          for (double x = s2; x <= s2 + th + 1e-9; x += step) {
            const Eigen::Vector3d g(side * x, y, z);
            const Eigen::Vector3d c = camera_T_grasp * g;
            if (o.camera_T_bin) {
              const Eigen::Vector3d b = o.camera_T_bin->inverse() * c;
              if (std::abs(b.x()) > o.bin_inner_mm.x() / 2 || std::abs(b.y()) > o.bin_inner_mm.y() / 2 || b.z() < 1.0)
                return true;
            }
            if (sc->empty()) continue;
            pcl::PointXYZ q(static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z()));
            if (tree.radiusSearch(q, radius, idx, d2, 1) > 0) return true;
          }
        }
      }
    }
    return false;
  };

  for (size_t i = 0; i < objects.size(); ++i) {
    const PerceivedPart& obj = objects[i];
    for (const auto& g : model.grasps) {
      std::vector<Pose> trials;
      const int spins = model.symmetry == Symmetry::kRotationalZ ? o.spins : 1;
      for (int s = 0; s < spins; ++s) {
        const Pose spin(Eigen::AngleAxisd(2 * M_PI * s / spins, Eigen::Vector3d::UnitZ()));
        trials.push_back(obj.camera_T_part * spin * g.part_T_grasp);
      }
      // Most vertical approach first.
      std::sort(trials.begin(), trials.end(), [&](const Pose& a, const Pose& b) {
        return a.linear().col(2).dot(down_in_camera) > b.linear().col(2).dot(down_in_camera);
      });
      for (const Pose& camera_T_grasp : trials) {
        if (angleBetweenDeg(camera_T_grasp.linear().col(2), down_in_camera) > o.approach_cone_deg) {
          ++r.rejected_cone;
          break;  // sorted: the rest tilt more
        }
        if (collides(camera_T_grasp)) {
          ++r.rejected_collision;
          continue;
        }
        GraspCandidate c;
        c.object = static_cast<int>(i);
        c.name = g.name;
        c.camera_T_grasp = camera_T_grasp;
        c.base_T_grasp = base_T_camera * camera_T_grasp;
        c.score = obj.score;
        r.grasps.push_back(c);
        break;  // one grasp per configured grasp and object
      }
    }
  }
  if (o.order == "most_visible") {
    std::stable_sort(r.grasps.begin(), r.grasps.end(), [&](const GraspCandidate& a, const GraspCandidate& b) {
      return objects[static_cast<size_t>(a.object)].points > objects[static_cast<size_t>(b.object)].points;
    });
  } else {
    std::stable_sort(r.grasps.begin(), r.grasps.end(), [](const GraspCandidate& a, const GraspCandidate& b) {
      return a.base_T_grasp.translation().z() > b.base_T_grasp.translation().z();
    });
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

}  // namespace picker::perception
