#include "calibration/hand_eye.hpp"

#include <opencv2/calib3d.hpp>
#include <Eigen/Eigenvalues>
#include <opencv2/core/eigen.hpp>
#include <unsupported/Eigen/NonLinearOptimization>
#include <unsupported/Eigen/NumericalDiff>

#include <chrono>
#include <cmath>

#include "calibration/stats.hpp"

namespace picker::calibration {
namespace {

constexpr double kDeg = 180.0 / M_PI;

// Fresh matrices every call: eigen2cv writes into an existing buffer of the right shape.
void toCv(const Pose& p, cv::Mat& R, cv::Mat& t) {
  const Eigen::Matrix3d r = p.linear();
  const Eigen::Vector3d v = p.translation();
  R = cv::Mat();
  t = cv::Mat();
  cv::eigen2cv(r, R);
  cv::eigen2cv(v, t);
}

Pose fromCv(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Matrix3d r;
  Eigen::Vector3d v;
  cv::cv2eigen(R, r);
  cv::cv2eigen(t, v);
  Pose p = Pose::Identity();
  p.linear() = orthonormalized(r);
  p.translation() = v;
  return p;
}

// Chordal mean of rotations and mean of translations.
Pose meanPose(const std::vector<Pose>& poses) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const auto& p : poses) {
    sum += p.linear();
    t += p.translation();
  }
  Pose m = Pose::Identity();
  m.linear() = orthonormalized(sum);
  m.translation() = t / static_cast<double>(poses.size());
  return m;
}

// The error of one pose's chain as a twist-like 6-vector (rotation vector, translation).
Eigen::Matrix<double, 6, 1> chainError(const Pose& camera, const Pose& board, const Pose& base_T_flange,
                                       const Pose& camera_T_board, HandEyeSetup setup) {
  Pose e;
  if (setup == HandEyeSetup::kEyeToHand)  // (base_T_flange * flange_T_board)^-1 * base_T_camera * camera_T_board
    e = (base_T_flange * board).inverse() * camera * camera_T_board;
  else  // base_T_board^-1 * base_T_flange * flange_T_camera * camera_T_board
    e = board.inverse() * base_T_flange * camera * camera_T_board;
  const Eigen::AngleAxisd aa(e.linear());
  Eigen::Matrix<double, 6, 1> out;
  out.head<3>() = aa.axis() * aa.angle();
  out.tail<3>() = e.translation();
  return out;
}

Pose perturbed(const Pose& p, const double* d) {
  const Eigen::Vector3d w(d[0], d[1], d[2]);
  Pose dp = Pose::Identity();
  if (w.norm() > 0) dp.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  dp.translation() = Eigen::Vector3d(d[3], d[4], d[5]);
  return p * dp;
}

// What Eigen's LevenbergMarquardt and NumericalDiff ask of a functor; 12 unknowns (two 6-DoF
// corrections).
struct LmFunctor {
  using Scalar = double;
  using InputType = Eigen::VectorXd;
  using ValueType = Eigen::VectorXd;
  using JacobianType = Eigen::MatrixXd;
  enum { InputsAtCompileTime = Eigen::Dynamic, ValuesAtCompileTime = Eigen::Dynamic };
  int inputs() const { return 12; }
};

struct RefineFunctor : LmFunctor {
  const std::vector<Pose>* flange;
  const std::vector<Pose>* boards;
  Pose camera0, board0;
  HandEyeSetup setup;
  double w_rot, w_trans;
  int values() const { return static_cast<int>(flange->size()) * 6; }
  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& f) const {
    const Pose camera = perturbed(camera0, x.data());
    const Pose board = perturbed(board0, x.data() + 6);
    for (size_t i = 0; i < flange->size(); ++i) {
      const auto e = chainError(camera, board, (*flange)[i], (*boards)[i], setup);
      f.segment<3>(static_cast<long>(i) * 6) = e.head<3>() * w_rot;
      f.segment<3>(static_cast<long>(i) * 6 + 3) = e.tail<3>() * w_trans;
    }
    return 0;
  }
};

// Corner reprojection through the chain: camera_T_board_i predicted from the two unknowns.
struct ReprojectionFunctor : LmFunctor {
  const std::vector<Pose>* flange;
  const BoardObservations* obs;
  const std::vector<int>* index;  // which observation belongs to each pose
  Pose camera0, board0;
  HandEyeSetup setup;
  int count = 0;
  int values() const { return count; }
  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& f) const {
    const Pose camera = perturbed(camera0, x.data());
    const Pose board = perturbed(board0, x.data() + 6);
    int k = 0;
    for (size_t i = 0; i < flange->size(); ++i) {
      const Pose& fl = (*flange)[i];
      const Pose camera_T_board = setup == HandEyeSetup::kEyeToHand ? camera.inverse() * fl * board
                                                                    : (fl * camera).inverse() * board;
      const auto j = static_cast<size_t>((*index)[i]);
      const Eigen::Matrix3d R = camera_T_board.linear();
      cv::Matx33d Rc;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) Rc(a, b) = R(a, b);
      cv::Vec3d rvec, tvec(camera_T_board.translation().x(), camera_T_board.translation().y(),
                           camera_T_board.translation().z());
      cv::Rodrigues(Rc, rvec);
      // In double throughout: the numerical Jacobian's steps are far below float resolution.
      const std::vector<cv::Point3d> object(obs->object_points[j].begin(), obs->object_points[j].end());
      std::vector<cv::Point2d> projected;
      cv::projectPoints(object, rvec, tvec, obs->camera_matrix, obs->distortion_coefficients, projected);
      for (size_t p = 0; p < projected.size(); ++p) {
        f(k++) = projected[p].x - obs->image_points[j][p].x;
        f(k++) = projected[p].y - obs->image_points[j][p].y;
      }
    }
    return 0;
  }
};

}  // namespace

const char* name(HandEyeSetup s) { return s == HandEyeSetup::kEyeToHand ? "eye-to-hand" : "eye-in-hand"; }

HandEyeSolution evaluate(std::string method, const Pose& camera, const Pose& board,
                         const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                         const HandEyeOptions& o) {
  HandEyeSolution s;
  s.method = std::move(method);
  s.camera = camera;
  s.board = board;
  const double w_rot = kDeg / o.rotation_sigma_deg, w_trans = 1.0 / o.translation_sigma_mm;
  double sr = 0, st = 0;
  for (size_t i = 0; i < base_T_flange.size(); ++i) {
    const auto e = chainError(camera, board, base_T_flange[i], camera_T_board[i], o.setup);
    PoseResidual r{e.head<3>().norm() * kDeg, e.tail<3>().norm()};
    sr += r.rotation_deg * r.rotation_deg;
    st += r.translation_mm * r.translation_mm;
    s.cost += e.head<3>().squaredNorm() * w_rot * w_rot + e.tail<3>().squaredNorm() * w_trans * w_trans;
    s.residuals.push_back(r);
  }
  const double n = static_cast<double>(std::max<size_t>(1, base_T_flange.size()));
  s.rms_rotation_deg = std::sqrt(sr / n);
  s.rms_translation_mm = std::sqrt(st / n);
  return s;
}

namespace {
Expected<HandEyeResult> solve(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                              const HandEyeOptions& o, const std::vector<int>* index);
}  // namespace

Expected<HandEyeResult> calibrateHandEye(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                                         const HandEyeOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!o.observations.empty() && o.observations.image_points.size() != base_T_flange.size())
    return Error{"hand-eye: " + std::to_string(o.observations.image_points.size()) + " corner sets for " +
                 std::to_string(base_T_flange.size()) + " poses"};
  std::vector<int> all(base_T_flange.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  auto first = solve(base_T_flange, camera_T_board, o, &all);
  if (!first) return first;
  HandEyeResult result = std::move(first.value());
  result.outlier.assign(base_T_flange.size(), false);
  if (o.reject_outliers) {
    std::vector<double> rot, trans;
    for (const auto& r : result.best.residuals) {
      rot.push_back(r.rotation_deg);
      trans.push_back(r.translation_mm);
    }
    const double rot_limit = std::max(o.outlier_factor * median(rot), o.outlier_min_deg);
    const double trans_limit = std::max(o.outlier_factor * median(trans), o.outlier_min_mm);
    std::vector<Pose> kept_flange, kept_board;
    std::vector<int> kept_index;
    for (size_t i = 0; i < base_T_flange.size(); ++i) {
      const auto& r = result.best.residuals[i];
      result.outlier[i] = r.rotation_deg > rot_limit || r.translation_mm > trans_limit;
      if (!result.outlier[i]) {
        kept_flange.push_back(base_T_flange[i]);
        kept_board.push_back(camera_T_board[i]);
        kept_index.push_back(static_cast<int>(i));
      }
    }
    if (kept_flange.size() < base_T_flange.size()) {
      auto second = solve(kept_flange, kept_board, o, &kept_index);
      if (!second) return Error{second.error().message + " (after leaving out " +
                                std::to_string(base_T_flange.size() - kept_flange.size()) + " outlier poses)"};
      const auto outliers = result.outlier;
      result = std::move(second.value());
      result.outlier = outliers;
    }
  }
  result.used_poses = 0;
  for (bool out : result.outlier) result.used_poses += out ? 0 : 1;
  result.residuals = evaluate(result.best.method, result.best.camera, result.best.board, base_T_flange, camera_T_board, o).residuals;
  result.elapsed_ms = millisSince(t0);
  if (result.best.rms_rotation_deg > o.max_rms_rotation_deg || result.best.rms_translation_mm > o.max_rms_translation_mm) {
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "hand-eye: residuals %.3f deg / %.2f mm RMS are over the limits %.3f deg / %.2f mm: refusing this "
                  "calibration (check that robot and board poses pair up, and their units)",
                  result.best.rms_rotation_deg, result.best.rms_translation_mm, o.max_rms_rotation_deg,
                  o.max_rms_translation_mm);
    return Error{msg};
  }
  return result;
}

namespace {
// Degenerate motion: the relative rotations of the flange must be large and about several axes.
Status checkMotion(const std::vector<Pose>& base_T_flange, const HandEyeOptions& o) {
  const size_t n = base_T_flange.size();
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  double max_angle = 0, weight = 0;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      const Eigen::AngleAxisd aa((base_T_flange[i].inverse() * base_T_flange[j]).linear());
      max_angle = std::max(max_angle, aa.angle() * kDeg);
      if (aa.angle() * kDeg < 2.0) continue;
      scatter += aa.axis() * aa.axis().transpose();
      weight += 1;
    }
  if (max_angle < o.min_rotation_deg) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "hand-eye: degenerate motion: the flange turns at most %.1f deg between poses (need %.1f)",
                  max_angle, o.min_rotation_deg);
    return Error{msg};
  }
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter / weight).eigenvalues();  // ascending
  if (ev(1) < o.min_axis_spread) {
    char msg[200];
    std::snprintf(msg, sizeof msg,
                  "hand-eye: degenerate motion: the flange rotates about one axis only (axis spread %.4f, need %.4f); "
                  "tilt the flange about two different axes between poses", ev(1), o.min_axis_spread);
    return Error{msg};
  }
  return success();
}

// Every closed-form solver OpenCV has, each evaluated on the poses, into result.methods.
void closedFormSolutions(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                         const HandEyeOptions& o, HandEyeResult& result) {
  const size_t n = base_T_flange.size();
  // AX = XB: OpenCV's eye-in-hand form. For eye-to-hand the robot poses go in inverted and the
  // answer is base_T_camera.
  std::vector<cv::Mat> R_robot, t_robot, R_cam, t_cam, R_robot_inv, t_robot_inv;
  for (size_t i = 0; i < n; ++i) {
    cv::Mat R, t;
    toCv(base_T_flange[i], R, t);
    R_robot.push_back(R);
    t_robot.push_back(t);
    toCv(base_T_flange[i].inverse(), R, t);
    R_robot_inv.push_back(R);
    t_robot_inv.push_back(t);
    toCv(camera_T_board[i], R, t);
    R_cam.push_back(R);
    t_cam.push_back(t);
  }
  const bool to_hand = o.setup == HandEyeSetup::kEyeToHand;
  const std::pair<cv::HandEyeCalibrationMethod, const char*> axxb[] = {
      {cv::CALIB_HAND_EYE_TSAI, "tsai"},       {cv::CALIB_HAND_EYE_PARK, "park"},
      {cv::CALIB_HAND_EYE_HORAUD, "horaud"},   {cv::CALIB_HAND_EYE_ANDREFF, "andreff"},
      {cv::CALIB_HAND_EYE_DANIILIDIS, "daniilidis"}};
  for (const auto& [method, label] : axxb) {
    cv::Mat R, t;
    try {
      cv::calibrateHandEye(to_hand ? R_robot_inv : R_robot, to_hand ? t_robot_inv : t_robot, R_cam, t_cam, R, t, method);
    } catch (const cv::Exception&) {
      continue;
    }
    if (R.empty() || !cv::checkRange(R) || !cv::checkRange(t)) continue;
    const Pose camera = fromCv(R, t);
    // The other unknown, averaged over the poses.
    std::vector<Pose> boards;
    for (size_t i = 0; i < n; ++i) {
      const Pose& f = base_T_flange[i];
      const Pose& c = camera_T_board[i];
      boards.push_back(to_hand ? f.inverse() * camera * c : f * camera * c);
    }
    result.methods.push_back(evaluate(label, camera, meanPose(boards), base_T_flange, camera_T_board, o));
  }
  // AX = ZB: A = camera_T_board_i, B = the robot pose, solved for both unknowns at once.
  //   eye-to-hand: camera_T_board_i * board_T_flange = camera_T_base * base_T_flange_i
  //   eye-in-hand: camera_T_board_i * board_T_base = camera_T_flange * flange_T_base_i
  const std::pair<cv::RobotWorldHandEyeCalibrationMethod, const char*> axzb[] = {
      {cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "shah"}, {cv::CALIB_ROBOT_WORLD_HAND_EYE_LI, "li"}};
  for (const auto& [method, label] : axzb) {
    cv::Mat Rx, tx, Rz, tz;
    try {
      cv::calibrateRobotWorldHandEye(R_cam, t_cam, to_hand ? R_robot : R_robot_inv, to_hand ? t_robot : t_robot_inv, Rx, tx,
                                     Rz, tz, method);
    } catch (const cv::Exception&) {
      continue;
    }
    if (Rx.empty() || !cv::checkRange(Rx) || !cv::checkRange(tx) || !cv::checkRange(Rz) || !cv::checkRange(tz)) continue;
    const Pose X = fromCv(Rx, tx), Z = fromCv(Rz, tz);
    const Pose camera = Z.inverse();  // base_T_camera or flange_T_camera
    const Pose board = X.inverse();      // flange_T_board or base_T_board
    result.methods.push_back(evaluate(label, camera, board, base_T_flange, camera_T_board, o));
  }
}

// The best solution refined on the board's corners in the images (bundle adjustment), taken when
// it reprojects them better.
void refineOnCorners(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board, const HandEyeOptions& o,
                     const std::vector<int>& index, HandEyeResult& result) {
  ReprojectionFunctor f;
  f.flange = &base_T_flange;
  f.obs = &o.observations;
  f.index = &index;
  f.camera0 = result.best.camera;
  f.board0 = result.best.board;
  f.setup = o.setup;
  for (size_t i = 0; i < base_T_flange.size(); ++i)
    f.count += 2 * static_cast<int>(o.observations.image_points[static_cast<size_t>(index[i])].size());
  Eigen::NumericalDiff<ReprojectionFunctor> numeric(f);
  Eigen::LevenbergMarquardt<Eigen::NumericalDiff<ReprojectionFunctor>> lm(numeric);
  lm.parameters.maxfev = 5000;
  lm.parameters.xtol = 1e-12;
  lm.parameters.ftol = 1e-12;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(12);
  Eigen::VectorXd before(f.count), after(f.count);
  f(x, before);
  lm.minimize(x);
  f(x, after);
  HandEyeSolution refined = evaluate(result.best.method + "+ba", perturbed(f.camera0, x.data()), perturbed(f.board0, x.data() + 6),
                                     base_T_flange, camera_T_board, o);
  refined.rms_reprojection_px = std::sqrt(after.squaredNorm() / (f.count / 2));
  result.best.rms_reprojection_px = std::sqrt(before.squaredNorm() / (f.count / 2));
  if (after.squaredNorm() < before.squaredNorm()) {
    result.best = refined;
    result.refined = true;
  }
}

// The best solution refined on the poses' residuals, weighted by their sigmas, taken when it
// costs less.
void refineOnPoses(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board, const HandEyeOptions& o,
                   HandEyeResult& result) {
  RefineFunctor f;
  f.flange = &base_T_flange;
  f.boards = &camera_T_board;
  f.camera0 = result.best.camera;
  f.board0 = result.best.board;
  f.setup = o.setup;
  f.w_rot = kDeg / o.rotation_sigma_deg;
  f.w_trans = 1.0 / o.translation_sigma_mm;
  Eigen::NumericalDiff<RefineFunctor> numeric(f);
  Eigen::LevenbergMarquardt<Eigen::NumericalDiff<RefineFunctor>> lm(numeric);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(12);
  lm.minimize(x);
  HandEyeSolution refined = evaluate(result.best.method + "+lm", perturbed(f.camera0, x.data()), perturbed(f.board0, x.data() + 6),
                                     base_T_flange, camera_T_board, o);
  if (refined.cost < result.best.cost) {
    result.best = refined;
    result.refined = true;
  }
}

Expected<HandEyeResult> solve(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                              const HandEyeOptions& o, const std::vector<int>* index) {
  if (base_T_flange.size() != camera_T_board.size())
    return Error{"hand-eye: " + std::to_string(base_T_flange.size()) + " robot poses but " +
                 std::to_string(camera_T_board.size()) + " board poses"};
  const int n = static_cast<int>(base_T_flange.size());
  if (n < std::max(3, o.min_poses))
    return Error{"hand-eye: too few poses: " + std::to_string(n) + ", at least " + std::to_string(std::max(3, o.min_poses)) +
                 " needed"};
  if (auto motion = checkMotion(base_T_flange, o); !motion) return motion.error();
  HandEyeResult result;
  closedFormSolutions(base_T_flange, camera_T_board, o, result);
  if (result.methods.empty()) return Error{"hand-eye: every method failed on these poses"};
  const HandEyeSolution* best = &result.methods.front();
  for (const auto& m : result.methods)
    if (m.cost < best->cost) best = &m;
  result.best = *best;
  result.chosen_method = best->method;
  if (o.refine && !o.observations.empty() && index) refineOnCorners(base_T_flange, camera_T_board, o, *index, result);
  else if (o.refine) refineOnPoses(base_T_flange, camera_T_board, o, result);
  return result;
}
}  // namespace

}  // namespace picker::calibration
