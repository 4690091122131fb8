#include "perception/cluster_recognition.hpp"

#include <pcl/common/centroid.h>

#include <algorithm>
#include <chrono>

#include "core/log.hpp"
#include "perception/cluster_split.hpp"
#include "perception/two_threads.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

// How far from its nearest cluster a group of a rotational part's flank points may lie and still
// join it (see the clustering below).
constexpr double kFlankAttachMm = 10.0;
// A cluster no pose explains may be parts touching (cubes side by side, towers flank to flank):
// it is split and each piece tried, down to kSplits levels. A piece holds some of its neighbour's
// points, and a pose between two parts can explain most of them: a piece's part must explain
// kSplitFitness more of its points than a whole cluster's.
constexpr int kSplits = 2;
constexpr double kSplitFitness = 0.1;
// A cluster whose best coarse guess scores under this is hardly ever explained after the fine
// stage, so none runs: the detections stay the same and the fine stage's time is saved.
constexpr double kMinCoarseQuality = 0.6;

struct Registered {
  Cloud::Ptr cluster;
  RegistrationResult reg;
  bool accepted = false;
};

void logCluster(const Registered& r) {
  if (!log::enabled(log::Level::kDebug)) return;  // a centroid and a line per cluster, only when they are read
  Eigen::Vector4f cc;
  pcl::compute3DCentroid(*r.cluster, cc);
  log::debug("perception", "cluster of " + std::to_string(r.cluster->size()) + " points at (" +
                               std::to_string(static_cast<int>(cc.x())) + ", " + std::to_string(static_cast<int>(cc.y())) +
                               ", " + std::to_string(static_cast<int>(cc.z())) + ") mm: fitness " +
                               std::to_string(r.reg.fitness) + ", coverage " + std::to_string(r.reg.coverage) + ", rmse " +
                               std::to_string(r.reg.rmse_mm) + " mm, converged " + std::to_string(r.reg.converged) + ", " +
                               std::to_string(r.reg.hypotheses) + " hypotheses, " +
                               std::to_string(static_cast<int>(r.reg.elapsed_ms)) + " ms");
}

class ClusterRecognizer {
 public:
  ClusterRecognizer(const SceneView& scene, const PartModel& model, const PipelineOptions& options, PerceptionResult& result)
      : scene_(scene), model_(model), options_(options), po_(options.perception), result_(result) {}

  ClusterRecognition run() {
    ClusterRecognition out;
    out.clusters = cluster();
    const auto tr = Clock::now();  // registration's time includes the scene's cells
    prepareRegistration();
    size_t found = recognize(out.clusters);
    explainAway(out.clusters, found);
    result_.timing_ms["registration"] = msSince(tr);
    out.object_clusters = std::move(object_clusters_);
    out.registration = ro_;
    return out;
  }

 private:
  std::vector<Cloud::Ptr> cluster();
  void prepareRegistration();
  RegistrationResult registerOne(const Cloud& c) const;
  void registerOrSplit(Cloud::Ptr c, int depth, std::vector<Registered>& out) const;
  bool splitSideBySide(const Cloud::Ptr& c, int depth, double area_mm2, int min_parts, std::vector<Registered>& out) const;
  bool lyingOnTheFloor(const Cloud& c) const;
  void reassignAndRefine(const Cloud& cluster, std::vector<Registered>& parts) const;
  size_t recognize(const std::vector<Cloud::Ptr>& round_clusters);
  void explainAway(const std::vector<Cloud::Ptr>& clusters, size_t found);
  bool acceptable(const RegistrationResult& r) const { return acceptablePose(po_, r); }

  const SceneView& scene_;
  const PartModel& model_;
  const PipelineOptions& options_;
  const PerceptionConfig& po_;
  PerceptionResult& result_;
  ClusterOptions cl_;
  RegistrationOptions ro_, retry_;
  size_t min_half_ = 0;
  double block_face_mm2_ = 0;  // a block (a part with flat faces and no axis) is counted by its largest face's area
  // A rotational part lying on the floor is counted by its outline seen across its axis, and lies
  // no higher than its widest diameter.
  double lying_area_mm2_ = 0, lying_height_mm_ = 0;
  SurfaceLabels surfaces_;
  Eigen::Vector3f up_ = Eigen::Vector3f::UnitZ();
  std::vector<Cloud::Ptr> object_clusters_;  // per found part: the cluster it was registered on
};

std::vector<Cloud::Ptr> ClusterRecognizer::cluster() {
  cl_.tolerance_mm = po_.cluster_tolerance_mm;
  cl_.min_points = po_.min_cluster_points;
  // A bobbin's flank seen at 70-80 deg comes as rows of points about 7 mm apart, which the 6 mm
  // clustering leaves as groups too small to keep; they hold its radius, and so a tapered part's
  // place along its axis. They join the nearest cluster within 10 mm. Not for the cube: its
  // position came out a little better, but stacked bins gave more false positives (at 7 or 8 mm
  // too).
  if (model_.symmetry == Symmetry::kRotationalZ) cl_.attach_mm = kFlankAttachMm;
  ClusterResult clusters;
  if (po_.segmentation == Segmentation::kRegionGrowing) {
    RegionGrowingOptions rg;
    rg.smoothness_deg = po_.smoothness_deg;
    rg.max_curvature = po_.max_curvature;
    rg.min_points = po_.min_cluster_points;
    clusters = regionGrowingClusters(*scene_.above, rg);
  } else {
    clusters = scene_.above_image ? organizedClusters(*scene_.above_image, cl_) : euclideanClusters(*scene_.above, cl_);
  }
  result_.timing_ms["clustering"] = clusters.elapsed_ms;
  if (scene_.above_image) {
    // Outliers per cluster (image clusters first through the voxel grid), a cluster per core.
    const auto tf = Clock::now();
    onTwoThreads(clusters.clusters.size(), [&](size_t i) {
      auto& c = clusters.clusters[i];
      c = voxelDownsample(*c, {po_.voxel_mm}).cloud;
      c = removeOutliers(*c, {}).cloud;
    });
    std::erase_if(clusters.clusters, [&](const Cloud::Ptr& c) { return static_cast<int>(c->size()) < po_.min_cluster_points; });
    result_.timing_ms["outliers"] = msSince(tf);
  }
  log::debug("perception", std::to_string(scene_.frame->size()) + " points in the frame, " +
                               std::to_string(scene_.region_points) + " in the region after the voxel grid, " +
                               std::to_string(scene_.above->size()) + " above the floor after outlier removal, " +
                               std::to_string(clusters.clusters.size()) + " clusters");
  return std::move(clusters.clusters);
}

void ClusterRecognizer::prepareRegistration() {
  ro_.max_correspondence_mm = po_.icp_max_correspondence_mm;
  ro_.iterations = po_.icp_iterations;
  ro_.point_to_plane = po_.icp_metric == IcpMetric::kPointToPlane;
  ro_.inlier_mm = std::max(2.0, po_.voxel_mm);
  ro_.floor = scene_.floor;
  ro_.contact_mm = po_.floor_contact_mm;
  ro_.min_coarse_quality = kMinCoarseQuality;
  // Coverage from the whole scene, not the cluster alone: it finds more tower bobbins, separated
  // and stacked, with or without the standing guesses on the floor.
  ro_.scene_support = std::make_shared<const SupportCells>(*scene_.above, supportRadiusMm(ro_.inlier_mm));
  // A cluster the first pass cannot explain gets a second, with the floor's axis guesses added
  // (they help a standing or lying part that PCA misreads, and cost the others nothing).
  retry_ = ro_;
  retry_.up = scene_.floor.head<3>().normalized();
  min_half_ = static_cast<size_t>(3 * po_.min_cluster_points);
  if (model_.symmetry == Symmetry::kNone && options_.split_blocks)
    for (const auto& f : model_.faces) block_face_mm2_ = std::max(block_face_mm2_, f.area_mm2);
  if (model_.symmetry == Symmetry::kRotationalZ && options_.split_lying && model_.points) {
    for (const auto& q : model_.points->points)
      lying_height_mm_ = std::max(lying_height_mm_, 2.0 * std::hypot(static_cast<double>(q.x), static_cast<double>(q.y)));
    // Seen along the part's y: the outline across its axis, counted in 1 mm2 "faces".
    lying_area_mm2_ = partsSideBySide(*model_.points, Eigen::Vector3f::UnitY(), 1.0, options_.block_count_cell_mm);
  }
  if (block_face_mm2_ > 0 && scene_.organized && scene_.rays) {
    surfaces_ = smoothSurfaces(*scene_.frame, scene_.floor, po_.above_plane_mm, options_.surface_jump_mm);
    result_.timing_ms["surfaces"] = surfaces_.elapsed_ms;
  }
  up_ = scene_.floor.head<3>().normalized().cast<float>();
}

RegistrationResult ClusterRecognizer::registerOne(const Cloud& c) const {
  ClusterRegistration registration(c, model_);
  RegistrationResult reg = registration.run(ro_);
  if (!acceptable(reg) && model_.symmetry == Symmetry::kRotationalZ) {
    auto second = registration.run(retry_);
    if (acceptable(second)) reg = second;
  }
  return reg;
}

void ClusterRecognizer::registerOrSplit(Cloud::Ptr c, int depth, std::vector<Registered>& out) const {
  RegistrationResult reg = registerOne(*c);
  const bool accepted = acceptable(reg) && (depth == 0 || reg.fitness >= po_.min_fitness + kSplitFitness);
  if (accepted || depth >= kSplits || c->size() < 2 * min_half_) {
    out.push_back({c, reg, accepted});
    return;
  }
  if (depth == 0 && block_face_mm2_ > 0 && splitSideBySide(c, depth, block_face_mm2_, 2, out)) return;
  if (depth == 0) {
    // First at its necks, where touching parts join: a cut along its longest extent puts some of
    // each part in both halves, and a pose between them can pass (tower bobbins, 20 stacked bins:
    // 3 false positives so, none at the necks).
    NeckOptions no;
    no.tolerance_mm = po_.cluster_tolerance_mm;
    const auto pieces = splitAtNecks(*c, no);
    if (std::count_if(pieces.begin(), pieces.end(), [&](const Cloud::Ptr& p) { return p->size() >= min_half_; }) >= 2) {
      for (const auto& p : pieces)
        if (p->size() >= static_cast<size_t>(po_.min_cluster_points)) registerOrSplit(p, depth + 1, out);
      return;
    }
    // Rotational parts lying side by side in one layer: two are what the halves below part.
    if (lying_area_mm2_ > 0 && lyingOnTheFloor(*c) && splitSideBySide(c, depth, lying_area_mm2_, 3, out)) return;
  }
  const auto halves = splitInto(*c, 2);
  const Cloud::Ptr a = halves[0], b = halves[1];
  if (a->size() < min_half_ || b->size() < min_half_) {
    out.push_back({c, reg, false});
    return;
  }
  registerOrSplit(a, depth + 1, out);
  registerOrSplit(b, depth + 1, out);
}

// Whether the cluster lies no higher above the floor than a rotational part lying on it.
bool ClusterRecognizer::lyingOnTheFloor(const Cloud& c) const {
  const Eigen::Vector4d& f = scene_.floor;
  const double norm = f.head<3>().norm(), top = lying_height_mm_ + po_.cluster_tolerance_mm;
  return std::all_of(c.points.begin(), c.points.end(), [&](const Point& p) {
    return (f.head<3>().dot(p.getVector3fMap().cast<double>()) + f[3]) / norm <= top;
  });
}

// Parts side by side on the floor come as one cluster with no necks, in as many pieces as the area
// they cover seen from above holds parts of area_mm2: blocks (cubes flat on the floor a few
// millimetres apart) by their largest face, rotational parts lying in one layer (bobbins touching
// along their flanks) by their outline across the axis. False: fewer than min_parts.
bool ClusterRecognizer::splitSideBySide(const Cloud::Ptr& c, int depth, double area_mm2, int min_parts,
                                        std::vector<Registered>& out) const {
  const int k = partsSideBySide(*c, up_, area_mm2, options_.block_count_cell_mm);
  log::debug("perception", "a cluster of " + std::to_string(c->size()) + " points covers " + std::to_string(k) +
                               " parts of " + std::to_string(std::lround(area_mm2)) + " mm2 seen from above");
  if (k < min_parts) return false;
  // Blocks first by the smooth surfaces the image shows (a block's top is one, and the gap beside
  // it, however narrow, parts it from its neighbour's), then a surface that still holds several
  // faces' area by where its points lie; rotational parts (their flanks curve: no surfaces are
  // looked for) by where their points lie. The points on no surface (edges, steep sides) join
  // the parts found when they are refined.
  std::vector<Cloud::Ptr> pieces;
  if (surfaces_.count > 0)
    for (const auto& s : bySurface(*c, surfaces_, scene_.rays->intrinsics, static_cast<size_t>(po_.min_cluster_points))) {
      const int ks = partsSideBySide(*s, up_, area_mm2, options_.block_count_cell_mm);
      if (ks < 2) pieces.push_back(s);
      else for (const auto& p : splitInto(*s, ks, up_)) pieces.push_back(p);
    }
  if (pieces.size() < 2) pieces = splitInto(*c, k, up_);
  std::vector<Registered> in_pieces;
  for (const auto& p : pieces)
    if (p->size() >= static_cast<size_t>(po_.min_cluster_points)) registerOrSplit(p, depth + 1, in_pieces);
  reassignAndRefine(*c, in_pieces);
  out.insert(out.end(), in_pieces.begin(), in_pieces.end());
  return true;
}

// Parts found in the pieces of one cluster: a piece holds slivers of its neighbours and lacks some
// of its own part, so each of the cluster's points goes to the part whose surface lies nearest it
// (within the pairing distance) and each part is refined on its own points.
void ClusterRecognizer::reassignAndRefine(const Cloud& cluster, std::vector<Registered>& parts) const {
  std::vector<size_t> found;
  for (size_t j = 0; j < parts.size(); ++j)
    if (parts[j].accepted) found.push_back(j);
  std::vector<Cloud::Ptr> own(found.size());
  std::vector<Eigen::Affine3f> part_T_camera(found.size());
  for (size_t j = 0; j < found.size(); ++j) {
    own[j].reset(new Cloud);
    part_T_camera[j] = parts[found[j]].reg.camera_T_part.inverse().cast<float>();
  }
  for (const auto& q : cluster.points) {
    float best = static_cast<float>(ro_.max_correspondence_mm * ro_.max_correspondence_mm);
    int owner = -1;
    for (size_t j = 0; j < found.size(); ++j) {
      const Eigen::Vector3f m = part_T_camera[j] * q.getVector3fMap();
      const int at = model_.grid->lookup(m, false);
      if (at < 0) continue;
      const float d = (model_.grid->points[static_cast<size_t>(at)] - m).squaredNorm();
      if (d < best) best = d, owner = static_cast<int>(j);
    }
    if (owner >= 0) own[static_cast<size_t>(owner)]->push_back(q);
  }
  for (size_t j = 0; j < found.size(); ++j) {
    if (own[j]->size() < static_cast<size_t>(po_.min_cluster_points)) continue;
    Registered& r = parts[found[j]];
    const RegistrationResult refit = refineOnCluster(*own[j], model_, {r.reg.camera_T_part}, ro_).front();
    if (acceptable(refit)) r = {own[j], refit, true};
  }
}

// One round over a set of clusters: each registered (split where no pose explains it, the
// unexplained ones near each other tried together) and the parts it finds added to the result.
// Returns how many parts are new.
size_t ClusterRecognizer::recognize(const std::vector<Cloud::Ptr>& round_clusters) {
  size_t added = 0;
  // Clusters are independent: register them on two threads (the model's grid is read-only).
  std::vector<std::vector<Registered>> per_cluster(round_clusters.size());
  onTwoThreads(round_clusters.size(), [&](size_t i) { registerOrSplit(round_clusters[i], 0, per_cluster[i]); });
  std::vector<Registered> registered;
  for (auto& pc : per_cluster) registered.insert(registered.end(), pc.begin(), pc.end());
  {
    // Pieces no pose explains may be one part come apart (a standing tower's grazing flank leaves
    // gaps wider than the clustering distance): unexplained whole clusters within the part's radius
    // of one another are tried together. It finds more tower bobbins without false positives and
    // leaves the cheese bobbin and the cube as they were.
    std::vector<Cloud::Ptr> failed;
    for (size_t i = 0; i < per_cluster.size(); ++i)
      if (per_cluster[i].size() == 1 && !per_cluster[i][0].accepted) failed.push_back(round_clusters[i]);
    const std::vector<Cloud::Ptr> merged = piecesTogether(failed, model_.radius_mm);
    std::vector<Registered> tried(merged.size());
    onTwoThreads(merged.size(), [&](size_t i) {
      const RegistrationResult reg = registerOne(*merged[i]);
      tried[i] = {merged[i], reg, acceptable(reg)};
    });
    registered.insert(registered.end(), tried.begin(), tried.end());
  }
  for (const Registered& r : registered) {
    logCluster(r);
    if (!r.accepted) continue;
    PerceivedPart p;
    p.camera_T_part = r.reg.camera_T_part;
    p.fitness = r.reg.fitness;
    p.rmse_mm = r.reg.rmse_mm;
    p.points = static_cast<int>(r.cluster->size());
    p.converged = r.reg.converged;
    p.symmetric = model_.symmetry == Symmetry::kRotationalZ;
    p.score = std::clamp(poseQuality(r.reg.fitness, r.reg.coverage), 0.0, 1.0);
    // Two halves of one part, or pieces tried together, may each find it; parts cannot overlap:
    // the better stays.
    auto& objects = result_.objects;
    const auto same = std::find_if(objects.begin(), objects.end(), [&](const PerceivedPart& o) {
      return (o.camera_T_part.translation() - p.camera_T_part.translation()).norm() < model_.radius_mm / 3;
    });
    if (same == objects.end()) {
      objects.push_back(p);
      object_clusters_.push_back(r.cluster);
      ++added;
    } else if (p.score > same->score) {
      *same = p;
      object_clusters_[static_cast<size_t>(same - objects.begin())] = r.cluster;
    }
  }
  return added;
}

// Explaining away: touching parts come as one cluster, and one found in it leaves the others'
// points. Those no found part explains are clustered again and tried, for as long as a round finds
// new parts; clusters in which nothing was found are not tried twice. Rotational parts only: in
// heaps of cubes it found more and more false positives (what is left beside a found cube is a rim
// of its neighbours' faces, which a cube pose explains).
void ClusterRecognizer::explainAway(const std::vector<Cloud::Ptr>& clusters, size_t found) {
  std::vector<Cloud::Ptr> round_clusters = clusters;
  const int rounds = model_.symmetry == Symmetry::kRotationalZ ? options_.explain_rounds : 0;
  for (int round = 0; round < rounds && found > 0 && !result_.objects.empty(); ++round) {
    Cloud surfaces;
    for (const auto& o : result_.objects) {
      const Eigen::Affine3f t = o.camera_T_part.cast<float>();
      for (const auto& q : model_.points->points) {
        pcl::PointNormal w;
        w.getVector3fMap() = t * q.getVector3fMap();
        surfaces.push_back(w);
      }
    }
    const SupportCells explained(surfaces, options_.explained_mm);
    Cloud::Ptr rest(new Cloud);
    for (const auto& c : round_clusters) {
      Cloud left;
      for (const auto& q : c->points)
        if (!explained.anyWithin(q.getVector3fMap())) left.push_back(q);
      if (left.size() < c->size()) *rest += left;
    }
    if (rest->size() < static_cast<size_t>(po_.min_cluster_points)) break;
    round_clusters = euclideanClusters(*rest, cl_).clusters;
    found = recognize(round_clusters);
  }
}

}  // namespace

bool acceptablePose(const PerceptionConfig& po, const RegistrationResult& g) {
  return g.converged && g.fitness >= po.min_fitness && g.coverage >= po.min_coverage && g.rmse_mm <= po.max_rmse_mm;
}

ClusterRecognition recognizeClusters(const SceneView& scene, const PartModel& model, const PipelineOptions& options,
                                     PerceptionResult& result) {
  return ClusterRecognizer(scene, model, options, result).run();
}

}  // namespace picker::perception
