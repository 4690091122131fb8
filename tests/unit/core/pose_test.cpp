#include <gtest/gtest.h>

#include <random>

#include "core/pose.hpp"

namespace picker {
namespace {

TEST(Pose, RpyRoundTripsAwayFromGimbalLock) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-179, 179), p(-89, 89);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d rpy(u(rng), p(rng), u(rng));
    const Pose T = poseFromXyzRpyDeg({1, 2, 3}, rpy);
    const Eigen::Vector3d back = rpyDegFromRotation(T.linear());
    const Pose T2 = poseFromXyzRpyDeg({1, 2, 3}, back);
    EXPECT_TRUE(T.isApprox(T2, 1e-9));
  }
}

TEST(Pose, FixedAxisXyzConvention) {
  // rx = 90: y goes to z.
  const Pose T = poseFromXyzRpyDeg({0, 0, 0}, {90, 0, 0});
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitZ(), 1e-12));
  // rz after rx: R = Rz * Rx.
  const Pose U = poseFromXyzRpyDeg({0, 0, 0}, {90, 0, 90});
  EXPECT_TRUE((U.linear() * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_TRUE((U.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(Pose, InverseComposesToIdentity) {
  const Pose T = poseFromXyzRpyDeg({10, -20, 30}, {15, -40, 170});
  EXPECT_TRUE((T * T.inverse()).isApprox(Pose::Identity(), 1e-12));
}

TEST(Pose, OrthonormalizedProjectsOntoSO3) {
  Eigen::Matrix3d R = poseFromXyzRpyDeg({0, 0, 0}, {10, 20, 30}).linear();
  R(0, 1) += 0.01;
  const Eigen::Matrix3d Q = orthonormalized(R);
  EXPECT_TRUE((Q * Q.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  EXPECT_NEAR(Q.determinant(), 1.0, 1e-12);
  EXPECT_LT((Q - R).norm(), 0.02);
}

}  // namespace
}  // namespace picker
