#pragma once
// Frames are named in variables: base_T_camera * camera_T_part maps part coordinates to base.
// Translations are in millimetres throughout the station.
#include <Eigen/Geometry>
#include <array>

namespace picker {

using Pose = Eigen::Isometry3d;

// Fixed-axis XYZ (roll about x, then pitch about y, then yaw about z, all about the fixed frame),
// degrees: R = Rz(rz) * Ry(ry) * Rx(rx). This is what the PLC register map and the config use.
inline Pose poseFromXyzRpyDeg(const Eigen::Vector3d& position_mm, const Eigen::Vector3d& rpy_deg) {
  const Eigen::Vector3d r = rpy_deg * M_PI / 180.0;
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  p.translation() = position_mm;
  return p;
}

inline Eigen::Vector3d rpyDegFromRotation(const Eigen::Matrix3d& R) {
  // Inverse of Rz*Ry*Rx; pitch in [-90, 90].
  const double ry = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  double rx, rz;
  if (std::abs(std::cos(ry)) > 1e-9) {
    rx = std::atan2(R(2, 1), R(2, 2));
    rz = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock: put everything in rz
    rx = 0.0;
    rz = std::atan2(-R(0, 1), R(1, 1));
  }
  return Eigen::Vector3d(rx, ry, rz) * 180.0 / M_PI;
}

// Matrices from ICP or calibration drift from SO(3); project back explicitly.
inline Eigen::Matrix3d orthonormalized(const Eigen::Matrix3d& R) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d out = svd.matrixU() * svd.matrixV().transpose();
  if (out.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    out = u * svd.matrixV().transpose();
  }
  return out;
}

inline double angleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

}  // namespace picker
