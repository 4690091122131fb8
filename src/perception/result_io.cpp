#include "perception/result_io.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace picker::perception {

nlohmann::json resultToJson(const PerceptionResult& r) {
  using nlohmann::json;
  const auto poseJson = [](const Pose& p, json& o) {
    const Eigen::Vector3d t = p.translation();
    o["position_mm"] = {t.x(), t.y(), t.z()};
    json rot = json::array();
    for (int i = 0; i < 3; ++i) rot.push_back({p.linear()(i, 0), p.linear()(i, 1), p.linear()(i, 2)});
    o["rotation"] = rot;
  };
  json out;
  out["objects"] = json::array();
  for (const auto& o : r.objects) {
    json j;
    poseJson(o.camera_T_part, j);
    j["score"] = o.score;
    j["fitness"] = o.fitness;
    j["rmse_mm"] = o.rmse_mm;
    j["points"] = o.points;
    j["converged"] = o.converged;
    j["symmetric"] = o.symmetric;
    // Why a found part is or is not picked: the shares of its camera-facing samples the image
    // contradicts (free space) and hides (a part under another).
    j["free_space_violation"] = o.free_space_violation;
    j["covered"] = o.covered;
    j["outline_disagrees"] = o.outline_disagrees;
    out["objects"].push_back(j);
  }
  out["grasps"] = json::array();
  for (const auto& g : r.grasps) {
    json j;
    j["object"] = g.object;
    j["name"] = g.name;
    poseJson(g.camera_T_grasp, j);
    json b;
    poseJson(g.base_T_grasp, b);
    j["base"] = b;
    j["score"] = g.score;
    out["grasps"].push_back(j);
  }
  // Where the tool would push a part over (base frame), the first is the one the station takes.
  out["pushes"] = json::array();
  for (const auto& p : r.pushes) {
    json j;
    j["object"] = p.object;
    poseJson(p.base_T_start, j["start"]);
    poseJson(p.base_T_end, j["end"]);
    out["pushes"].push_back(j);
  }
  out["timing_ms"] = json::object();
  for (const auto& [k, v] : r.timing_ms) out["timing_ms"][k] = v;
  out["rejected"] = json::array();
  for (const auto& x : r.rejected) {
    json j;
    poseJson(x.camera_T_part, j);
    j["why"] = x.why;
    out["rejected"].push_back(j);
  }
  if (!r.reason.empty()) out["reason"] = r.reason;
  if (r.contents != BinContents::kUnknown) {
    // What the depth image shows in the configured bin, whatever recognition made of it.
    out["bin"] = {{"contents", r.contents == BinContents::kEmpty ? "empty" : "occupied"},
                  {"occupied_area_mm2", r.occupied_area_mm2},
                  {"heap_height_mm", r.heap_height_mm}};
  }
  return out;
}

cv::Mat colorizeDepth(const DepthFrame& frame) {
  const auto& k = frame.intrinsics;
  cv::Mat depth(k.height, k.width, CV_16UC1, const_cast<uint16_t*>(frame.depth.data()));
  double lo = 0, hi = 0;
  cv::Mat mask = depth > 0;
  cv::minMaxLoc(depth, &lo, &hi, nullptr, nullptr, mask);
  cv::Mat scaled;
  depth.convertTo(scaled, CV_8UC1, hi > lo ? -255.0 / (hi - lo) : 0, hi > lo ? 255.0 * hi / (hi - lo) : 0);
  cv::Mat colour;
  cv::applyColorMap(scaled, colour, cv::COLORMAP_JET);
  colour.setTo(cv::Scalar(0, 0, 0), ~mask);
  return colour;
}

namespace {
bool project(const CameraIntrinsics& k, const Eigen::Vector3d& p, cv::Point2f* out) {
  if (p.z() <= 1) return false;
  *out = cv::Point2f(static_cast<float>(k.fx * p.x() / p.z() + k.cx), static_cast<float>(k.fy * p.y() / p.z() + k.cy));
  return true;
}
}  // namespace

void drawPart(cv::Mat& image, const CameraIntrinsics& k, const Cloud& model_points, const Pose& camera_T_part,
              const cv::Scalar& colour, bool axes) {
  std::vector<cv::Point2f> pts;
  for (const auto& p : model_points.points) {
    cv::Point2f q;
    if (project(k, camera_T_part * p.getVector3fMap().cast<double>(), &q)) pts.push_back(q);
  }
  if (pts.size() >= 3) {
    std::vector<cv::Point2f> hull;
    cv::convexHull(pts, hull);
    std::vector<cv::Point> ih(hull.begin(), hull.end());
    cv::polylines(image, ih, true, colour, 1, cv::LINE_AA);
  }
  if (!axes) return;
  cv::Point2f o, a;
  if (!project(k, camera_T_part.translation(), &o)) return;
  const cv::Scalar c[3] = {{0, 0, 255}, {0, 255, 0}, {255, 0, 0}};
  for (int i = 0; i < 3; ++i)
    if (project(k, camera_T_part * (Eigen::Vector3d::Unit(i) * 40.0), &a)) cv::line(image, o, a, c[i], 2, cv::LINE_AA);
}

void drawGrasp(cv::Mat& image, const CameraIntrinsics& k, const Pose& camera_T_grasp, double stroke_mm) {
  cv::Point2f c, l, r;
  if (!project(k, camera_T_grasp.translation(), &c)) return;
  const bool ok1 = project(k, camera_T_grasp * Eigen::Vector3d(-stroke_mm / 2, 0, 0), &l);
  const bool ok2 = project(k, camera_T_grasp * Eigen::Vector3d(stroke_mm / 2, 0, 0), &r);
  cv::circle(image, c, 6, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  if (ok1 && ok2) {
    cv::line(image, l, r, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
    cv::circle(image, l, 3, cv::Scalar(255, 0, 255), -1);
    cv::circle(image, r, 3, cv::Scalar(255, 0, 255), -1);
  }
}

cv::Mat renderResult(const DepthFrame& frame, const PerceptionResult& r, const PartModel* model, double stroke_mm) {
  cv::Mat img = colorizeDepth(frame);
  // Rejected poses first and in magenta, thin: the parts found are drawn over them.
  for (const auto& x : r.rejected) {
    if (model) drawPart(img, frame.intrinsics, *model->points, x.camera_T_part, cv::Scalar(255, 0, 255), false);
    cv::Point2f o;
    if (project(frame.intrinsics, x.camera_T_part.translation(), &o))
      cv::putText(img, "x", o + cv::Point2f(-3, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 0, 255), 1, cv::LINE_AA);
  }
  for (size_t i = 0; i < r.objects.size(); ++i) {
    if (model) drawPart(img, frame.intrinsics, *model->points, r.objects[i].camera_T_part, cv::Scalar(255, 255, 255), true);
    cv::Point2f o;
    if (project(frame.intrinsics, r.objects[i].camera_T_part.translation(), &o))
      cv::putText(img, std::to_string(i), o + cv::Point2f(6, -6), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                  cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  if (!r.grasps.empty()) drawGrasp(img, frame.intrinsics, r.grasps.front().camera_T_grasp, stroke_mm);
  return img;
}

Status writeDepthPng(const std::string& path, const DepthFrame& frame) {
  const auto& k = frame.intrinsics;
  cv::Mat depth(k.height, k.width, CV_16UC1, const_cast<uint16_t*>(frame.depth.data()));
  try {
    if (!cv::imwrite(path, depth)) return Error{path + ": cannot write PNG"};
  } catch (const cv::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  return success();
}


}  // namespace picker::perception
