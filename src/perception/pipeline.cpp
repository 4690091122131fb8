#include "perception/pipeline.hpp"

#include <pcl/common/centroid.h>

#include <algorithm>
#include <chrono>
#include <functional>

#include "core/log.hpp"
#include "perception/cluster_split.hpp"
#include "perception/two_threads.hpp"
#include "perception/verification.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

// How far from its nearest cluster a group of a rotational part's flank points may lie and still
// join it (see the clustering below).
constexpr double kFlankAttachMm = 10.0;

// The region of interest in a configured bin: its inner volume, inside its walls less the margin,
// from below its floor (a calibration a little off, and the floor's own depths for its refinement)
// to roi_above_rim_mm above its walls' top.
CropOptions binRegion(const Pose& camera_T_bin, const BinConfig& bin, double margin_mm) {
  CropOptions crop;
  crop.frame_T_camera = camera_T_bin.inverse();
  const double hx = bin.inner_size_mm[0] / 2 - margin_mm, hy = bin.inner_size_mm[1] / 2 - margin_mm;
  constexpr double kBelowFloorMm = 50.0;
  crop.min_mm = Eigen::Vector3d(-hx, -hy, -std::max(kBelowFloorMm, bin.floor_search_mm));
  crop.max_mm = Eigen::Vector3d(hx, hy, bin.wall_height_mm + bin.roi_above_rim_mm);
  return crop;
}

// The height map's cells: at least two voxels and two and a half pixels wide where the camera
// sees the floor, so that a covered cell holds several points at any range.
double occupancyCellMm(const Pose& camera_T_bin, const PixelRays* rays, double voxel_mm) {
  constexpr double kMinCellMm = 5.0;
  double cell = std::max(kMinCellMm, 2 * voxel_mm);
  if (rays && rays->intrinsics.fx > 0)
    cell = std::max(cell, 2.5 * camera_T_bin.translation().norm() / std::min(rays->intrinsics.fx, rays->intrinsics.fy));
  return cell;
}

}  // namespace

PipelineOptions pipelineOptionsFrom(const StationConfig& c) {
  PipelineOptions o;
  o.perception = c.perception;
  o.gripper = c.gripper;
  o.approach_mm = c.cycle.approach_mm;
  if (!c.cycle.place_poses.empty()) o.base_R_tool = c.cycle.place_poses.front().linear();
  o.bin = c.bin;
  o.push = c.cycle.push;
  return o;
}

FeatureOptions featureOptionsFrom(const PerceptionConfig& p) {
  FeatureOptions o;
  o.descriptor = p.descriptor;
  o.grouping = p.grouping;
  o.descriptor_radius_mm = p.descriptor_radius_mm;
  o.lrf_radius_mm = p.descriptor_radius_mm;
  o.group_size_mm = p.group_size_mm;
  o.group_threshold = p.group_threshold;
  o.max_descriptor_distance = p.descriptor == Descriptor::kShot ? 0.25 : 200.0;
  o.icp.max_correspondence = p.icp_max_correspondence_mm;
  o.icp.iterations = p.icp_iterations;
  o.icp.point_to_plane = p.icp_metric == IcpMetric::kPointToPlane;
  o.inlier_mm = std::max(2.0, p.voxel_mm);
  o.min_support = p.min_coverage;
  o.visible_side_only = true;
  return o;
}

Pipeline::Pipeline(PipelineOptions options, std::vector<PartModel> models, std::vector<FeatureModel> features)
    : options_(std::move(options)), models_(std::move(models)), features_(std::move(features)) {}

Expected<std::unique_ptr<Pipeline>> Pipeline::create(const PipelineOptions& options,
                                                     const std::vector<PartConfig>& parts) {
  std::vector<PartModel> models;
  for (const auto& p : parts) {
    auto m = buildPartModel(p, options.model_spacing_mm);
    if (!m) return Error{"part " + p.name + ": " + m.error().message};
    models.push_back(std::move(m.value()));
  }
  return create(options, std::move(models));
}

Expected<std::unique_ptr<Pipeline>> Pipeline::create(const PipelineOptions& options, std::vector<PartModel> models) {
  for (const auto& m : models)
    if (!m.points || m.points->size() < 10)
      return Error{"part " + m.name + ": the model has " + std::to_string(m.points ? m.points->size() : 0) +
                   " points; a part model needs a surface"};
  std::vector<FeatureModel> features;
  if (options.perception.method == RecognitionMethod::kFeatures) {
    const FeatureOptions fo = featureOptionsFrom(options.perception);
    for (const auto& m : models) {
      auto f = buildFeatureModel(m, fo);
      if (!f) return Error{"part " + m.name + ": " + f.error().message};
      features.push_back(std::move(f.value()));
    }
  }
  return std::unique_ptr<Pipeline>(new Pipeline(options, std::move(models), std::move(features)));
}

Expected<PerceptionResult> Pipeline::perceive(const DepthFrame& frame, const Pose& base_T_camera, int part_index) {
  const auto t0 = Clock::now();
  CloudFromDepthOptions co;
  {
    std::lock_guard<std::mutex> lock(rays_mutex_);
    if (!rays_ || !rays_->fits(frame.intrinsics)) rays_ = pixelRays(frame.intrinsics);
    co.rays = rays_;
  }
  // With a configured bin only its region's normals are used (the walls' and the floor around it
  // are cropped next): at 1 m above a 1000 x 700 mm bin, half of a Kinect's image.
  if (options_.bin)
    co.normals_within = binRegion(base_T_camera.inverse() * options_.bin->base_T_bin, *options_.bin,
                                  options_.perception.roi_margin_mm);
  co.flying_pixel_mm = options_.perception.flying_pixel_mm;
  auto cloud = cloudFromDepth(frame, co);
  if (!cloud) return cloud.error();
  if (cloud->mixed_repaired + cloud->mixed_dropped > 0)
    log::debug("perception", std::to_string(cloud->mixed_repaired) + " mixed pixels put on the nearer surface, " +
                                 std::to_string(cloud->mixed_dropped) + " dropped");
  auto r = perceiveCloud(cloud->cloud, base_T_camera, part_index, true, co.rays);
  if (r) {
    r->timing_ms["cloud_from_depth"] = cloud->elapsed_ms;
    r->timing_ms["total"] = msSince(t0);
  }
  return r;
}

Expected<PerceptionResult> Pipeline::perceiveCloud(Cloud::Ptr cloud, const Pose& base_T_camera, int part_index,
                                                   bool organized, std::shared_ptr<const PixelRays> rays) {
  const auto t0 = Clock::now();
  if (part_index < 0 || static_cast<size_t>(part_index) >= models_.size())
    return Error{"part index " + std::to_string(part_index) + " is not configured (" +
                 std::to_string(models_.size()) + " parts)"};
  const PartModel& model = models_[static_cast<size_t>(part_index)];
  const auto& po = options_.perception;
  PerceptionResult result;

  // Segmentation "organized" works on the image's grid: the region keeps it (NaN outside) only then.
  const bool segment_image = organized && po.method == RecognitionMethod::kPcaIcp && po.segmentation == Segmentation::kOrganized;

  // ROI: the configured bin, in the camera frame.
  std::optional<Pose> camera_T_bin;
  Eigen::Vector2d bin_inner(0, 0);
  Cloud::Ptr roi = cloud;
  if (options_.bin) {
    camera_T_bin = base_T_camera.inverse() * options_.bin->base_T_bin;
    bin_inner = Eigen::Vector2d(options_.bin->inner_size_mm[0], options_.bin->inner_size_mm[1]);
    CropOptions crop = binRegion(*camera_T_bin, *options_.bin, po.roi_margin_mm);
    crop.keep_organized = segment_image;
    auto c = cropBox(*cloud, crop);
    result.timing_ms["roi"] = c.elapsed_ms;
    roi = c.cloud;
  } else {
    CropOptions crop;  // drop invalid points only
    crop.keep_organized = segment_image;
    auto c = cropBox(*cloud, crop);
    result.timing_ms["roi"] = c.elapsed_ms;
    roi = c.cloud;
  }
  if (!organized) estimateNormals(*roi, 12);
  const Cloud::Ptr roi_image = segment_image ? roi : nullptr;  // the voxel grid skips its NaNs

  auto voxel = voxelDownsample(*roi, {po.voxel_mm});
  result.timing_ms["voxel"] = voxel.elapsed_ms;
  roi = voxel.cloud;
  if (roi->size() < 50) {
    // A configured bin always shows its floor or its contents: no depths there is a camera that
    // cannot see it (covered, or the bin's pose or the calibration wrong), never an empty bin.
    if (options_.bin)
      return Error{"no depth data inside the configured bin (" + std::to_string(roi->size()) +
                   " points): check the camera's view, bin.base_T_bin and the calibration"};
    result.reason = "no depth data in the region of interest";
    result.timing_ms["total"] = msSince(t0);
    return result;
  }

  // Floor: a configured bin's own, refined where enough of it shows (a heap may hide all of it);
  // without one, the dominant plane facing the camera.
  PlaneResult plane;
  if (camera_T_bin) {
    FloorOptions fo;
    fo.camera_T_bin = *camera_T_bin;
    fo.search_mm = options_.bin->floor_search_mm;
    fo.threshold_mm = po.plane_threshold_mm;
    const FloorResult floor = binFloor(*roi, fo);
    plane.found = true;
    plane.coefficients = floor.coefficients;
    plane.elapsed_ms = floor.elapsed_ms;
    if (log::enabled(log::Level::kDebug)) {
      const Eigen::Vector4d known = binFloorPlane(*camera_T_bin);
      log::debug("perception", floor.refined ? "bin floor refined from " + std::to_string(floor.inliers) + " points: " +
                                                   std::to_string(floor.coefficients.head<3>().dot(camera_T_bin->translation()) +
                                                                  floor.coefficients[3]) +
                                                   " mm from the configured floor's centre, " +
                                                   std::to_string(angleBetweenDeg(floor.coefficients.head<3>(), known.head<3>())) +
                                                   " deg turned"
                                             : std::string("bin floor as configured (too little of it shows)"));
    }
    OccupancyOptions oo;
    oo.camera_T_bin = *camera_T_bin;
    oo.min_height_mm = options_.bin->empty_height_mm;
    oo.cell_mm = occupancyCellMm(*camera_T_bin, rays.get(), po.voxel_mm);
    // The cells along the walls hold the walls' own faces, seen steeply through the depth noise:
    // they are left out (a part against a wall reaches well past them).
    oo.half_size_mm = bin_inner / 2 - Eigen::Vector2d::Constant(po.roi_margin_mm + 2 * oo.cell_mm);
    const OccupancyResult occupancy = binOccupancy(*roi, plane.coefficients, oo);
    result.timing_ms["occupancy"] = occupancy.elapsed_ms;
    result.occupied_area_mm2 = occupancy.occupied_area_mm2;
    result.heap_height_mm = occupancy.max_height_mm;
    result.contents = occupancy.occupied_area_mm2 >= options_.bin->empty_area_mm2 ? BinContents::kOccupied : BinContents::kEmpty;
  } else {
    PlaneOptions plo;
    plo.threshold_mm = po.plane_threshold_mm;
    plane = fitPlane(*roi, plo);
    if (!plane.found) {
      result.timing_ms["plane"] = plane.elapsed_ms;
      result.reason = "no supporting plane found";
      result.timing_ms["total"] = msSince(t0);
      return result;
    }
  }
  result.timing_ms["plane"] = plane.elapsed_ms;
  auto above = abovePlane(*roi, plane.coefficients, po.above_plane_mm);
  result.timing_ms["above_plane"] = above.elapsed_ms;
  Cloud::Ptr above_image;
  if (roi_image) {
    auto a = abovePlane(*roi_image, plane.coefficients, po.above_plane_mm, true);
    result.timing_ms["above_plane"] += a.elapsed_ms;
    above_image = a.cloud;
  }

  if (!camera_T_bin) {
    // No configured bin: find it from its rim, then crop inside its walls.
    auto bin = detectBin(*above.cloud, plane.coefficients);
    result.timing_ms["bin_detection"] = bin.elapsed_ms;
    if (bin.found) {
      camera_T_bin = bin.camera_T_bin;
      constexpr double kWallAllowance = 20.0;
      bin_inner = bin.inner_size_mm - Eigen::Vector2d::Constant(2 * kWallAllowance);
      CropOptions crop;
      crop.frame_T_camera = camera_T_bin->inverse();
      const double m = po.roi_margin_mm;
      crop.min_mm = Eigen::Vector3d(-bin_inner.x() / 2 + m, -bin_inner.y() / 2 + m, -1e6);
      crop.max_mm = Eigen::Vector3d(bin_inner.x() / 2 - m, bin_inner.y() / 2 - m, 1e6);
      above = cropBox(*above.cloud, crop);
      if (above_image) {
        crop.keep_organized = true;
        above_image = cropBox(*above_image, crop).cloud;
      }
    }
  }

  // Outliers: over the whole scene, or (organized segmentation) per cluster on both cores. For the
  // kd-tree's clusters the whole scene's statistics remove more of the flying pixels at the parts'
  // edges (cheese bobbin, 20 scenes: 1.03 mm mean position error against 1.16 mm per cluster).
  const bool per_cluster_outliers = above_image != nullptr;
  CropResult clean{{}, above.cloud};
  if (!per_cluster_outliers) {
    clean = removeOutliers(*above.cloud, {});
    result.timing_ms["outliers"] = clean.elapsed_ms;
  }
  if (po.method == RecognitionMethod::kFeatures) {
    if (static_cast<size_t>(part_index) >= features_.size())
      return Error{"part " + model.name + " has no feature model (the pipeline was built for another method)"};
    // The sorting cell's method on everything above the floor: no clustering needed.
    const auto fr = recognizeByFeatures(*clean.cloud, model, features_[static_cast<size_t>(part_index)],
                                        featureOptionsFrom(po));
    log::debug("perception", "features: " + std::to_string(fr.scene_keypoints) + " scene keypoints, " +
                                 std::to_string(fr.correspondences) + " correspondences, " +
                                 std::to_string(fr.hypotheses) + " hypotheses, " + std::to_string(fr.instances.size()) +
                                 " verified, " + std::to_string(fr.rejected) + " rejected");
    result.timing_ms["keypoints"] = fr.keypoints_ms;
    result.timing_ms["descriptors"] = fr.descriptors_ms;
    result.timing_ms["matching"] = fr.matching_ms;
    result.timing_ms["grouping"] = fr.grouping_ms;
    result.timing_ms["refinement"] = fr.refine_ms;
    result.timing_ms["verification"] = fr.verify_ms;
    for (const auto& inst : fr.instances) {
      if (inst.rmse_mm > po.max_rmse_mm) continue;
      PerceivedPart p;
      p.symmetric = model.symmetry == Symmetry::kRotationalZ;
      p.camera_T_part = p.symmetric ? canonicalSpin(inst.camera_T_part) : inst.camera_T_part;
      p.fitness = inst.support;
      p.rmse_mm = inst.rmse_mm;
      p.points = inst.correspondences;
      p.converged = inst.converged;
      p.score = std::clamp(inst.support, 0.0, 1.0);
      result.objects.push_back(p);
    }
    finishWithGrasps(result, model, *clean.cloud, base_T_camera, camera_T_bin, bin_inner,
                     fr.scene_keypoints == 0 ? "nothing above the floor" : "no hypothesis passed verification");
    result.timing_ms["total"] = msSince(t0);
    return result;
  }
  ClusterOptions cl;
  cl.tolerance_mm = po.cluster_tolerance_mm;
  cl.min_points = po.min_cluster_points;
  // A bobbin's flank seen at 70-80 deg comes as rows of points about 7 mm apart, which the 6 mm
  // clustering leaves as groups too small to keep; they hold its radius, and so a tapered part's
  // place along its axis. They join the nearest cluster within 10 mm. Not for the cube: its
  // position came out a little better, but stacked bins gave more false positives (at 7 or 8 mm
  // too).
  if (model.symmetry == Symmetry::kRotationalZ) cl.attach_mm = kFlankAttachMm;
  ClusterResult clusters;
  if (po.segmentation == Segmentation::kRegionGrowing) {
    RegionGrowingOptions rg;
    rg.smoothness_deg = po.smoothness_deg;
    rg.max_curvature = po.max_curvature;
    rg.min_points = po.min_cluster_points;
    clusters = regionGrowingClusters(*clean.cloud, rg);
  } else {
    clusters = above_image ? organizedClusters(*above_image, cl) : euclideanClusters(*clean.cloud, cl);
  }
  result.timing_ms["clustering"] = clusters.elapsed_ms;
  if (per_cluster_outliers) {
    // Each cluster (image clusters first through the voxel grid), a cluster per core.
    const auto tf = Clock::now();
    onTwoThreads(clusters.clusters.size(), [&](size_t i) {
      auto& c = clusters.clusters[i];
      if (above_image) c = voxelDownsample(*c, {po.voxel_mm}).cloud;
      c = removeOutliers(*c, {}).cloud;
    });
    std::erase_if(clusters.clusters, [&](const Cloud::Ptr& c) { return static_cast<int>(c->size()) < po.min_cluster_points; });
    result.timing_ms["outliers"] = msSince(tf);
  }
  log::debug("perception", std::to_string(cloud->size()) + " points in the frame, " + std::to_string(roi->size()) +
                               " in the region after the voxel grid, " + std::to_string(clean.cloud->size()) +
                               " above the floor after outlier removal, " + std::to_string(clusters.clusters.size()) +
                               " clusters");

  RegistrationOptions ro;
  ro.max_correspondence_mm = po.icp_max_correspondence_mm;
  ro.iterations = po.icp_iterations;
  ro.point_to_plane = po.icp_metric == IcpMetric::kPointToPlane;
  ro.inlier_mm = std::max(2.0, po.voxel_mm);
  ro.floor = plane.coefficients;
  ro.contact_mm = po.floor_contact_mm;
  // A cluster whose best coarse guess scores under 0.6 is hardly ever explained after the fine
  // stage, so none runs: the detections stay the same and the fine stage's time is saved.
  ro.min_coarse_quality = 0.6;
  // Coverage from the whole scene, not the cluster alone: it finds more tower bobbins, separated
  // and stacked, with or without the standing guesses on the floor.
  const auto tr = Clock::now();  // registration's time includes the scene's cells
  ro.scene_support = std::make_shared<const SupportCells>(*clean.cloud, supportRadiusMm(ro.inlier_mm));
  // A cluster the first pass cannot explain gets a second, with the floor's axis guesses added
  // (they help a standing or lying part that PCA misreads, and cost the others nothing).
  RegistrationOptions retry = ro;
  retry.up = plane.coefficients.head<3>().normalized();
  const auto acceptable = [&](const RegistrationResult& g) {
    return g.converged && g.fitness >= po.min_fitness && g.coverage >= po.min_coverage && g.rmse_mm <= po.max_rmse_mm;
  };
  const auto register_one = [&](const Cloud& c) {
    RegistrationResult reg = registerCluster(c, model, ro);
    if (!acceptable(reg) && model.symmetry == Symmetry::kRotationalZ) {
      auto second = registerCluster(c, model, retry);
      if (acceptable(second)) reg = second;
    }
    return reg;
  };
  // A cluster no pose explains may be parts touching (cubes side by side, towers flank to flank):
  // it is split in two along its longest extent and each half tried, down to kSplits levels. A
  // half holds some of its neighbour's points, and a pose between two parts can explain most of
  // them: a half's part must explain kSplitFitness more of its points than a whole cluster's.
  constexpr int kSplits = 2;
  constexpr double kSplitFitness = 0.1;
  const size_t min_half = static_cast<size_t>(3 * po.min_cluster_points);
  struct Registered {
    Cloud::Ptr cluster;
    RegistrationResult reg;
    bool accepted = false;
  };
  // A block (a part with flat faces and no axis) is counted by its largest face's area.
  double block_face_mm2 = 0;
  if (model.symmetry == Symmetry::kNone && options_.split_blocks)
    for (const auto& f : model.faces) block_face_mm2 = std::max(block_face_mm2, f.area_mm2);
  const double count_cell_mm = options_.block_count_cell_mm;
  SurfaceLabels surfaces;
  if (block_face_mm2 > 0 && organized && rays) {
    surfaces = smoothSurfaces(*cloud, plane.coefficients, po.above_plane_mm, options_.surface_jump_mm);
    result.timing_ms["surfaces"] = surfaces.elapsed_ms;
  }
  const Eigen::Vector3f up = plane.coefficients.head<3>().normalized().cast<float>();
  // Parts found in the pieces of one cluster: a piece holds slivers of its neighbours and lacks
  // some of its own part, so each of the cluster's points goes to the part whose surface lies
  // nearest it (within the pairing distance) and each part is refined on its own points.
  const auto reassignAndRefine = [&](const Cloud& cluster, std::vector<Registered>& parts) {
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
      float best = static_cast<float>(ro.max_correspondence_mm * ro.max_correspondence_mm);
      int owner = -1;
      for (size_t j = 0; j < found.size(); ++j) {
        const Eigen::Vector3f m = part_T_camera[j] * q.getVector3fMap();
        const int at = model.grid->lookup(m, false);
        if (at < 0) continue;
        const float d = (model.grid->points[static_cast<size_t>(at)] - m).squaredNorm();
        if (d < best) best = d, owner = static_cast<int>(j);
      }
      if (owner >= 0) own[static_cast<size_t>(owner)]->push_back(q);
    }
    for (size_t j = 0; j < found.size(); ++j) {
      if (own[j]->size() < static_cast<size_t>(po.min_cluster_points)) continue;
      Registered& r = parts[found[j]];
      const RegistrationResult refit = refineOnCluster(*own[j], model, {r.reg.camera_T_part}, ro).front();
      if (acceptable(refit)) r = {own[j], refit, true};
    }
  };
  std::function<void(Cloud::Ptr, int, std::vector<Registered>&)> register_or_split =
      [&](Cloud::Ptr c, int depth, std::vector<Registered>& out) {
        RegistrationResult reg = register_one(*c);
        const bool accepted = acceptable(reg) && (depth == 0 || reg.fitness >= po.min_fitness + kSplitFitness);
        if (accepted || depth >= kSplits || c->size() < 2 * min_half) {
          out.push_back({c, reg, accepted});
          return;
        }
        if (depth == 0 && block_face_mm2 > 0) {
          // Blocks side by side (cubes flat on the floor a few millimetres apart) come as one
          // cluster with no necks, in as many pieces as the area they cover holds faces.
          const int k = partsSideBySide(*c, up, block_face_mm2, count_cell_mm);
          if (k >= 2) {
            // First by the smooth surfaces the image shows (a block's top is one, and the gap
            // beside it, however narrow, parts it from its neighbour's), then a surface that still
            // holds several faces' area by where its points lie. The points on no surface (edges,
            // steep sides) join the parts found when they are refined.
            std::vector<Cloud::Ptr> pieces;
            if (surfaces.count > 0)
              for (const auto& s : bySurface(*c, surfaces, rays->intrinsics, static_cast<size_t>(po.min_cluster_points))) {
                const int ks = partsSideBySide(*s, up, block_face_mm2, count_cell_mm);
                if (ks < 2) pieces.push_back(s);
                else for (const auto& p : splitInto(*s, ks, up)) pieces.push_back(p);
              }
            if (pieces.size() < 2) pieces = splitInto(*c, k, up);
            std::vector<Registered> in_pieces;
            for (const auto& p : pieces)
              if (p->size() >= static_cast<size_t>(po.min_cluster_points)) register_or_split(p, depth + 1, in_pieces);
            reassignAndRefine(*c, in_pieces);
            out.insert(out.end(), in_pieces.begin(), in_pieces.end());
            return;
          }
        }
        if (depth == 0) {
          // First at its necks, where touching parts join: a cut along its longest extent puts
          // some of each part in both halves, and a pose between them can pass (tower bobbins,
          // 20 stacked bins: 3 false positives so, none at the necks).
          NeckOptions no;
          no.tolerance_mm = po.cluster_tolerance_mm;
          const auto pieces = splitAtNecks(*c, no);
          if (std::count_if(pieces.begin(), pieces.end(), [&](const Cloud::Ptr& p) { return p->size() >= min_half; }) >= 2) {
            for (const auto& p : pieces)
              if (p->size() >= static_cast<size_t>(po.min_cluster_points)) register_or_split(p, depth + 1, out);
            return;
          }
        }
        const auto halves = splitInto(*c, 2);
        const Cloud::Ptr a = halves[0], b = halves[1];
        if (a->size() < min_half || b->size() < min_half) {
          out.push_back({c, reg, false});
          return;
        }
        register_or_split(a, depth + 1, out);
        register_or_split(b, depth + 1, out);
      };
  // One round over a set of clusters: each registered (split where no pose explains it, the
  // unexplained ones near each other tried together) and the parts it finds added to the result.
  // Returns how many parts are new.
  std::vector<Cloud::Ptr> object_clusters;  // per found part: the cluster it was registered on
  const auto recognize = [&](const std::vector<Cloud::Ptr>& round_clusters) {
    size_t added = 0;
    // Clusters are independent: register them on two threads (the model's grid is read-only).
    std::vector<std::vector<Registered>> per_cluster(round_clusters.size());
    onTwoThreads(round_clusters.size(), [&](size_t i) { register_or_split(round_clusters[i], 0, per_cluster[i]); });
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
      const std::vector<Cloud::Ptr> merged = piecesTogether(failed, model.radius_mm);
      std::vector<Registered> tried(merged.size());
      onTwoThreads(merged.size(), [&](size_t i) {
        const RegistrationResult reg = register_one(*merged[i]);
        tried[i] = {merged[i], reg, acceptable(reg)};
      });
      registered.insert(registered.end(), tried.begin(), tried.end());
    }
    for (const auto& [c, reg, accepted] : registered) {
      if (log::enabled(log::Level::kDebug)) {  // a centroid and a line per cluster, only when they are read
        Eigen::Vector4f cc;
        pcl::compute3DCentroid(*c, cc);
        log::debug("perception", "cluster of " + std::to_string(c->size()) + " points at (" + std::to_string(static_cast<int>(cc.x())) +
                                     ", " + std::to_string(static_cast<int>(cc.y())) + ", " + std::to_string(static_cast<int>(cc.z())) +
                                     ") mm: fitness " +
                                     std::to_string(reg.fitness) + ", coverage " + std::to_string(reg.coverage) +
                                     ", rmse " + std::to_string(reg.rmse_mm) + " mm, converged " +
                                     std::to_string(reg.converged) + ", " + std::to_string(reg.hypotheses) +
                                     " hypotheses, " + std::to_string(static_cast<int>(reg.elapsed_ms)) + " ms");
      }
      if (!accepted) continue;
      PerceivedPart p;
      p.camera_T_part = reg.camera_T_part;
      p.fitness = reg.fitness;
      p.rmse_mm = reg.rmse_mm;
      p.points = static_cast<int>(c->size());
      p.converged = reg.converged;
      p.symmetric = model.symmetry == Symmetry::kRotationalZ;
      p.score = std::clamp(poseQuality(reg.fitness, reg.coverage), 0.0, 1.0);
      // Two halves of one part, or pieces tried together, may each find it; parts cannot overlap: the
      // better stays.
      const auto same = std::find_if(result.objects.begin(), result.objects.end(), [&](const PerceivedPart& o) {
        return (o.camera_T_part.translation() - p.camera_T_part.translation()).norm() < model.radius_mm / 3;
      });
      if (same == result.objects.end()) {
        result.objects.push_back(p);
        object_clusters.push_back(c);
        ++added;
      } else if (p.score > same->score) {
        *same = p;
        object_clusters[static_cast<size_t>(same - result.objects.begin())] = c;
      }
    }
    return added;
  };
  size_t found = recognize(clusters.clusters);
  {
    // Explaining away: touching parts come as one cluster, and one found in it leaves the others'
    // points. Those no found part explains are clustered again and tried, for as long as a round
    // finds new parts; clusters in which nothing was found are not tried twice. Rotational parts
    // only: in heaps of cubes it found more and more false positives (what is left beside a found
    // cube is a rim of its neighbours' faces, which a cube pose explains).
    std::vector<Cloud::Ptr> round_clusters = clusters.clusters;
    const int rounds = model.symmetry == Symmetry::kRotationalZ ? options_.explain_rounds : 0;
    for (int round = 0; round < rounds && found > 0 && !result.objects.empty(); ++round) {
      Cloud surfaces;
      for (const auto& o : result.objects) {
        const Eigen::Affine3f t = o.camera_T_part.cast<float>();
        for (const auto& q : model.points->points) {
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
      if (rest->size() < static_cast<size_t>(po.min_cluster_points)) break;
      round_clusters = euclideanClusters(*rest, cl).clusters;
      found = recognize(round_clusters);
    }
  }
  result.timing_ms["registration"] = msSince(tr);
  if (po.face_fit && !model.faces.empty() && rays && organized) {
    // A block's top against its outline in the image, and its sides against their depths
    // (perception/face_fit.hpp): it holds a block's position and axis far better than
    // registration alone.
    const auto tf = Clock::now();
    const FaceFitOptions fo;
    std::vector<FaceFitResult> fits(result.objects.size());
    onTwoThreads(fits.size(), [&](size_t i) { fits[i] = fitFace(*cloud, *rays, model.faces, result.objects[i].camera_T_part, fo); });
    for (size_t i = 0; i < fits.size(); ++i) {
      const FaceFitResult& f = fits[i];
      PerceivedPart& p = result.objects[i];
      if (f.fitted) p.camera_T_part = f.camera_T_part;
      if (log::enabled(log::Level::kDebug)) {
        const Eigen::Vector3d t = p.camera_T_part.translation();
        log::debug("perception", "face fit at (" + std::to_string(static_cast<int>(t.x())) + ", " +
                                     std::to_string(static_cast<int>(t.y())) + ", " + std::to_string(static_cast<int>(t.z())) +
                                     ") mm: " +
                                     (f.fitted ? "moved " + std::to_string(f.shift_mm) + " mm, " + std::to_string(f.turn_deg) +
                                                     " deg, standard errors " + std::to_string(f.sigma.x()) + " / " +
                                                     std::to_string(f.sigma.y()) + " mm, " + std::to_string(f.sigma.z()) + " deg"
                                               : f.why_not) +
                                     "; " + std::to_string(f.on_face) + " pixels on the face, " + std::to_string(f.off_face) +
                                     " off it, " + std::to_string(f.no_evidence) + " no evidence, " +
                                     std::to_string(f.side_pixels) + " depths on the sides");
      }
    }
    result.timing_ms["face_fit"] = msSince(tf);
  }
  if (po.floor_rest_mm > 0 && !model.faces.empty()) {
    // A block on the floor lies flat on it: the floor's plane holds its tilt, and so its axis,
    // better than the block's own points.
    FloorRestOptions fro;
    fro.contact_mm = po.floor_rest_mm;
    for (auto& p : result.objects) {
      const FloorRest rest = restOnFloor(model.faces, p.camera_T_part, plane.coefficients, fro);
      if (rest.rests) p.camera_T_part = rest.camera_T_part;
    }
  }

  if (rays && organized) {
    // Verification against the image: a pose that puts the part where the camera saw past it goes.
    const auto tv = Clock::now();
    FreeSpaceOptions fso;
    fso.tolerance_mm = po.free_space_tolerance_mm;
    fso.max_violation = po.max_free_space_violation;
    // A rotational part's pose is least certain along its axis (a lying tower's flank barely
    // changes as it slides): one that the image contradicts in places is also tried slid along
    // it, each slide refined on its cluster, and the least contradicted that explains the cluster
    // about as well stays.
    // The slides may explain the cluster a little worse: the pose slid under a neighbour's edge
    // explains points of that neighbour.
    constexpr double kSlideQualityLoss = 0.05;
    constexpr size_t kSlidesRefined = 3;
    const bool slides = model.symmetry == Symmetry::kRotationalZ && options_.axial_slide_mm > 0 &&
                        options_.axial_slide_step_mm > 0 && object_clusters.size() == result.objects.size();
    onTwoThreads(result.objects.size(), [&](size_t k) {
      PerceivedPart& p = result.objects[k];
      FreeSpaceResult check = freeSpaceCheck(model, p.camera_T_part, *cloud, rays->intrinsics, fso);
      if (slides && check.violation() > 0) {
        // The slides the image contradicts less, as slid (a few millimetres off on a taper are
        // far within the tolerance), are refined: the kSlidesRefined least contradicted, the
        // shorter slide first among equals.
        std::vector<std::pair<double, Pose>> slid;
        for (double d = options_.axial_slide_step_mm; d <= options_.axial_slide_mm + 1e-9; d += options_.axial_slide_step_mm)
          for (double sign : {-1.0, 1.0}) {
            Pose q = p.camera_T_part;
            q.translation() += sign * d * q.linear().col(2);
            const double v = freeSpaceCheck(model, q, *cloud, rays->intrinsics, fso).violation();
            if (v < check.violation()) slid.emplace_back(v, q);
          }
        std::stable_sort(slid.begin(), slid.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        std::vector<Pose> starts;
        for (size_t i = 0; i < std::min(slid.size(), kSlidesRefined); ++i) starts.push_back(slid[i].second);
        for (const auto& alt : refineOnCluster(*object_clusters[k], model, starts, ro)) {
          const double q = poseQuality(alt.fitness, alt.coverage);
          if (!acceptable(alt) || q < p.score - kSlideQualityLoss) continue;
          const FreeSpaceResult c = freeSpaceCheck(model, alt.camera_T_part, *cloud, rays->intrinsics, fso);
          if (c.violation() >= check.violation()) continue;
          check = c;
          p.camera_T_part = alt.camera_T_part;
          p.fitness = alt.fitness;
          p.rmse_mm = alt.rmse_mm;
          p.score = std::clamp(q, 0.0, 1.0);
        }
      }
      p.free_space_violation = check.violation();
      p.covered = check.covered();
      if (p.free_space_violation > fso.max_violation && log::enabled(log::Level::kDebug)) {
        const Eigen::Vector3d t = p.camera_T_part.translation();
        log::debug("perception", "found pose at (" + std::to_string(static_cast<int>(t.x())) + ", " +
                                     std::to_string(static_cast<int>(t.y())) + ", " + std::to_string(static_cast<int>(t.z())) +
                                     ") mm rejected: the depth image saw past " + std::to_string(p.free_space_violation) +
                                     " of its visible side");
      }
    });
    const size_t before = result.objects.size();
    for (const auto& p : result.objects)
      if (p.free_space_violation > fso.max_violation)
        result.rejected.push_back({p.camera_T_part, "the depth image saw past " +
                                                        std::to_string(static_cast<int>(std::lround(100 * p.free_space_violation))) +
                                                        " % of its visible side"});
    std::erase_if(result.objects, [&](const PerceivedPart& p) { return p.free_space_violation > fso.max_violation; });
    if (result.objects.size() < before)
      log::debug("perception", std::to_string(before - result.objects.size()) +
                                   " found poses rejected: the depth image saw past them");
    result.timing_ms["verification"] = msSince(tv);
  }

  finishWithGrasps(result, model, *clean.cloud, base_T_camera, camera_T_bin, bin_inner,
                   clusters.clusters.empty() ? "nothing above the floor" : "no cluster matched the part model");
  result.timing_ms["total"] = msSince(t0);
  return result;
}

void Pipeline::finishWithGrasps(PerceptionResult& result, const PartModel& model, const Cloud& scene,
                                const Pose& base_T_camera, const std::optional<Pose>& camera_T_bin,
                                const Eigen::Vector2d& bin_inner, const std::string& none_reason) const {
  const auto& po = options_.perception;
  GraspOptions go;
  go.approach_cone_deg = po.approach_cone_deg;
  go.approach_mm = options_.approach_mm;
  go.kind = options_.gripper.kind;
  go.pad_diameter_mm = options_.gripper.pad_diameter_mm;
  go.tool_length_mm = options_.gripper.tool_length_mm;
  go.seal_depth_mm = options_.gripper.seal_depth_mm;
  go.stroke_mm = options_.gripper.stroke_mm;
  go.finger_length_mm = options_.gripper.finger_length_mm;
  go.finger_width_mm = options_.gripper.finger_width_mm;
  go.finger_thickness_mm = options_.gripper.finger_thickness_mm;
  go.order = po.grasp_order;
  go.max_covered = po.max_covered;
  go.camera_T_bin = camera_T_bin;
  go.bin_inner_mm = bin_inner;
  if (options_.base_R_tool) go.camera_R_tool = base_T_camera.linear().transpose() * *options_.base_R_tool;
  auto grasps = selectGrasps(result.objects, model, scene, base_T_camera, go);
  result.timing_ms["grasps"] = grasps.elapsed_ms;
  result.grasps = std::move(grasps.grasps);

  // Objects in grasp priority: those with a grasp first, in grasp order.
  std::vector<PerceivedPart> ordered;
  std::vector<int> remap(result.objects.size(), -1);
  for (auto& g : result.grasps) {
    const auto k = static_cast<size_t>(g.object);
    if (remap[k] < 0) {
      remap[k] = static_cast<int>(ordered.size());
      ordered.push_back(result.objects[k]);
    }
    g.object = remap[k];
  }
  for (size_t k = 0; k < result.objects.size(); ++k)
    if (remap[k] < 0) ordered.push_back(result.objects[k]);
  result.objects = std::move(ordered);

  // Pushes also where there are grasps: the station pushes when every grasp it is offered has
  // already failed there.
  if (!result.objects.empty() && options_.push.max_in_a_row > 0) {
    const auto tp = Clock::now();
    PushOptions pu;
    pu.tool_radius_mm = options_.gripper.toolRadiusMm();
    pu.tool_length_mm = options_.gripper.toolLengthMm();
    pu.approach_mm = options_.approach_mm;
    pu.below_top_mm = options_.push.below_top_mm;
    pu.distance_mm = options_.push.distance_mm;
    pu.clearance_mm = options_.push.clearance_mm;
    pu.max_covered = po.max_covered;
    pu.camera_T_bin = camera_T_bin;
    pu.bin_inner_mm = bin_inner;
    if (options_.base_R_tool && options_.base_R_tool->col(2).z() < -0.9) pu.base_R_tool = *options_.base_R_tool;
    result.pushes = planPushes(result.objects, model, scene, base_T_camera, pu);
    result.timing_ms["pushes"] = msSince(tp);
  }

  if (result.objects.empty())
    result.reason = none_reason;
  else if (result.grasps.empty())
    result.reason = grasps.rejected_covered == static_cast<int>(result.objects.size())
                        ? "parts found but every one lies under another"
                        : "parts found but every grasp collides, leaves the approach cone or is on a covered part";
}

}  // namespace picker::perception
