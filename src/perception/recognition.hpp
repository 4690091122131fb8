#pragma once
// Recognition by the yarn-bobbin cell's method: PCA coarse alignment per cluster, with the
// ambiguities of the principal axes enumerated and scored, then ICP against the side of the
// model the camera can see (ICP against the whole model pulls the pose towards the camera).
// Grasp selection: configured grasps, spun about a symmetric part's axis, checked against the
// scene cloud with a finger model and against the approach cone.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "core/config.hpp"
#include "core/mesh.hpp"
#include "perception/cloud_stages.hpp"
#include "perception/face_fit.hpp"
#include "perception/perception.hpp"

namespace picker::perception {

// The model point nearest to any position near the model, precomputed on a grid in the part
// frame: ICP's correspondence search and scoring become lookups instead of kd-tree searches.
struct NearestPointGrid {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();  // centre of cell (0, 0, 0)
  float cell_mm = 2.0f;
  Eigen::Vector3i size = Eigen::Vector3i::Zero();
  float margin_mm = 0;
  std::vector<Eigen::Vector3f> points;
  std::vector<int32_t> nearest;  // per cell: index into points, -1 beyond the margin
  static constexpr size_t kNeighbours = 12;
  std::vector<std::array<int32_t, kNeighbours>> neighbours;  // each point's nearest samples, -1 padded
  // Index of the model point nearest to q (the cell's candidate, with precise also its 26
  // neighbours', then a descent over the samples' neighbours), or -1 when q is outside the grid
  // or farther than the margin from the model. Without precise, about one lookup in a thousand
  // near the surface returns a sample up to a couple of millimetres farther than the nearest.
  int lookup(const Eigen::Vector3f& q, bool precise = true) const;
};
NearestPointGrid buildNearestPointGrid(const Cloud& points, double cell_mm, double margin_mm);

// Whether any point lies within a fixed radius of a position: the points sorted into cubic cells
// at least the radius wide, so only the 27 cells around the position can hold one. Hypothesis
// scoring asks this for every visible model sample, grasp selection for every sample of a finger
// (a kd-tree's search answered the same at several times the cost).
class SupportCells {
 public:
  template <typename PointT>
  SupportCells(const pcl::PointCloud<PointT>& cloud, double radius_mm) : radius_(radius_mm) {
    // Points without data (an organized cloud's NaNs) are no support.
    std::vector<Eigen::Vector3f> points;
    points.reserve(cloud.size());
    for (const auto& p : cloud.points)
      if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) points.push_back(p.getVector3fMap());
    if (points.empty()) return;
    Eigen::Vector3f lo = points[0], hi = lo;
    for (const auto& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    // At least the radius wide (never under it after rounding), and few enough for any scene.
    constexpr double kMaxCells = 4e6;
    const Eigen::Vector3d extent = (hi - lo).cast<double>() + Eigen::Vector3d::Constant(2 * radius_mm);
    cell_ = static_cast<float>(std::max(radius_mm * 1.001, std::cbrt(extent.prod() / kMaxCells)));
    // Two cells of margin: the points' cells are [2, size - 3], positions within the radius of one
    // fall in [1, size - 2], and their neighbouring cells stay inside the grid.
    origin_ = lo - Eigen::Vector3f::Constant(2 * cell_);
    size_ = (((hi - origin_) / cell_).array().floor().cast<int>() + 3).matrix();
    start_.assign(static_cast<size_t>(size_.prod()) + 1, 0);
    std::vector<size_t> cell_of(points.size());
    for (size_t i = 0; i < points.size(); ++i) ++start_[(cell_of[i] = cellIndex(cellOf(points[i]))) + 1];
    for (size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    xyz_.resize(points.size());
    std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < points.size(); ++i) xyz_[fill[cell_of[i]]++] = points[i];
  }
  bool anyWithin(const Eigen::Vector3f& q) const {
    if (xyz_.empty()) return false;
    const Eigen::Array3f g = ((q - origin_) / cell_).array().floor();
    // Outside [1, size - 2]: beyond every point's reach (or not a position at all).
    if (!((g >= 1.0f).all() && (g < (size_.array() - 1).cast<float>()).all())) return false;
    const Eigen::Vector3i c = g.cast<int>().matrix();
    const double r2 = radius_ * radius_;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const size_t cell = cellIndex(c + Eigen::Vector3i(dx, dy, dz));
          for (uint32_t i = start_[cell]; i < start_[cell + 1]; ++i) {
            const Eigen::Vector3f d = xyz_[i] - q;
            const float d2 = d.x() * d.x() + d.y() * d.y() + d.z() * d.z();
            if (d2 <= r2) return true;
          }
        }
    return false;
  }

 private:
  Eigen::Vector3i cellOf(const Eigen::Vector3f& p) const { return ((p - origin_) / cell_).array().floor().cast<int>(); }
  size_t cellIndex(const Eigen::Vector3i& c) const {
    return (static_cast<size_t>(c.z()) * static_cast<size_t>(size_.y()) + static_cast<size_t>(c.y())) *
               static_cast<size_t>(size_.x()) +
           static_cast<size_t>(c.x());
  }
  double radius_;
  float cell_ = 1;
  Eigen::Vector3f origin_ = Eigen::Vector3f::Zero();
  Eigen::Vector3i size_ = Eigen::Vector3i::Zero();
  std::vector<uint32_t> start_;  // per cell, the first of its points in xyz_ (one more entry at the end)
  std::vector<Eigen::Vector3f> xyz_;
};

// Coverage's scene-support radius at a scoring inlier distance.
double supportRadiusMm(double inlier_mm);

// Guesses are placed so that the visible side's centroid meets the cluster's: that visible side is
// worked out from the 3 mm samples through z-buffer cells this wide, so that every cell of a
// surface facing the camera holds a sample and the far side cannot show through (3 mm cells placed
// tower bobbins worse; the cheese bobbin and the cube came out the same).
inline constexpr double kPlacementZBufferCellMm = 4.0;

// Contact with the floor (RegistrationOptions::contact_mm): the samples within kContactBandMm of
// the lowest pair with the floor, at most kContactPairs of them (a prior against the cluster's
// 400 points, which still outweigh it).
inline constexpr double kContactBandMm = 0.5;
inline constexpr size_t kContactPairs = 40;

// A part model sampled once at start-up: points and outward normals in the part frame.
struct PartModel {
  std::string name;
  Cloud::Ptr points;
  Symmetry symmetry = Symmetry::kNone;
  // Rotationally symmetric and the same turned end for end (a cylinder, not a cone): found when
  // the model is built; registration then tries each axis guess one way only.
  bool end_symmetric = false;
  Eigen::Matrix3d principal_axes = Eigen::Matrix3d::Identity();  // columns, largest variance first
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double radius_mm = 0;  // farthest point from the centroid
  std::vector<GraspConfig> grasps;
  std::shared_ptr<const NearestPointGrid> grid;  // correspondences and scoring, built once
  Cloud::Ptr sparse;  // the points on a 6 mm grid: visible-side estimates while hypotheses are scored
  // The surface sampled twice as densely, when built from a mesh: ICP's tight final stage pairs
  // with it (else with points).
  Cloud::Ptr dense;
  std::shared_ptr<const NearestPointGrid> dense_grid;
  // Flat convex faces of the mesh (a block's sides): the face fit's outlines. None from a cloud.
  std::vector<ModelFace> faces;
};

Expected<PartModel> buildPartModel(const PartConfig& part, double spacing_mm);
PartModel modelFromCloud(const std::string& name, Cloud::Ptr points, Symmetry symmetry);

struct RegistrationOptions {
  double coarse_correspondence_mm = 30.0;
  double max_correspondence_mm = 8.0;
  int iterations = 40;
  double inlier_mm = 3.0;  // fitness and RMSE are computed at this distance
  bool point_to_plane = false;  // the final stage: point-to-plane (Levenberg-Marquardt)
  int max_source_points = 400;
  // The floor's normal towards the camera, when given: a symmetric part in a bin mostly stands on
  // an end (axis along it) or lies on its side (axis in the floor plane); both join the guesses.
  // The pipeline gives it only on a second try, for clusters the first could not explain.
  std::optional<Eigen::Vector3d> up;
  double tilt_deg = 9.0;  // with up: the lying axis tilted by about a tower bobbin's taper
  // The supporting plane (camera frame, n.p + d > 0 towards the camera), when known: a pose that
  // sinks the part more than floor_tolerance_mm into it cannot be, and is not kept (a lying tower
  // bobbin turned end for end matches its upper side but puts its wide end through the floor).
  std::optional<Eigen::Vector4d> floor;
  double floor_tolerance_mm = 5.0;
  // With the floor: a pose whose lowest point comes less than this above it (or sinks into it)
  // in the tight stage rests on it: its lowest samples then pair with the floor, so that a slide
  // the seen points leave free (a lying tower along its upper flank) is held by the contact.
  // It holds a lying tower bobbin's position better. 0: no contact.
  double contact_mm = 3.0;
  // Coarse hypotheses are scored at twice inlier_mm: when the best one's quality (fitness times
  // half of one plus coverage) is below this, no fine stage runs and the cluster is not explained.
  // 0 refines whatever the coarse stage found.
  double min_coarse_quality = 0.0;
  // The tight stage of a rotationally symmetric part takes the rest of a run of shrinking steps
  // along the same way at once (off: plain ICP, for comparison).
  bool accelerate = true;
  // Coverage asks for scene points near the visible side of a pose: from these cells when given
  // (the whole scene above the floor, built once per frame at supportRadiusMm of inlier_mm), else
  // from the cluster's own points. A standing tower's flank seen at 70-78 deg comes apart into
  // rows of points too far apart to join its cluster; they are still there in the scene.
  std::shared_ptr<const SupportCells> scene_support;
};

// How well a pose explains a cluster, 0 to 1: the share of the cluster's points on the model,
// discounted by up to half for the share of the model's visible side the scene does not support.
// Ranks hypotheses, and is a found part's score.
inline double poseQuality(double fitness, double coverage) { return fitness * (0.5 + 0.5 * coverage); }

struct RegistrationResult : StageTime {
  Pose camera_T_part = Pose::Identity();
  double fitness = 0;   // cluster points explained by the model
  double coverage = 0;  // visible model points with scene support
  double rmse_mm = 0;
  bool converged = false;
  int hypotheses = 0;
};

// 6. ICP of source onto target (point-to-point as in the papers, point-to-plane as option: the
// target then needs normals). The transform maps source points onto the target.
struct IcpOptions {
  double max_correspondence = 8.0;  // in the clouds' unit
  int iterations = 40;
  bool point_to_plane = false;
  double inlier = 3.0;  // fitness and RMSE are computed at this distance
};
struct IcpResult : StageTime {
  Eigen::Matrix4d target_T_source = Eigen::Matrix4d::Identity();
  bool converged = false;
  double fitness = 0, rmse = 0;
};
IcpResult icp(const Cloud& source, const Cloud& target, const IcpOptions& o);

// Model points whose normals face a camera at the origin.
Cloud::Ptr visibleSide(const PartModel& model, const Pose& camera_T_part);
// A z-buffer cell must hold a sample of any camera-facing surface: about 1.5 times the spacing.
Cloud::Ptr visibleSide(const Cloud& model_points, const Pose& camera_T_part, double zbuffer_cell_mm);

// A rotationally symmetric part's pose with the spin about its axis fixed: the part x axis as
// close as possible to the camera's x (deterministic; the spin itself is unobservable).
Pose canonicalSpin(const Pose& camera_T_part);

RegistrationResult registerCluster(const Cloud& cluster, const PartModel& model, const RegistrationOptions& o);
// One cluster registered with several options in turn (a first try, then a second with more
// guesses): what depends only on the cluster (its subsamples, its shape) is built once, and a
// coarse hypothesis that tries share (the same rotation) is placed and refined once. Each run
// returns what registerCluster returns for its options. Holds references to both arguments.
class ClusterRegistration {
 public:
  ClusterRegistration(const Cloud& cluster, const PartModel& model);
  ClusterRegistration(Cloud&&, const PartModel&) = delete;  // it would outlive the cluster
  ClusterRegistration(const ClusterRegistration&) = delete;
  ClusterRegistration& operator=(const ClusterRegistration&) = delete;
  ~ClusterRegistration();
  RegistrationResult run(const RegistrationOptions& o);

 private:
  struct Shared;
  const Cloud& cluster_;
  const PartModel& model_;
  std::unique_ptr<Shared> shared_;
};
// Each start refined on the cluster by registerCluster's fine stage and scored as it scores: the
// alternatives to a found pose (slid along its axis) on the same figures. A start refined through
// the floor comes back unconverged with fitness 0.
std::vector<RegistrationResult> refineOnCluster(const Cloud& cluster, const PartModel& model, const std::vector<Pose>& starts,
                                                const RegistrationOptions& o);

struct GraspOptions {
  GripperKind kind = GripperKind::kParallel;  // the part's grasps for this kind are tried (and see `mandrel`)
  double approach_cone_deg = 35.0;
  double approach_mm = 100.0;
  double stroke_mm = 140.0;
  double finger_length_mm = 70.0;
  double finger_width_mm = 20.0;
  double finger_thickness_mm = 10.0;
  double clearance_mm = 3.0;  // scene points this close to a finger (or the suction tool) count as a collision
  // kind suction: the pad and the tool above it (GripperConfig). The pad seals where the scene
  // shows the part's surface under at least min_seal of it, within seal_depth_mm of the pad.
  double pad_diameter_mm = 40.0;
  double tool_length_mm = 150.0;
  double seal_depth_mm = 6.0;
  double min_seal = 0.8;
  // kind suction: the tool carries a mandrel (GripperConfig::mandrel_diameter_mm), so the part's
  // mandrel grasps are tried too. The bore it enters is the part's own, which registration placed:
  // only the tool above the bore's mouth is checked against the scene. Whether the mandrel fits
  // the bore is the recipe's to say (a grasp names no bore size).
  bool mandrel = false;
  GraspOrder order = GraspOrder::kTopmost;
  // Optional bin, camera frame: fingers must stay inside its inner walls and above its floor.
  std::optional<Pose> camera_T_bin;
  Eigen::Vector2d bin_inner_mm{0, 0};
  int spins = 24;  // trial spins about a symmetric part's axis
  // The tool's orientation the robot comes from (camera frame). Of trials that approach equally
  // steeply, the one nearest it in rotation is tried first; a parallel gripper's grasp is also
  // taken turned half a turn about its approach (the jaws are alike) when that turns the wrist less.
  std::optional<Eigen::Matrix3d> camera_R_tool;
  // A part more of whose camera-facing side than this something else hides is not grasped: it lies
  // under another (PerceivedPart::covered). 1: every part.
  double max_covered = 1.0;
};

struct GraspResult : StageTime {
  std::vector<GraspCandidate> grasps;
  int rejected_covered = 0;  // parts not tried: something lies on them
  int rejected_collision = 0, rejected_cone = 0;
};

// Grasps on every object, ordered: topmost (nearest to the camera along base z) or most visible,
// and those on a part whose outline disagrees (PerceivedPart::outline_disagrees) after all others.
GraspResult selectGrasps(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                         const Pose& base_T_camera, const GraspOptions& o);

// Pushing a part over where none can be grasped (PushConfig): the tool, a cylinder pointing down,
// comes down beside the part with its tip below the part's top, and pushes it the way it leans
// (one standing upright: towards the bin's middle first).
struct PushOptions {
  double tool_radius_mm = 20.0;   // GripperConfig::toolRadiusMm
  double tool_length_mm = 150.0;  // from the tip back: the tool must find room for this much
  double approach_mm = 100.0;     // the tool comes down from this far above where the push starts
  double below_top_mm = 30.0;
  double distance_mm = 100.0;
  // Scene points this near the tool where it comes down (or the bin's walls) forbid the push; the
  // tool starts twice this far from the part.
  double clearance_mm = 5.0;
  double max_covered = 1.0;  // GraspOptions::max_covered: a part under another is not pushed
  std::optional<Pose> camera_T_bin;  // the tool stays inside the bin's inner walls, above its floor
  Eigen::Vector2d bin_inner_mm{0, 0};
  Eigen::Matrix3d base_R_tool = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // z down
  int directions = 8;  // tried about the part, the likeliest first
};

// At most one push per object, topmost part first, parts whose outline disagrees last.
std::vector<PushCandidate> planPushes(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                                      const Pose& base_T_camera, const PushOptions& o);

}  // namespace picker::perception
