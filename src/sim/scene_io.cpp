#include "sim/scene_io.hpp"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/camera_yaml.hpp"

namespace picker::sim {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
json poseJson(const Pose& p) {
  json o;
  o["position_mm"] = {p.translation().x(), p.translation().y(), p.translation().z()};
  json rot = json::array();
  for (int i = 0; i < 3; ++i) rot.push_back({p.linear()(i, 0), p.linear()(i, 1), p.linear()(i, 2)});
  o["rotation"] = rot;
  return o;
}

Pose poseFrom(const json& o) {
  Pose p = Pose::Identity();
  for (int i = 0; i < 3; ++i) {
    p.translation()[i] = o.at("position_mm").at(static_cast<size_t>(i)).get<double>();
    for (int j = 0; j < 3; ++j)
      p.linear()(i, j) = o.at("rotation").at(static_cast<size_t>(i)).at(static_cast<size_t>(j)).get<double>();
  }
  p.linear() = orthonormalized(p.linear());
  return p;
}
}  // namespace

Status saveScene(const std::string& folder, SimCell& cell, const RenderOutput& frame, uint64_t seed,
                 const std::string& scenario) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) return Error{folder + ": " + ec.message()};
  const auto& config = cell.config();
  cv::Mat depth(frame.height, frame.width, CV_16UC1, const_cast<uint16_t*>(frame.depth.data()));
  cv::Mat intensity(frame.height, frame.width, CV_16UC1, const_cast<uint16_t*>(frame.intensity.data()));
  if (!cv::imwrite(folder + "/depth.png", depth)) return Error{folder + "/depth.png: cannot write"};
  if (!cv::imwrite(folder + "/intensity.png", intensity)) return Error{folder + "/intensity.png: cannot write"};
  if (auto s = writeCameraYaml(folder + "/camera.yaml", config.camera.intrinsics); !s) return s;
  cell.computeVisibility();
  json truth;
  truth["seed"] = seed;
  truth["scenario"] = scenario;
  truth["base_T_camera"] = poseJson(config.camera.mount_base_T_camera);
  truth["parts"] = json::array();
  const Pose camera_T_base = config.camera.mount_base_T_camera.inverse();
  for (const auto& p : cell.parts()) {
    json j;
    j["type"] = p.type;
    j["name"] = config.parts.at(static_cast<size_t>(p.type)).name;
    j["in_bin"] = p.in_bin;
    j["visible_fraction"] = p.visible_fraction;
    j["base_T_part"] = poseJson(p.base_T_part);
    j["camera_T_part"] = poseJson(camera_T_base * p.base_T_part);
    truth["parts"].push_back(j);
  }
  std::ofstream out(folder + "/truth.json");
  out << truth.dump(2) << "\n";
  if (!out) return Error{folder + "/truth.json: cannot write"};
  return success();
}

Status loadSceneTruth(const std::string& folder, SimCell& cell) {
  std::ifstream in(folder + "/truth.json");
  if (!in) return Error{folder + "/truth.json: cannot open"};
  try {
    const json truth = json::parse(in);
    std::vector<SimPart> parts;
    for (const auto& j : truth.at("parts")) {
      SimPart p;
      p.type = j.at("type").get<int>();
      if (p.type < 0 || static_cast<size_t>(p.type) >= cell.config().parts.size())
        return Error{folder + "/truth.json: part type " + std::to_string(p.type) + " is not configured"};
      p.in_bin = j.at("in_bin").get<bool>();
      p.base_T_part = poseFrom(j.at("base_T_part"));
      parts.push_back(p);
    }
    cell.setParts(parts);
  } catch (const json::exception& e) {
    return Error{folder + "/truth.json: " + e.what()};
  }
  return success();
}

}  // namespace picker::sim
