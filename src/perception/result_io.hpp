#pragma once
// The perception result as JSON (the `picker perceive` contract) and as a picture a person can
// read: colour-mapped depth, each part's model outline and axes, the chosen grasp.
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "camera/camera.hpp"
#include "perception/perception.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {

nlohmann::json resultToJson(const PerceptionResult& r);

cv::Mat colorizeDepth(const DepthFrame& frame);
void drawPart(cv::Mat& image, const CameraIntrinsics& k, const Cloud& model_points, const Pose& camera_T_part,
              const cv::Scalar& colour, bool axes);
void drawGrasp(cv::Mat& image, const CameraIntrinsics& k, const Pose& camera_T_grasp, double stroke_mm);
cv::Mat renderResult(const DepthFrame& frame, const PerceptionResult& r, const PartModel* model, double stroke_mm);

// 16-bit PNG of the raw depth counts (read back by readDepthImageFrame, camera/file_camera.hpp).
Status writeDepthPng(const std::string& path, const DepthFrame& frame);

}  // namespace picker::perception
