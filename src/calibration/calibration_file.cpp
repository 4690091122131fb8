#include "calibration/calibration_file.hpp"

#include <ctime>

namespace picker::calibration {

cv::Mat toMat(const Pose& p) {
  cv::Mat m(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = p.matrix()(r, c);
  return m;
}

Pose toPose(const cv::Mat& m) {
  Pose p = Pose::Identity();
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = m.at<double>(r, c);
    p.translation()(r) = m.at<double>(r, 3);
  }
  p.linear() = orthonormalized(R);
  return p;
}

Status writeCalibrationFile(const std::string& path, const CalibrationFile& c) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) return Error{path + ": cannot write"};
    char stamp[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    fs << "calibration_type" << c.kind << "created" << stamp;
    if (!c.camera_matrix.empty()) {
      fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height;
      fs << "camera_matrix" << c.camera_matrix << "distortion_coefficients" << c.distortion_coefficients;
      fs << "rms" << c.rms_px << "flags" << c.flags;
      if (!c.per_view_errors_px.empty()) fs << "per_view_reprojection_errors" << cv::Mat(c.per_view_errors_px, true);
    }
    if (!c.setup.empty()) fs << "setup" << c.setup << "method" << c.method << "translation_unit" << "mm";
    if (c.base_T_camera) fs << "base_T_camera" << toMat(*c.base_T_camera);
    if (c.flange_T_camera) fs << "flange_T_camera" << toMat(*c.flange_T_camera);
    if (c.flange_T_board) fs << "flange_T_board" << toMat(*c.flange_T_board);
    if (c.base_T_board) fs << "base_T_board" << toMat(*c.base_T_board);
    if (c.rms_rotation_deg >= 0) fs << "rms_rotation_deg" << c.rms_rotation_deg << "rms_translation_mm" << c.rms_translation_mm;
    if (!c.pixel_to_world.empty()) fs << "pixel_to_world" << c.pixel_to_world << "rms_mm" << c.rms_mm;
  } catch (const cv::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  return success();
}

Expected<CalibrationFile> readCalibrationFile(const std::string& path) {
  CalibrationFile c;
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) return Error{path + ": not a readable calibration file (OpenCV YAML)"};
    auto pose = [&](const char* key) -> Expected<std::optional<Pose>> {
      const cv::FileNode n = fs[key];
      if (n.empty()) return std::optional<Pose>{};
      cv::Mat m;
      n >> m;
      if (m.rows != 4 || m.cols != 4) return Error{path + ": " + key + " must be a 4x4 matrix"};
      m.convertTo(m, CV_64F);
      Eigen::Matrix3d R;
      for (int r = 0; r < 3; ++r)
        for (int col = 0; col < 3; ++col) R(r, col) = m.at<double>(r, col);
      if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
        return Error{path + ": " + key + " has a rotation part that is not a rotation"};
      return std::optional<Pose>{toPose(m)};
    };
    fs["calibration_type"] >> c.kind;
    fs["camera_matrix"] >> c.camera_matrix;
    fs["distortion_coefficients"] >> c.distortion_coefficients;
    if (!fs["image_width"].empty()) c.image_size = {static_cast<int>(fs["image_width"]), static_cast<int>(fs["image_height"])};
    if (!fs["rms"].empty()) c.rms_px = static_cast<double>(fs["rms"]);
    if (!c.camera_matrix.empty() && (c.camera_matrix.rows != 3 || c.camera_matrix.cols != 3))
      return Error{path + ": camera_matrix must be 3x3"};
    fs["setup"] >> c.setup;
    fs["method"] >> c.method;
    for (auto [key, slot] : {std::pair{"base_T_camera", &c.base_T_camera}, {"flange_T_camera", &c.flange_T_camera},
                             {"flange_T_board", &c.flange_T_board}, {"base_T_board", &c.base_T_board}}) {
      auto p = pose(key);
      if (!p) return p.error();
      *slot = *p;
    }
    if (!fs["rms_rotation_deg"].empty()) {
      c.rms_rotation_deg = static_cast<double>(fs["rms_rotation_deg"]);
      c.rms_translation_mm = static_cast<double>(fs["rms_translation_mm"]);
    }
    fs["pixel_to_world"] >> c.pixel_to_world;
    if (!fs["rms_mm"].empty()) c.rms_mm = static_cast<double>(fs["rms_mm"]);
  } catch (const cv::Exception& e) {
    return Error{path + ": not a readable calibration file: " + e.what()};
  } catch (const std::exception& e) {  // OpenCV's parser lets others through (found by fuzzing)
    return Error{path + ": not a readable calibration file: " + e.what()};
  }
  return c;
}

Status applyCalibrationFile(StationConfig& config) {
  const std::string& path = config.camera.calibration_file;
  if (path.empty()) return success();
  auto c = readCalibrationFile(path);
  if (!c) return Error{"camera.calibration_file: " + c.error().message};
  if (!c->base_T_camera)
    return Error{"camera.calibration_file: " + path +
                 " holds no base_T_camera (an eye-to-hand result of 'picker calib handeye')"};
  config.camera.base_T_camera = *c->base_T_camera;
  if (!c->camera_matrix.empty()) {
    auto& in = config.camera.intrinsics;
    if (c->image_size.width != in.width || c->image_size.height != in.height)
      return Error{"camera.calibration_file: " + path + " is for " + std::to_string(c->image_size.width) + "x" +
                   std::to_string(c->image_size.height) + " images, the camera gives " + std::to_string(in.width) + "x" +
                   std::to_string(in.height)};
    cv::Mat K;
    c->camera_matrix.convertTo(K, CV_64F);
    in.fx = K.at<double>(0, 0);
    in.fy = K.at<double>(1, 1);
    in.cx = K.at<double>(0, 2);
    in.cy = K.at<double>(1, 2);
    cv::Mat D;
    c->distortion_coefficients.convertTo(D, CV_64F);
    D = D.reshape(1, 1);
    double* k[] = {&in.k1, &in.k2, &in.p1, &in.p2, &in.k3};
    for (int i = 0; i < 5; ++i) *k[i] = i < D.cols ? D.at<double>(i) : 0.0;
  }
  return success();
}

}  // namespace picker::calibration
