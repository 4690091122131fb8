#include "perception/recognition.hpp"

#include <pcl/common/transforms.h>

#include <Eigen/Eigenvalues>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>
#include <pcl/registration/transformation_estimation_svd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <type_traits>
#include <opencv2/imgproc.hpp>

#include "perception/part_frames.hpp"
#include "perception/two_threads.hpp"

namespace picker::perception {

double supportRadiusMm(double inlier_mm) { return std::max(2.0 * inlier_mm, 6.0); }

namespace {
using Clock = std::chrono::steady_clock;

using XYZ = pcl::PointCloud<pcl::PointXYZ>;
// Visible-side z-buffer cells: each must hold a sample of any surface facing the camera, or the
// surface behind shows through: 3 mm for the model as sampled, coarser for its sparse copy.
constexpr double kZBufferCellMm = 3.0, kSparseZBufferCellMm = 9.0;
// A symmetric part's axis within this of the floor's normal: standing.
constexpr double kStandingDeg = 20.0;
// Whether a symmetric part's axis stands within kStandingDeg of the unit vector up: pointing along
// it (way 1), against it (way -1), or either way (0).
bool standing(const Pose& camera_T_part, const Eigen::Vector3d& up, int way = 0) {
  const double c = camera_T_part.linear().col(2).dot(up);
  return (way == 0 ? std::abs(c) : way * c) >= std::cos(kStandingDeg * M_PI / 180);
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


// A cluster subsample and the support cells it is scored against, built once per cluster: the
// scene's when given, else its own points' at supportRadiusMm of the inlier distance.
struct ClusterData {
  Cloud::Ptr points;
  XYZ::Ptr xyz;
  double inlier_mm;  // fitness and RMSE at this distance
  std::shared_ptr<const SupportCells> support;  // coverage
  ClusterData(Cloud::Ptr p, double inlier, std::shared_ptr<const SupportCells> scene = nullptr)
      : points(std::move(p)),
        xyz(copyXyz(*points)),
        inlier_mm(inlier),
        support(scene ? std::move(scene) : std::make_shared<const SupportCells>(*xyz, supportRadiusMm(inlier))) {}

 private:
  static XYZ::Ptr copyXyz(const Cloud& c) {
    XYZ::Ptr out(new XYZ);
    pcl::copyPointCloud(c, *out);
    return out;
  }
};

template <class Sink>
void forEachVisible(const Cloud& model, const Pose& camera_T_part, double zbuffer_cell_mm, const Sink& sink);

// coarse: the visible side from the sparse model (ranking hypotheses); else from every sample
// (the figures that accept or reject a part).
Score scorePose(const ClusterData& c, const PartModel& model, const Pose& camera_T_part, bool coarse) {
  Score s;
  if (c.xyz->empty()) return s;
  const double inlier_mm = c.inlier_mm;
  // Fitness: cluster points near the model surface (the model's nearest-point grid, part frame).
  const Eigen::Isometry3f part_T_camera = camera_T_part.inverse().cast<float>();
  size_t in = 0;
  double sum = 0;
  const float limit = static_cast<float>(inlier_mm * inlier_mm);
  for (const auto& p : c.xyz->points) {
    const Eigen::Vector3f q = part_T_camera * p.getVector3fMap();
    const int i = model.grid->lookup(q, !coarse);
    if (i < 0) continue;
    const float e = (model.grid->points[static_cast<size_t>(i)] - q).squaredNorm();
    if (e <= limit) {
      ++in;
      sum += e;
    }
  }
  s.fitness = static_cast<double>(in) / static_cast<double>(c.xyz->size());
  s.rmse = in ? std::sqrt(sum / static_cast<double>(in)) : 1e9;
  // Coverage: visible model points with a scene point nearby (guards against a model that
  // explains a small cluster while most of it would be seen where nothing is).
  thread_local std::vector<Eigen::Vector3f> vis;
  vis.clear();
  forEachVisible(coarse ? *model.sparse : *model.points, camera_T_part, coarse ? kSparseZBufferCellMm : kZBufferCellMm,
                 [&](const Eigen::Vector3f& q, const Eigen::Vector3f&) { vis.push_back(q); });
  if (vis.empty()) return s;
  // A subsample of the visible side is enough for a ratio.
  size_t supported = 0, tested = 0;
  // (ranking coarse hypotheses, 150 samples: the same detections as 400 over 60 bins, 30-50 ms less)
  const size_t step = std::max<size_t>(1, vis.size() / (coarse ? 150 : 400));
  for (size_t i = 0; i < vis.size(); i += step, ++tested) supported += c.support->anyWithin(vis[i]);
  s.coverage = static_cast<double>(supported) / static_cast<double>(tested);
  return s;
}

double quality(const Score& s) { return poseQuality(s.fitness, s.coverage); }

bool better(const Score& a, const Score& b) {
  const double qa = quality(a), qb = quality(b);
  if (std::abs(qa - qb) > 0.02) return qa > qb;
  return a.rmse < b.rmse;
}

// ICP of the observed points onto the model, with a shrinking correspondence distance. The
// observed points go to the model (never the model to the scene), so unseen model surface never
// pulls the pose: each observed point pairs with the surface it lies on. Correspondences come from
// the model's nearest-point grid; each step's rigid transform from PCL's estimators: SVD
// (point-to-point, as in the papers), linear least squares point-to-plane, or Levenberg-Marquardt
// point-to-plane for a rotationally symmetric part (its spin leaves the linear system singular).
enum class Metric { kPointToPoint, kPointToPlane };

// The floor a pose may rest on (camera frame, n.p + d > 0 towards the camera, |n| = 1) and how
// near its lowest point must come to rest on it.
struct Contact {
  Eigen::Vector3f n;
  float d;
  float within_mm;
  static std::optional<Contact> of(const RegistrationOptions& o) {
    if (!o.floor || o.contact_mm <= 0) return std::nullopt;
    const double norm = o.floor->head<3>().norm();
    return Contact{(o.floor->head<3>() / norm).cast<float>(), static_cast<float>((*o.floor)[3] / norm),
                   static_cast<float>(o.contact_mm)};
  }
  float heightOf(const Eigen::Vector3f& camera_point) const { return n.dot(camera_point) + d; }
};

Pose refine(const ClusterData& c, const PartModel& model, Pose camera_T_part, const std::vector<double>& schedule,
            int iterations, Metric metric, bool* converged, bool accelerate = false, const Contact* contact = nullptr) {
  using Estimator = pcl::registration::TransformationEstimation<Point, Point, float>;
  static const std::shared_ptr<Estimator> svd =
      std::make_shared<pcl::registration::TransformationEstimationSVD<Point, Point, float>>();
  static const std::shared_ptr<Estimator> lls =
      std::make_shared<pcl::registration::TransformationEstimationPointToPlaneLLS<Point, Point, float>>();
  // LM keeps state between calls: one per call, not shared between threads.
  std::shared_ptr<Estimator> estimator = svd;
  if (metric == Metric::kPointToPlane)
    estimator = model.symmetry == Symmetry::kRotationalZ
                    ? std::make_shared<pcl::registration::TransformationEstimationPointToPlane<Point, Point, float>>()
                    : lls;
  // On a smooth surface sampled every 3 mm, pairs with the nearest samples hold the pose where the
  // samples happen to lie (ICP's lock-in); in the final stage a symmetric part's pairs take the foot
  // point on the sample's tangent plane instead, which holds the bobbins' position and axis
  // better. The cube's sharp edges made its axis worse that way, so it keeps the samples. The foot
  // is as far from its sample as the pairing distance lets it be: held to 3 mm, the points with no
  // sample that near paired with the bare sample and made the objective lumpy along a tower's
  // axis.
  const bool to_foot = metric == Metric::kPointToPoint && model.symmetry == Symmetry::kRotationalZ;
  Cloud src, tgt;
  src.reserve(c.points->size());
  tgt.reserve(c.points->size());
  *converged = false;
  Eigen::Isometry3f part_T_camera = camera_T_part.inverse().cast<float>();
  for (double corr : schedule) {
    const float max_d2 = static_cast<float>(corr * corr);
    const bool precise = corr < 6.0;  // the final, tight stage; the loose ones only need to get close
    // The tight stage pairs with the twice-dense samples when the model has them: with the steps
    // below, they hold the bobbins' position better than the 3 mm samples.
    const bool dense = precise && model.dense_grid;
    const NearestPointGrid& grid = dense ? *model.dense_grid : *model.grid;
    const Cloud& samples = dense ? *model.dense : *model.points;
    // Resting contact, in the tight stage: the samples within kContactBandMm of the lowest at its
    // start, found once, each with its height over the lowest then.
    std::vector<std::pair<int, float>> low;
    if (contact && precise) {
      const Eigen::Isometry3f camera_T = part_T_camera.inverse();
      std::vector<float> h(model.points->size());
      for (size_t k = 0; k < h.size(); ++k) h[k] = contact->heightOf(camera_T * model.points->points[k].getVector3fMap());
      const float lowest = *std::min_element(h.begin(), h.end());
      for (size_t k = 0; k < h.size(); ++k)
        if (h[k] < lowest + static_cast<float>(kContactBandMm)) low.emplace_back(static_cast<int>(k), h[k] - lowest);
      if (low.size() > kContactPairs) {
        std::vector<std::pair<int, float>> every;
        const size_t stride = low.size() / kContactPairs + 1;
        for (size_t k = 0; k < low.size(); k += stride) every.push_back(low[k]);
        low.swap(every);
      }
    }
    // The pairs for a pose, into src and tgt; returns the sum of squared pair distances, each held
    // to the pairing distance (a point without a pair counts as that far).
    const auto pairUp = [&](const Eigen::Isometry3f& pose) {
      src.clear();
      tgt.clear();
      double cost = 0;
      for (const auto& p : c.points->points) {
        const Eigen::Vector3f q = pose * p.getVector3fMap();
        const int i = grid.lookup(q, precise);
        if (i < 0 || (grid.points[static_cast<size_t>(i)] - q).squaredNorm() > max_d2) {
          cost += max_d2;
          continue;
        }
        Point s;
        s.getVector3fMap() = q;
        src.push_back(s);
        const Point& m = samples.points[static_cast<size_t>(i)];
        Point target = m;
        if (to_foot && precise) {
          const Eigen::Vector3f n(m.normal_x, m.normal_y, m.normal_z), d = q - m.getVector3fMap();
          const Eigen::Vector3f along = d - n * n.dot(d);
          target.getVector3fMap() += along;
        }
        tgt.push_back(target);
        cost += std::min((target.getVector3fMap() - q).squaredNorm(), max_d2);
      }
      if (!low.empty()) {
        // Once the pose comes within contact of the floor, it rests there: its lowest samples pair
        // with the floor, each where it stands when the lowest touches (the same samples all the
        // stage, so its steps settle rather than follow whichever sample is lowest).
        const Eigen::Isometry3f camera_T = pose.inverse();
        const Eigen::Vector3f n = pose.linear() * contact->n;  // part frame
        thread_local std::vector<float> gaps;
        gaps.clear();
        for (const auto& [k, above] : low)
          gaps.push_back(contact->heightOf(camera_T * model.points->points[static_cast<size_t>(k)].getVector3fMap()) - above);
        if (*std::min_element(gaps.begin(), gaps.end()) < contact->within_mm) {
          for (size_t j = 0; j < low.size(); ++j) {
            Point floor_point, sample;
            sample.getVector3fMap() = model.points->points[static_cast<size_t>(low[j].first)].getVector3fMap();
            floor_point.getVector3fMap() = sample.getVector3fMap() - gaps[j] * n;
            src.push_back(floor_point);
            tgt.push_back(sample);
            cost += gaps[j] * gaps[j];
          }
        }
      }
      return cost;
    };
    // Pairs with the foot on the tangent plane leave a tapered part's slide along its axis almost
    // free, and each SVD step takes only a small part of what is left (a tower 2 mm off: 0.01 mm),
    // so the steps shrink below the stopping size while still on the way. When a step goes the way
    // of the last one and is shorter, the rest of that geometric series is taken at once (the
    // acceleration of Besl and McKay's ICP), kept only if it pairs better. The tower seen by half
    // (test SlidesAHalfSeenTaperedPartFurtherAlongItsAxis): 20 mm short of its place -> 10 mm.
    const bool longer_steps = accelerate && precise && to_foot;
    Eigen::Matrix<float, 6, 1> last = Eigen::Matrix<float, 6, 1>::Zero();  // a step's twist: mm, and rad x radius
    bool has_last = false;
    int plain_steps = 2;  // since the last longer step: stop only after two plain ones
    bool paired = false;  // src and tgt already hold the pairs of part_T_camera
    for (int it = 0; it < iterations; ++it) {
      if (!paired) pairUp(part_T_camera);
      paired = false;
      Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
      if (src.size() >= 6) estimator->estimateRigidTransformation(src, tgt, T);
      if (src.size() < 6 || !T.allFinite()) {
        *converged = false;
        break;
      }
      Eigen::Isometry3f step(T);
      step.linear() = orthonormalized(step.linear().cast<double>()).cast<float>();
      const Eigen::AngleAxisf turn(step.linear());
      Eigen::Matrix<float, 6, 1> twist;
      twist << step.translation(), turn.axis() * turn.angle() * static_cast<float>(model.radius_mm);
      const Eigen::Isometry3f next = step * part_T_camera;
      *converged = true;  // as PCL's default criteria: a step was taken; running out of iterations is not failure
      if (longer_steps && has_last && twist.norm() < last.norm() && twist.dot(last) > 0.95f * twist.norm() * last.norm()) {
        const float ratio = twist.norm() / last.norm(), rest = std::min(ratio / (1 - ratio), 50.0f);
        Eigen::Isometry3f longer = Eigen::Isometry3f::Identity();
        longer.linear() = Eigen::AngleAxisf(turn.angle() * (1 + rest), turn.axis()).toRotationMatrix();
        longer.translation() = step.translation() * (1 + rest);
        const Eigen::Isometry3f further = longer * part_T_camera;
        if (pairUp(further) < pairUp(next)) {
          part_T_camera = further;
          has_last = false;
          plain_steps = 0;
          continue;
        }
        paired = true;  // the last pairs were next's, where this step goes
      }
      last = twist;
      has_last = true;
      part_T_camera = next;
      if (++plain_steps >= 2 && turn.angle() < 1e-4f && step.translation().norm() < 1e-2f) break;  // 0.006 deg, 0.01 mm
    }
    if (!*converged) break;
  }
  camera_T_part = part_T_camera.inverse().cast<double>();
  camera_T_part.linear() = orthonormalized(camera_T_part.linear());
  return camera_T_part;
}
}  // namespace

// The grid is built with the part model (part_model.cpp); its lookup lives here, beside the
// scoring and ICP loops that call it for every point, so that it can be inlined into them.
int NearestPointGrid::lookup(const Eigen::Vector3f& q, bool precise) const {
  const Eigen::Vector3f g = (q - origin) / cell_mm;
  const int x = static_cast<int>(std::lround(g.x())), y = static_cast<int>(std::lround(g.y())),
            z = static_cast<int>(std::lround(g.z()));
  if (x < 0 || y < 0 || z < 0 || x >= size.x() || y >= size.y() || z >= size.z()) return -1;
  const size_t sx = static_cast<size_t>(size.x()), sxy = sx * static_cast<size_t>(size.y());
  const size_t c = static_cast<size_t>(z) * sxy + static_cast<size_t>(y) * sx + static_cast<size_t>(x);
  int best = nearest[c];
  if (best < 0) return -1;
  // The cell stores the point nearest its centre; a neighbour's may be nearer to q itself.
  float best_d2 = (points[static_cast<size_t>(best)] - q).squaredNorm();
  for (int dz = -1; dz <= 1 && precise; ++dz) {
    if (z + dz < 0 || z + dz >= size.z()) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      if (y + dy < 0 || y + dy >= size.y()) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        if (x + dx < 0 || x + dx >= size.x()) continue;
        const int i = nearest[static_cast<size_t>(z + dz) * sxy + static_cast<size_t>(y + dy) * sx + static_cast<size_t>(x + dx)];
        if (i < 0 || i == best) continue;
        const float d2 = (points[static_cast<size_t>(i)] - q).squaredNorm();
        if (d2 < best_d2) best_d2 = d2, best = i;
      }
    }
  }
  // Descent on the model's neighbour graph: the cells' candidates are each nearest to a cell
  // centre, not to q; a step to a closer neighbouring sample fixes the rest.
  for (bool moved = true; moved;) {
    moved = false;
    for (int32_t i : neighbours[static_cast<size_t>(best)]) {
      if (i < 0) break;
      const float d2 = (points[static_cast<size_t>(i)] - q).squaredNorm();
      if (d2 < best_d2) best_d2 = d2, best = i, moved = true;
    }
  }
  return best;
}

IcpResult icp(const Cloud& source, const Cloud& target, const IcpOptions& o) {
  const auto t0 = Clock::now();
  IcpResult r;
  if (source.empty() || target.empty()) return r;
  Eigen::Matrix4f T;
  // PCL's ICP on two clouds of one point type: the transform, and whether it converged.
  const auto align = [&](auto& reg, const auto& src, const auto& tgt) {
    reg.setInputSource(src);
    reg.setInputTarget(tgt);
    reg.setMaxCorrespondenceDistance(o.max_correspondence);
    reg.setMaximumIterations(o.iterations);
    reg.setTransformationEpsilon(1e-10);
    reg.setEuclideanFitnessEpsilon(1e-10);
    std::remove_cvref_t<decltype(*src)> aligned;
    reg.align(aligned);
    r.converged = reg.hasConverged();
    return Eigen::Matrix4f(reg.getFinalTransformation());
  };
  if (o.point_to_plane) {
    pcl::IterativeClosestPointWithNormals<Point, Point> reg;
    T = align(reg, Cloud::Ptr(new Cloud(source)), Cloud::Ptr(new Cloud(target)));
  } else {
    XYZ::Ptr src(new XYZ), tgt(new XYZ);
    pcl::copyPointCloud(source, *src);
    pcl::copyPointCloud(target, *tgt);
    pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> reg;
    T = align(reg, src, tgt);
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
  return visibleSide(*model.points, camera_T_part, kZBufferCellMm);
}

namespace {
// The visible side's points, each handed to sink(q, n) in the camera frame. Back-face culling,
// then a coarse z-buffer over viewing directions: a concave part (a bobbin's bore) hides some of
// its camera-facing surface behind itself.
template <typename Sink>
void forEachVisible(const Cloud& model, const Pose& camera_T_part, double zbuffer_cell_mm, const Sink& sink) {
  constexpr float kDepthToleranceMm = 5.0f, kMaxToleranceMm = 60.0f, kMinIncidenceCos = 0.26f;  // 75 degrees
  const float kCellMm = static_cast<float>(zbuffer_cell_mm);
  const Eigen::Isometry3f T = camera_T_part.cast<float>();
  const Eigen::Matrix3f R = T.linear();
  struct Facing {
    Eigen::Vector3f q, n;
  };
  thread_local std::vector<Facing> facing;
  facing.clear();
  for (const auto& p : model.points) {
    const Eigen::Vector3f q = T * p.getVector3fMap();
    const Eigen::Vector3f n = R * Eigen::Vector3f(p.normal_x, p.normal_y, p.normal_z);
    // Faces the camera, and not so obliquely that a time-of-flight sensor returns no data there.
    if (q.z() > 1.0f && n.dot(q) < -kMinIncidenceCos * q.norm()) facing.push_back({q, n});
  }
  if (facing.empty()) return;
  const float depth = std::max(1.0f, static_cast<float>(camera_T_part.translation().z()));
  const float cell = kCellMm / depth;  // angular cell at the part's distance
  int u0 = INT32_MAX, v0 = INT32_MAX, u1 = INT32_MIN, v1 = INT32_MIN;
  thread_local std::vector<std::pair<int, int>> cells;
  cells.resize(facing.size());
  for (size_t i = 0; i < facing.size(); ++i) {
    const auto& q = facing[i].q;
    const int u = static_cast<int>(std::floor(q.x() / q.z() / cell)), v = static_cast<int>(std::floor(q.y() / q.z() / cell));
    cells[i] = {u, v};
    u0 = std::min(u0, u), v0 = std::min(v0, v), u1 = std::max(u1, u), v1 = std::max(v1, v);
  }
  const int w = u1 - u0 + 1, h = v1 - v0 + 1;
  thread_local std::vector<float> zbuf;
  zbuf.assign(static_cast<size_t>(w) * static_cast<size_t>(h), INFINITY);
  for (size_t i = 0; i < facing.size(); ++i) {
    float& z = zbuf[static_cast<size_t>(cells[i].second - v0) * static_cast<size_t>(w) + static_cast<size_t>(cells[i].first - u0)];
    z = std::min(z, facing[i].q.z());
  }
  for (size_t i = 0; i < facing.size(); ++i) {
    const float z = zbuf[static_cast<size_t>(cells[i].second - v0) * static_cast<size_t>(w) + static_cast<size_t>(cells[i].first - u0)];
    const Eigen::Vector3f& q = facing[i].q;
    // The tolerance below lies between kDepthToleranceMm and kMaxToleranceMm: only depths between
    // need it worked out.
    if (q.z() <= z + kDepthToleranceMm) {
      sink(q, facing[i].n);
      continue;
    }
    if (q.z() > z + kMaxToleranceMm) continue;
    // A surface seen obliquely spans more depth within one cell than a face-on one.
    const float c = std::clamp(-facing[i].n.dot(q.normalized()), 0.05f, 1.0f);
    const float tolerance = std::min(kMaxToleranceMm, std::max(kDepthToleranceMm, kCellMm * std::sqrt(1 - c * c) / c * 1.5f));
    if (q.z() <= z + tolerance) sink(q, facing[i].n);
  }
}

// The visible side's centroid, without the cloud (hypotheses are placed by it).
std::optional<Eigen::Vector3d> visibleCentroid(const Cloud& model, const Pose& camera_T_part, double zbuffer_cell_mm) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  size_t n = 0;
  forEachVisible(model, camera_T_part, zbuffer_cell_mm, [&](const Eigen::Vector3f& q, const Eigen::Vector3f&) {
    sum += q.cast<double>();
    ++n;
  });
  if (n == 0) return std::nullopt;
  return sum / static_cast<double>(n);
}
}  // namespace

Cloud::Ptr visibleSide(const Cloud& model, const Pose& camera_T_part, double zbuffer_cell_mm) {
  Cloud::Ptr out(new Cloud);
  forEachVisible(model, camera_T_part, zbuffer_cell_mm, [&](const Eigen::Vector3f& q, const Eigen::Vector3f& n) {
    Point o;
    o.getVector3fMap() = q;
    o.normal_x = n.x();
    o.normal_y = n.y();
    o.normal_z = n.z();
    out->push_back(o);
  });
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

namespace {
// The fine stage from one start: point-to-point with a shrinking pairing distance, optionally a
// point-to-plane last stage. Empty when the pose sinks the part through the floor.
struct Fine {
  Pose pose;
  Score score;
  bool converged = false;
};
double sinksMm(const PartModel& model, const RegistrationOptions& o, const Pose& camera_T_part) {
  if (!o.floor) return 0.0;
  const Eigen::Vector3d n = o.floor->head<3>();
  const double norm = n.norm();
  double lowest = INFINITY;
  for (const auto& q : model.sparse->points)
    lowest = std::min(lowest, (n.dot(camera_T_part * q.getVector3fMap().cast<double>()) + (*o.floor)[3]) / norm);
  return -lowest;
}
std::optional<Fine> fineStage(const ClusterData& source, const PartModel& model, const Pose& start,
                              const RegistrationOptions& o) {
  const std::optional<Contact> contact = Contact::of(o);
  Fine f;
  f.pose = refine(source, model, start,
                  {std::max(o.max_correspondence_mm * 2, 12.0), o.max_correspondence_mm, o.max_correspondence_mm / 2},
                  o.iterations, Metric::kPointToPoint, &f.converged, o.accelerate, contact ? &*contact : nullptr);
  if (f.converged && o.point_to_plane)
    f.pose = refine(source, model, f.pose, {o.max_correspondence_mm / 2}, o.iterations, Metric::kPointToPlane, &f.converged);
  if (sinksMm(model, o, f.pose) > o.floor_tolerance_mm) return std::nullopt;
  f.score = scorePose(source, model, f.pose, false);
  return f;
}
ClusterData sourceOf(const Cloud& cluster, const RegistrationOptions& o) {
  Cloud::Ptr src(new Cloud);
  const size_t step = std::max<size_t>(1, cluster.size() / static_cast<size_t>(o.max_source_points));
  for (size_t i = 0; i < cluster.size(); i += step) src->push_back(cluster.points[i]);
  return ClusterData(src, o.inlier_mm, o.scene_support);
}
}  // namespace

std::vector<RegistrationResult> refineOnCluster(const Cloud& cluster, const PartModel& model, const std::vector<Pose>& starts,
                                                const RegistrationOptions& o) {
  const ClusterData source = sourceOf(cluster, o);
  std::vector<RegistrationResult> out;
  for (const auto& start : starts) {
    const auto t0 = Clock::now();
    RegistrationResult r;
    if (const auto f = fineStage(source, model, start, o)) {
      r.camera_T_part = model.symmetry == Symmetry::kRotationalZ ? canonicalSpin(f->pose) : f->pose;
      r.fitness = f->score.fitness;
      r.coverage = f->score.coverage;
      r.rmse_mm = f->score.rmse;
      r.converged = f->converged;
    }
    r.hypotheses = 1;
    r.elapsed_ms = msSince(t0);
    out.push_back(r);
  }
  return out;
}

namespace {

// A cluster's points and unit normals, with its principal axes, centroid and spreads.
struct ClusterShape {
  std::vector<Eigen::Vector3d> points, normals;
  Eigen::Matrix3d axes;
  Eigen::Vector3d centroid, spread;
};

ClusterShape shapeOf(const Cloud& cluster) {
  ClusterShape c;
  for (const auto& p : cluster.points) {
    c.points.push_back(p.getVector3fMap().cast<double>());
    const Eigen::Vector3d n(p.normal_x, p.normal_y, p.normal_z);
    if (n.allFinite() && n.norm() > 0.5) c.normals.push_back(n.normalized());
  }
  c.axes = principalAxes(c.points, &c.centroid, &c.spread);
  return c;
}

// A rotationally symmetric part: only its axis matters. The guesses are the PCA axes of the
// points and the extremes of the normals' scatter (a cylinder's side normals are perpendicular to
// its axis; an end face's are parallel), and, with the up direction known, up and the flat axis.
std::vector<Eigen::Matrix3d> axisHypotheses(const ClusterShape& c, const PartModel& model, const RegistrationOptions& o) {
  const Eigen::Matrix3d& axes = c.axes;
  std::vector<Eigen::Vector3d> candidates = {axes.col(0), axes.col(1), axes.col(2)};
  if (o.up) {
    const Eigen::Vector3d up = o.up->normalized();
    candidates.push_back(up);
    const Eigen::Vector3d flat = axes.col(0) - up * up.dot(axes.col(0));
    if (flat.norm() > 1e-3) {
      candidates.push_back(flat.normalized());
      // A tapered part lying on its side has its axis tilted from the floor by its taper:
      // the flat axis tilted up and down joins the guesses.
      const Eigen::Vector3d side = up.cross(flat.normalized());
      for (double tilt : {-o.tilt_deg, o.tilt_deg})
        candidates.push_back(Eigen::AngleAxisd(tilt * M_PI / 180, side) * flat.normalized());
    }
  }
  if (c.normals.size() > 10) {
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const auto& n : c.normals) S += n * n.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
    for (int k = 0; k < 3; ++k) candidates.push_back(es.eigenvectors().col(k));
  }
  // Each axis both ways, unless the part is the same end for end (then the flip is the same pose).
  std::vector<Eigen::Vector3d> distinct;
  const std::vector<double> signs = model.end_symmetric ? std::vector<double>{1.0} : std::vector<double>{1.0, -1.0};
  for (const auto& cand : candidates) {
    for (double sign : signs) {
      const Eigen::Vector3d a = sign * cand.normalized();
      bool dup = false;
      for (const auto& d : distinct) {
        const double cos = model.end_symmetric ? std::abs(a.dot(d)) : a.dot(d);
        dup = dup || cos > std::cos((o.up ? 5 : 15) * M_PI / 180);
      }
      if (!dup) distinct.push_back(a);
    }
  }
  std::vector<Eigen::Matrix3d> rotations;
  for (const auto& a : distinct) rotations.push_back(rotationTaking(Eigen::Vector3d::UnitZ(), a));
  return rotations;
}

// Any other part: the frames that take the model's principal axes onto the cluster's.
std::vector<Eigen::Matrix3d> frameHypotheses(const ClusterShape& c, const PartModel& model) {
  if (!(c.spread[1] > 0.6 * c.spread[0])) return frameAmbiguities(c.axes, model.principal_axes);
  // The two largest spreads are alike (a square face seen alone): PCA leaves the in-plane axes to
  // chance. The outline's minimum-area rectangle fixes them, as the bit placer's Canny +
  // minimum-area rectangle does in 2D; the model's own axes are its faces' normals.
  const Eigen::Vector3d n = c.axes.col(2), u = c.axes.col(0), v = n.cross(u);
  std::vector<cv::Point2f> flat;
  flat.reserve(c.points.size());
  for (const auto& p : c.points) {
    const Eigen::Vector3d d = p - c.centroid;
    flat.emplace_back(static_cast<float>(d.dot(u)), static_cast<float>(d.dot(v)));
  }
  const double a = cv::minAreaRect(flat).angle * M_PI / 180.0;
  Eigen::Matrix3d F;
  F.col(0) = std::cos(a) * u + std::sin(a) * v;
  F.col(2) = n;
  F.col(1) = n.cross(F.col(0));
  return frameAmbiguities(F, Eigen::Matrix3d::Identity());
}

struct Hyp {
  Pose pose;
  Score score;
};

// A coarse hypothesis before the up direction is looked at: a rotation placed so that its visible
// side's centroid meets the cluster's, then a short loose ICP, scored on the subsample. It depends
// only on the rotation, the cluster's subsample (and the distance it is scored at) and the coarse
// pairing distance, so tries of one cluster that share a rotation share it.
struct Coarse {
  Eigen::Matrix3d rotation;
  Pose placed;
  Hyp refined;
};

Coarse coarseFrom(const Eigen::Matrix3d& R, const Eigen::Vector3d& centroid, const ClusterData& quick, const PartModel& model,
                  const RegistrationOptions& o) {
  Pose p = Pose::Identity();
  p.linear() = R;
  p.translation() = centroid - R * model.centroid;
  for (int k = 0; k < 2; ++k) {  // the visible side depends on the position: iterate twice
    // (all the points: the sparse copy shifts a lying cone's centroid)
    const auto vc = visibleCentroid(*model.points, p, kPlacementZBufferCellMm);
    if (!vc) break;
    p.translation() += centroid - *vc;
  }
  bool conv = false;
  const Pose refined = refine(quick, model, p, {o.coarse_correspondence_mm}, 10, Metric::kPointToPoint, &conv);
  return {R, p, {refined, scorePose(quick, model, refined, true)}};
}

// The coarse hypotheses of the rotations, reusing those already in memo (and adding the new).
std::vector<Hyp> coarseHypotheses(const std::vector<Eigen::Matrix3d>& rotations, const Eigen::Vector3d& centroid,
                                  const ClusterData& quick, const PartModel& model, const RegistrationOptions& o,
                                  std::vector<Coarse>& memo) {
  std::vector<Hyp> hyps;
  for (const auto& R : rotations) {
    auto c = std::find_if(memo.begin(), memo.end(), [&](const Coarse& m) { return m.rotation == R; });
    if (c == memo.end()) c = memo.insert(memo.end(), coarseFrom(R, centroid, quick, model, o));
    hyps.push_back(c->refined);
    // A standing guess that the loose ICP tips over also stays as placed, so that the standing
    // guesses of addStandingGuesses start from it.
    if (o.up && standing(c->placed, o.up->normalized()) && !standing(c->refined.pose, o.up->normalized()))
      hyps.push_back({c->placed, scorePose(quick, model, c->placed, true)});
  }
  return hyps;
}

// A standing rotationally symmetric part, the up direction known. Its flank is seen at grazing
// incidence: along its axis only its top holds the pose, and a placement a little off slides to
// a false minimum (a tower bobbin's taper barely resists). Each standing guess also starts slid
// up and down by a sixth and a third of the part's radius, and the best coarse score stays. With
// the floor known, the best standing guess each way up also starts resting on it, and is put back
// on it after its coarse ICP (which slides it along the flank): a part rests on something, most
// often the floor, and its top alone cannot say how tall the part below it is.
void addStandingGuesses(std::vector<Hyp>& hyps, const ClusterData& quick, const PartModel& model,
                        const RegistrationOptions& o) {
  const double d = model.radius_mm / 6;
  for (auto& h : hyps) {
    if (!standing(h.pose, o.up->normalized())) continue;
    const Pose start = h.pose;
    for (double slide : {-2 * d, -d, d, 2 * d}) {
      Pose q = start;
      q.translation() += slide * start.linear().col(2);
      bool conv = false;
      q = refine(quick, model, q, {o.coarse_correspondence_mm}, 10, Metric::kPointToPoint, &conv);
      const Score sc = scorePose(quick, model, q, true);
      if (better(sc, h.score)) h = {q, sc};
    }
  }
  if (!o.floor) return;
  const Eigen::Vector3d floor_up = o.floor->head<3>().normalized();
  const auto onFloor = [&](Pose p) {
    const double along = p.linear().col(2).dot(floor_up);
    p.translation() += sinksMm(model, o, p) / along * p.linear().col(2);
    return p;
  };
  std::vector<Hyp> resting;
  for (int way : {1, -1}) {
    const Hyp* best = nullptr;
    for (const auto& h : hyps)
      if (standing(h.pose, floor_up, way) && (!best || better(h.score, best->score))) best = &h;
    if (!best) continue;
    bool conv = false;
    Pose q = refine(quick, model, onFloor(best->pose), {o.coarse_correspondence_mm}, 10, Metric::kPointToPoint, &conv);
    if (!standing(q, floor_up)) continue;
    q = onFloor(q);
    resting.push_back({q, scorePose(quick, model, q, true)});
  }
  hyps.insert(hyps.end(), resting.begin(), resting.end());
}

// The fine stages on the best coarse hypotheses, sorted best first: up to kRefined of those close
// to the best (a lying tower and its end-for-end flip score alike until the fine stages; a guess
// far behind on the coarse score mostly refines to a wrong pose that scores). An end-symmetric
// part's result is also tried turned end for end, which pairs its points with other samples.
void refineBest(const std::vector<Hyp>& hyps, const ClusterData& source, const PartModel& model,
                const RegistrationOptions& o, RegistrationResult& r) {
  const size_t kRefined = o.up ? 5 : 3;  // the second try has more guesses
  const double within = o.up ? 0.2 : 0.15;
  size_t refine_count = 1;
  while (refine_count < std::min(kRefined, hyps.size()) &&
         quality(hyps[refine_count].score) >= quality(hyps[0].score) - within)
    ++refine_count;
  Score best_score;
  bool kept = false;
  for (size_t i = 0; i < std::min(refine_count, hyps.size()); ++i) {
    const auto f = fineStage(source, model, hyps[i].pose, o);
    if (!f) continue;
    if (!kept || better(f->score, best_score)) {
      kept = true;
      best_score = f->score;
      r.camera_T_part = f->pose;
      r.converged = f->converged;
    }
  }
  if (kept && model.end_symmetric) {
    const std::optional<Contact> contact = Contact::of(o);
    bool conv = false;
    const Pose p = refine(source, model, r.camera_T_part * endForEnd(model.centroid), {o.max_correspondence_mm / 2}, o.iterations,
                          Metric::kPointToPoint, &conv, o.accelerate, contact ? &*contact : nullptr);
    const Score s = scorePose(source, model, p, false);
    if (conv && sinksMm(model, o, p) <= o.floor_tolerance_mm && better(s, best_score)) {
      best_score = s;
      r.camera_T_part = p;
    }
  }
  r.fitness = best_score.fitness;
  r.rmse_mm = best_score.rmse;
  r.coverage = best_score.coverage;
}

}  // namespace

// What one cluster's tries share: its subsamples and shape, built on the first try, and the coarse
// hypotheses placed so far (for the pairing distance they were refined at).
struct ClusterRegistration::Shared {
  ClusterData source, quick;
  ClusterShape shape;
  double inlier_mm;
  int max_source_points;
  std::shared_ptr<const SupportCells> scene_support;
  double coarse_correspondence_mm;
  std::vector<Coarse> coarse;
  Shared(const Cloud& cluster, const RegistrationOptions& o)
      : source(sourceOf(cluster, o)),
        quick(quickOf(cluster), o.inlier_mm * 2),  // quick ranks at twice the distance, on its own points
        shape(shapeOf(cluster)),
        inlier_mm(o.inlier_mm),
        max_source_points(o.max_source_points),
        scene_support(o.scene_support),
        coarse_correspondence_mm(o.coarse_correspondence_mm) {}
  bool builtFor(const RegistrationOptions& o) const {
    return inlier_mm == o.inlier_mm && max_source_points == o.max_source_points && scene_support == o.scene_support &&
           coarse_correspondence_mm == o.coarse_correspondence_mm;
  }
  // A subsample of the cluster drives ICP; every point scores.
  static Cloud::Ptr quickOf(const Cloud& cluster) {
    Cloud::Ptr quick(new Cloud);
    const size_t step = std::max<size_t>(1, cluster.size() / 150);
    for (size_t i = 0; i < cluster.size(); i += step) quick->push_back(cluster.points[i]);
    return quick;
  }
};

ClusterRegistration::ClusterRegistration(const Cloud& cluster, const PartModel& model) : cluster_(cluster), model_(model) {}
ClusterRegistration::~ClusterRegistration() = default;

RegistrationResult ClusterRegistration::run(const RegistrationOptions& o) {
  const auto t0 = Clock::now();
  if (!shared_ || !shared_->builtFor(o)) shared_ = std::make_unique<Shared>(cluster_, o);
  const PartModel& model = model_;
  const ClusterData& source = shared_->source;
  const ClusterData& quick = shared_->quick;
  const ClusterShape& shape = shared_->shape;
  RegistrationResult r;
  const bool symmetric = model.symmetry == Symmetry::kRotationalZ;
  const auto rotations = symmetric ? axisHypotheses(shape, model, o) : frameHypotheses(shape, model);
  std::vector<Hyp> hyps = coarseHypotheses(rotations, shape.centroid, quick, model, o, shared_->coarse);
  r.hypotheses = static_cast<int>(hyps.size());
  const auto by_score = [](const Hyp& a, const Hyp& b) { return better(a.score, b.score); };
  std::sort(hyps.begin(), hyps.end(), by_score);
  if (symmetric && o.up) {
    addStandingGuesses(hyps, quick, model, o);
    std::sort(hyps.begin(), hyps.end(), by_score);
  }
  if (hyps.empty() || quality(hyps[0].score) < o.min_coarse_quality) {
    r.elapsed_ms = msSince(t0);
    return r;  // not converged, fitness 0: unexplained
  }
  refineBest(hyps, source, model, o, r);
  if (symmetric) r.camera_T_part = canonicalSpin(r.camera_T_part);
  r.elapsed_ms = msSince(t0);
  return r;
}

RegistrationResult registerCluster(const Cloud& cluster, const PartModel& model, const RegistrationOptions& o) {
  return ClusterRegistration(cluster, model).run(o);
}

}  // namespace picker::perception
