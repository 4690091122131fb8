#include "perception/pipeline.hpp"

#include <algorithm>
#include <chrono>

#include "core/log.hpp"
#include "perception/cluster_recognition.hpp"
#include "perception/two_threads.hpp"
#include "perception/verification.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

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
  PerceptionResult result;
  SceneView scene;
  scene.frame = std::move(cloud);
  scene.organized = organized;
  scene.rays = std::move(rays);
  // Segmentation, a recognizer (perception.method), the refiners and verifiers, the grasps.
  auto segmented = segment(scene, base_T_camera, result);
  if (!segmented) return segmented.error();
  if (*segmented) {
    std::string none_reason;
    if (options_.perception.method == RecognitionMethod::kFeatures) {
      auto reason = recognizeFeatures(scene, model, part_index, result);
      if (!reason) return reason.error();
      none_reason = *reason;
    } else {
      const ClusterRecognition found = recognizeClusters(scene, model, options_, result);
      fitFaces(scene, model, result);
      layOnFloor(scene, model, result);
      verify(scene, model, found, result);
      none_reason = found.clusters.empty() ? "nothing above the floor" : "no cluster matched the part model";
    }
    finishWithGrasps(result, model, *scene.above, base_T_camera, scene.camera_T_bin, scene.bin_inner, none_reason);
  }
  result.timing_ms["total"] = msSince(t0);
  return result;
}

// The region of interest, the floor (and what the bin holds), and what lies above the floor in
// the bin. False: nothing there to recognize (result.reason says why).
Expected<bool> Pipeline::segment(SceneView& scene, const Pose& base_T_camera, PerceptionResult& result) const {
  const auto& po = options_.perception;
  // Segmentation "organized" works on the image's grid: the region keeps it (NaN outside) only then.
  const bool segment_image =
      scene.organized && po.method == RecognitionMethod::kPcaIcp && po.segmentation == Segmentation::kOrganized;
  // ROI: the configured bin, in the camera frame; without one, the valid points.
  CropOptions crop;
  if (options_.bin) {
    scene.camera_T_bin = base_T_camera.inverse() * options_.bin->base_T_bin;
    scene.bin_inner = Eigen::Vector2d(options_.bin->inner_size_mm[0], options_.bin->inner_size_mm[1]);
    crop = binRegion(*scene.camera_T_bin, *options_.bin, po.roi_margin_mm);
  }
  crop.keep_organized = segment_image;
  auto c = cropBox(*scene.frame, crop);
  result.timing_ms["roi"] = c.elapsed_ms;
  Cloud::Ptr roi = c.cloud;
  if (!scene.organized) estimateNormals(*roi, 12);
  const Cloud::Ptr roi_image = segment_image ? roi : nullptr;  // the voxel grid skips its NaNs

  auto voxel = voxelDownsample(*roi, {po.voxel_mm});
  result.timing_ms["voxel"] = voxel.elapsed_ms;
  roi = voxel.cloud;
  scene.region_points = roi->size();
  if (roi->size() < 50) {
    // A configured bin always shows its floor or its contents: no depths there is a camera that
    // cannot see it (covered, or the bin's pose or the calibration wrong), never an empty bin.
    if (options_.bin)
      return Error{"no depth data inside the configured bin (" + std::to_string(roi->size()) +
                   " points): check the camera's view, bin.base_T_bin and the calibration"};
    result.reason = "no depth data in the region of interest";
    return false;
  }
  if (!findFloor(scene, *roi, result)) return false;
  aboveFloor(scene, *roi, roi_image, result);
  return true;
}

// Floor: a configured bin's own, refined where enough of it shows (a heap may hide all of it), and
// what the bin holds from its height map; without one, the dominant plane facing the camera.
bool Pipeline::findFloor(SceneView& scene, const Cloud& roi, PerceptionResult& result) const {
  const auto& po = options_.perception;
  if (!scene.camera_T_bin) {
    PlaneOptions plo;
    plo.threshold_mm = po.plane_threshold_mm;
    const PlaneResult plane = fitPlane(roi, plo);
    result.timing_ms["plane"] = plane.elapsed_ms;
    scene.floor = plane.coefficients;
    if (!plane.found) result.reason = "no supporting plane found";
    return plane.found;
  }
  const Pose& camera_T_bin = *scene.camera_T_bin;
  FloorOptions fo;
  fo.camera_T_bin = camera_T_bin;
  fo.search_mm = options_.bin->floor_search_mm;
  fo.threshold_mm = po.plane_threshold_mm;
  const FloorResult floor = binFloor(roi, fo);
  scene.floor = floor.coefficients;
  if (log::enabled(log::Level::kDebug)) {
    const Eigen::Vector4d known = binFloorPlane(camera_T_bin);
    log::debug("perception", floor.refined ? "bin floor refined from " + std::to_string(floor.inliers) + " points: " +
                                                 std::to_string(floor.coefficients.head<3>().dot(camera_T_bin.translation()) +
                                                                floor.coefficients[3]) +
                                                 " mm from the configured floor's centre, " +
                                                 std::to_string(angleBetweenDeg(floor.coefficients.head<3>(), known.head<3>())) +
                                                 " deg turned"
                                           : std::string("bin floor as configured (too little of it shows)"));
  }
  OccupancyOptions oo;
  oo.camera_T_bin = camera_T_bin;
  oo.min_height_mm = options_.bin->empty_height_mm;
  oo.cell_mm = occupancyCellMm(camera_T_bin, scene.rays.get(), po.voxel_mm);
  // The cells along the walls hold the walls' own faces, seen steeply through the depth noise:
  // they are left out (a part against a wall reaches well past them).
  oo.half_size_mm = scene.bin_inner / 2 - Eigen::Vector2d::Constant(po.roi_margin_mm + 2 * oo.cell_mm);
  const OccupancyResult occupancy = binOccupancy(roi, scene.floor, oo);
  result.timing_ms["occupancy"] = occupancy.elapsed_ms;
  result.occupied_area_mm2 = occupancy.occupied_area_mm2;
  result.heap_height_mm = occupancy.max_height_mm;
  result.contents = occupancy.occupied_area_mm2 >= options_.bin->empty_area_mm2 ? BinContents::kOccupied : BinContents::kEmpty;
  result.timing_ms["plane"] = floor.elapsed_ms;
  return true;
}

// Above the floor: inside the bin's walls (without a configured bin, one found from its rim),
// outliers removed over the whole scene unless organized segmentation removes them per cluster.
void Pipeline::aboveFloor(SceneView& scene, const Cloud& roi, const Cloud::Ptr& roi_image, PerceptionResult& result) const {
  const auto& po = options_.perception;
  auto above = abovePlane(roi, scene.floor, po.above_plane_mm);
  result.timing_ms["above_plane"] = above.elapsed_ms;
  if (roi_image) {
    auto a = abovePlane(*roi_image, scene.floor, po.above_plane_mm, true);
    result.timing_ms["above_plane"] += a.elapsed_ms;
    scene.above_image = a.cloud;
  }
  if (!scene.camera_T_bin) {
    auto bin = detectBin(*above.cloud, scene.floor);
    result.timing_ms["bin_detection"] = bin.elapsed_ms;
    if (bin.found) {
      scene.camera_T_bin = bin.camera_T_bin;
      constexpr double kWallAllowance = 20.0;
      scene.bin_inner = bin.inner_size_mm - Eigen::Vector2d::Constant(2 * kWallAllowance);
      CropOptions crop;
      crop.frame_T_camera = scene.camera_T_bin->inverse();
      const double m = po.roi_margin_mm;
      crop.min_mm = Eigen::Vector3d(-scene.bin_inner.x() / 2 + m, -scene.bin_inner.y() / 2 + m, -1e6);
      crop.max_mm = Eigen::Vector3d(scene.bin_inner.x() / 2 - m, scene.bin_inner.y() / 2 - m, 1e6);
      above = cropBox(*above.cloud, crop);
      if (scene.above_image) {
        crop.keep_organized = true;
        scene.above_image = cropBox(*scene.above_image, crop).cloud;
      }
    }
  }
  // For the kd-tree's clusters the whole scene's statistics remove more of the flying pixels at the
  // parts' edges (cheese bobbin, 20 scenes: 1.03 mm mean position error against 1.16 mm per cluster).
  if (scene.above_image) {
    scene.above = above.cloud;
    return;
  }
  const auto clean = removeOutliers(*above.cloud, {});
  result.timing_ms["outliers"] = clean.elapsed_ms;
  scene.above = clean.cloud;
}

// The sorting cell's method on everything above the floor: no clustering needed. Returns the
// reason when nothing is found.
Expected<std::string> Pipeline::recognizeFeatures(const SceneView& scene, const PartModel& model, int part_index,
                                                  PerceptionResult& result) const {
  const auto& po = options_.perception;
  if (static_cast<size_t>(part_index) >= features_.size())
    return Error{"part " + model.name + " has no feature model (the pipeline was built for another method)"};
  const auto fr = recognizeByFeatures(*scene.above, model, features_[static_cast<size_t>(part_index)], featureOptionsFrom(po));
  log::debug("perception", "features: " + std::to_string(fr.scene_keypoints) + " scene keypoints, " +
                               std::to_string(fr.correspondences) + " correspondences, " + std::to_string(fr.hypotheses) +
                               " hypotheses, " + std::to_string(fr.instances.size()) + " verified, " +
                               std::to_string(fr.rejected) + " rejected");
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
  return std::string(fr.scene_keypoints == 0 ? "nothing above the floor" : "no hypothesis passed verification");
}

// A block's top against its outline in the image, and its sides against their depths
// (perception/face_fit.hpp): it holds a block's position and axis far better than registration
// alone.
void Pipeline::fitFaces(const SceneView& scene, const PartModel& model, PerceptionResult& result) const {
  if (!options_.perception.face_fit || model.faces.empty() || !scene.rays || !scene.organized) return;
  const auto tf = Clock::now();
  const FaceFitOptions fo;
  std::vector<FaceFitResult> fits(result.objects.size());
  onTwoThreads(fits.size(), [&](size_t i) {
    fits[i] = fitFace(*scene.frame, *scene.rays, model.faces, result.objects[i].camera_T_part, fo);
  });
  for (size_t i = 0; i < fits.size(); ++i) {
    const FaceFitResult& f = fits[i];
    PerceivedPart& p = result.objects[i];
    if (f.fitted) p.camera_T_part = f.camera_T_part;
    p.outline_disagrees = f.too_far;
    if (!log::enabled(log::Level::kDebug)) continue;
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
  result.timing_ms["face_fit"] = msSince(tf);
}

// A block on the floor lies flat on it: the floor's plane holds its tilt, and so its axis, better
// than the block's own points.
void Pipeline::layOnFloor(const SceneView& scene, const PartModel& model, PerceptionResult& result) const {
  if (options_.perception.floor_rest_mm <= 0 || model.faces.empty()) return;
  FloorRestOptions fro;
  fro.contact_mm = options_.perception.floor_rest_mm;
  for (auto& p : result.objects) {
    const FloorRest rest = restOnFloor(model.faces, p.camera_T_part, scene.floor, fro);
    if (rest.rests) p.camera_T_part = rest.camera_T_part;
  }
}

// Verification against the image: a pose that puts the part where the camera saw past it goes.
void Pipeline::verify(const SceneView& scene, const PartModel& model, const ClusterRecognition& found,
                      PerceptionResult& result) const {
  if (!scene.rays || !scene.organized) return;
  const auto& po = options_.perception;
  const auto tv = Clock::now();
  FreeSpaceOptions fso;
  fso.tolerance_mm = po.free_space_tolerance_mm;
  fso.max_violation = po.max_free_space_violation;
  const bool slides = model.symmetry == Symmetry::kRotationalZ && options_.axial_slide_mm > 0 &&
                      options_.axial_slide_step_mm > 0 && found.object_clusters.size() == result.objects.size();
  onTwoThreads(result.objects.size(), [&](size_t k) {
    PerceivedPart& p = result.objects[k];
    FreeSpaceResult check = freeSpaceCheck(model, p.camera_T_part, *scene.frame, scene.rays->intrinsics, fso);
    if (slides && check.violation() > 0) check = slideAlongAxis(scene, model, *found.object_clusters[k], found.registration, fso, check, p);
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
    log::debug("perception", std::to_string(before - result.objects.size()) + " found poses rejected: the depth image saw past them");
  result.timing_ms["verification"] = msSince(tv);
}

// A rotational part's pose is least certain along its axis (a lying tower's flank barely changes
// as it slides): one that the image contradicts in places is also tried slid along it, each slide
// refined on its cluster, and the least contradicted that explains the cluster about as well
// stays. Returns the check of the pose p now has.
FreeSpaceResult Pipeline::slideAlongAxis(const SceneView& scene, const PartModel& model, const Cloud& cluster,
                                         const RegistrationOptions& ro, const FreeSpaceOptions& fso,
                                         FreeSpaceResult check, PerceivedPart& p) const {
  // The slides may explain the cluster a little worse: the pose slid under a neighbour's edge
  // explains points of that neighbour.
  constexpr double kSlideQualityLoss = 0.05;
  constexpr size_t kSlidesRefined = 3;
  const auto& k = scene.rays->intrinsics;
  // The slides the image contradicts less, as slid (a few millimetres off on a taper are far
  // within the tolerance), are refined: the kSlidesRefined least contradicted, the shorter slide
  // first among equals.
  std::vector<std::pair<double, Pose>> slid;
  for (double d = options_.axial_slide_step_mm; d <= options_.axial_slide_mm + 1e-9; d += options_.axial_slide_step_mm)
    for (double sign : {-1.0, 1.0}) {
      Pose q = p.camera_T_part;
      q.translation() += sign * d * q.linear().col(2);
      const double v = freeSpaceCheck(model, q, *scene.frame, k, fso).violation();
      if (v < check.violation()) slid.emplace_back(v, q);
    }
  std::stable_sort(slid.begin(), slid.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Pose> starts;
  for (size_t i = 0; i < std::min(slid.size(), kSlidesRefined); ++i) starts.push_back(slid[i].second);
  for (const auto& alt : refineOnCluster(cluster, model, starts, ro)) {
    const double q = poseQuality(alt.fitness, alt.coverage);
    if (!acceptablePose(options_.perception, alt) || q < p.score - kSlideQualityLoss) continue;
    const FreeSpaceResult c = freeSpaceCheck(model, alt.camera_T_part, *scene.frame, k, fso);
    if (c.violation() >= check.violation()) continue;
    check = c;
    p.camera_T_part = alt.camera_T_part;
    p.fitness = alt.fitness;
    p.rmse_mm = alt.rmse_mm;
    p.score = std::clamp(q, 0.0, 1.0);
  }
  return check;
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
  go.mandrel = options_.gripper.makes(GripperKind::kMandrel);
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
