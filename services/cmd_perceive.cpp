// picker perceive: parts and grasps from one depth image or point cloud, as JSON.
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "camera/file_camera.hpp"
#include "core/log.hpp"
#include "core/camera_yaml.hpp"
#include "core/config.hpp"
#include "perception/pipeline.hpp"
#include "perception/result_io.hpp"
#include "services/cli.hpp"
#include "services/device_factory.hpp"

namespace picker::cli {
namespace {

}  // namespace

const char* const kPerceiveUsage =
    "usage: picker perceive (--depth FILE.png --camera CAMERA.yaml | --cloud FILE.pcd|ply)\n"
    "                       --part FILE.ply|stl|obj|pcd [--unit mm|m] [--config station.yaml]\n"
    "                       [--json FILE] [--image FILE.png] [--symmetric] [--verbose]\n"
    "  --verbose: each cluster's registration figures on stderr\n";

namespace {

std::string extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(c));
  return e;
}

Expected<perception::Cloud::Ptr> loadCloud(const std::string& path, double scale) {
  perception::Cloud::Ptr cloud(new perception::Cloud);
  pcl::PointCloud<pcl::PointXYZ> xyz;
  int rc = -1;
  if (!std::filesystem::is_regular_file(path)) return Error{path + ": no such file"};
  const std::string e = extension(path);
  if (e == ".pcd")
    rc = pcl::io::loadPCDFile(path, xyz);
  else if (e == ".ply")
    rc = pcl::io::loadPLYFile(path, xyz);
  else
    return Error{path + ": unknown cloud type '" + e + "' (use .pcd or .ply)"};
  if (rc < 0) return Error{path + ": cannot read the point cloud"};
  cloud->width = xyz.width;
  cloud->height = xyz.height;
  cloud->is_dense = false;
  cloud->points.resize(xyz.size());
  for (size_t i = 0; i < xyz.size(); ++i) {
    auto& p = cloud->points[i];
    p.x = static_cast<float>(xyz[i].x * scale);
    p.y = static_cast<float>(xyz[i].y * scale);
    p.z = static_cast<float>(xyz[i].z * scale);
  }
  return cloud;
}

}  // namespace

namespace {

// The part model from --part: a point cloud (.pcd), or a mesh, with the symmetry and grasps of the
// station's part of the same mesh where --config names one.
Expected<perception::PartModel> loadPartModel(const std::string& part_path, Symmetry symmetry, double scale,
                                              const std::vector<PartConfig>& configured_parts,
                                              const perception::PipelineOptions& options) {
  perception::PartModel model;
  if (extension(part_path) == ".pcd") {
    auto cloud = loadCloud(part_path, scale);
    if (!cloud) return cloud.error();
    if (cloud.value()->size() < 10)
      return Error{part_path + ": " + std::to_string(cloud.value()->size()) + " points; a part model needs a surface"};
    perception::estimateNormals(*cloud.value(), 12);
    model = perception::modelFromCloud(part_path, cloud.value(), symmetry);
  } else {
    PartConfig pc;
    pc.name = std::filesystem::path(part_path).stem().string();
    pc.mesh_path = part_path;
    pc.symmetry = symmetry;
    std::error_code ec;
    for (const auto& configured : configured_parts)
      if (std::filesystem::equivalent(configured.mesh_path, part_path, ec)) pc = configured, pc.mesh_path = part_path;
    auto m = perception::buildPartModel(pc, options.model_spacing_mm);
    if (!m) return m.error();
    model = std::move(m.value());
    if (scale != 1.0)
      for (auto& p : model.points->points) p.getVector3fMap() *= static_cast<float>(scale);
  }
  if (model.grasps.empty()) {
    // No configured grasps: approach through the part origin along each of its six axes.
    const std::pair<const char*, Eigen::Vector3d> approaches[] = {
        {"from_pz", {180, 0, 0}}, {"from_nz", {0, 0, 0}},   {"from_py", {90, 0, 0}},
        {"from_ny", {-90, 0, 0}}, {"from_nx", {0, 90, 0}}, {"from_px", {0, -90, 0}}};
    for (const auto& [name, rpy] : approaches) model.grasps.push_back({name, poseFromXyzRpyDeg({0, 0, 0}, rpy)});
  }
  return model;
}

// The scene from --depth (with --camera) or --cloud, perceived; `frame` keeps a depth image for
// --image.
Expected<PerceptionResult> perceiveInput(const ArgParser& a, perception::Pipeline& pipeline, const Pose& base_T_camera,
                                         double scale, DepthFrame& frame) {
  if (!a.has("--depth")) {
    auto cloud = loadCloud(a.get("--cloud"), scale);
    if (!cloud) return cloud.error();
    return pipeline.perceiveCloud(cloud.value(), base_T_camera, 0, false);
  }
  auto k = readCameraYaml(a.get("--camera"));
  if (!k) return k.error();
  auto f = readDepthImageFrame(a.get("--depth"), k.value());
  if (!f) return f.error();
  frame = std::move(f.value());
  return pipeline.perceive(frame, base_T_camera, 0);
}

int failed(int code, const std::string& why, const char* usage = "") {
  std::fprintf(stderr, "picker perceive: %s\n%s", why.c_str(), usage);
  return code;
}

}  // namespace

int perceive(const Args& args) {
  ArgParser a(args, {"--symmetric", "--verbose"});
  if (a.has("--verbose")) log::setMinimumLevel(log::Level::kDebug);
  if (!a.error().empty() || (!a.has("--depth") && !a.has("--cloud")) || !a.has("--part"))
    return failed(2, a.error().empty() ? "missing arguments" : a.error(), kPerceiveUsage);
  if (a.has("--depth") && !a.has("--camera")) return failed(2, "--depth needs --camera CAMERA.yaml", kPerceiveUsage);
  if (a.has("--image") && !a.has("--depth")) return failed(2, "--image needs --depth input");
  const std::string unit = a.get("--unit", "mm");
  if (unit != "mm" && unit != "m") return failed(2, "--unit must be mm or m, not '" + unit + "'");
  const double scale = unit == "m" ? 1000.0 : 1.0;
  perception::PipelineOptions options;
  // No station: look straight down the optical axis, find the bin in the image.
  Pose base_T_camera = poseFromXyzRpyDeg({0, 0, 0}, {180, 0, 0});
  std::vector<PartConfig> configured_parts;
  if (a.has("--config")) {
    auto config = loadStation(a.get("--config"));
    if (!config) return failed(2, config.error().message);
    options = perception::pipelineOptionsFrom(config.value());
    base_T_camera = config->camera.base_T_camera;
    configured_parts = config->parts;
  }
  const Symmetry symmetry = a.has("--symmetric") ? Symmetry::kRotationalZ : Symmetry::kNone;
  auto model = loadPartModel(a.get("--part"), symmetry, scale, configured_parts, options);
  if (!model) return failed(1, model.error().message);
  auto made = perception::Pipeline::create(options, {model.value()});
  if (!made) return failed(1, made.error().message);
  DepthFrame frame;
  const auto result = perceiveInput(a, *made.value(), base_T_camera, scale, frame);
  if (!result) return failed(1, result.error().message);
  const std::string json = perception::resultToJson(result.value()).dump(2);
  if (a.has("--json")) {
    std::ofstream out(a.get("--json"));
    out << json << "\n";
    if (!out) return failed(1, "cannot write " + a.get("--json"));
  } else {
    std::printf("%s\n", json.c_str());
  }
  if (a.has("--image") &&
      !cv::imwrite(a.get("--image"), perception::renderResult(frame, result.value(), &model.value(), options.gripper.stroke_mm)))
    return failed(1, "cannot write " + a.get("--image"));
  return 0;
}

}  // namespace picker::cli
