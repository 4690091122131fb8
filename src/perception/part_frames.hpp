#pragma once
// Frames of a part shared by its model (part_model.cpp) and its registration (registration.cpp):
// the principal axes of a set of points, and the end-for-end turn of a rotationally symmetric part.
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/pose.hpp"

namespace picker::perception {

// The axes of the points' scatter, largest first, as a right-handed frame; their mean and, where
// asked, the scatter along each axis.
inline Eigen::Matrix3d principalAxes(const std::vector<Eigen::Vector3d>& pts, Eigen::Vector3d* mean_out,
                              Eigen::Vector3d* eigenvalues = nullptr) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(std::max<size_t>(1, pts.size()));
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d axes;
  axes << es.eigenvectors().col(2), es.eigenvectors().col(1), es.eigenvectors().col(0);  // largest first
  if (axes.determinant() < 0) axes.col(2) *= -1;
  if (mean_out) *mean_out = mean;
  if (eigenvalues) *eigenvalues = Eigen::Vector3d(es.eigenvalues()[2], es.eigenvalues()[1], es.eigenvalues()[0]);
  return axes;
}

// A rotationally symmetric part turned end for end: half a turn about x through its centroid.
inline Pose endForEnd(const Eigen::Vector3d& centroid) {
  Pose part_T_flipped = Pose::Identity();
  part_T_flipped.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  part_T_flipped.translation() = centroid - part_T_flipped.linear() * centroid;
  return part_T_flipped;
}

}  // namespace picker::perception
