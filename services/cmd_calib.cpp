// picker calib intrinsics|handeye|twopoint|homography|sim-capture: calibrate, report how good the
// result is, and refuse a bad one (exit 1 with the reason). Results are OpenCV YAML that pickerd
// loads through camera.calibration_file.
#include <glob.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "calibration/calibration_file.hpp"
#include "calibration/hand_eye.hpp"
#include "calibration/intrinsics.hpp"
#include "calibration/pixel_to_world.hpp"
#include "calibration/pose_io.hpp"
#include "calibration/report.hpp"
#include "core/config.hpp"
#include "services/cli.hpp"
#include "sim/sim_cell.hpp"

const char* const picker::cli::kCalibUsage =
    "usage: picker calib intrinsics --images 'DIR/*.jpg' --board 9x6 --square-mm 25 --out FILE.yaml\n"
    "           [--target chessboard|charuco] [--marker-mm M] [--dictionary DICT_5X5_100]\n"
    "           [--fix-aspect-ratio] [--fix-principal-point] [--zero-tangential] [--rational-model]\n"
    "           [--drop-outliers] [--max-rms PX] [--min-views N] [--report FILE.txt] [--report-png FILE.png]\n"
    "       picker calib handeye --robot-poses FILE.yaml|csv (--board-poses FILE | --images 'GLOB'\n"
    "           --intrinsics FILE.yaml --board 9x6 --square-mm S) [--setup eye-to-hand|eye-in-hand]\n"
    "           [--unit mm|m] --out FILE.yaml      (or --pairs FILE.yml: T1_i robot, T2_i camera)\n"
    "           [--max-rotation-deg D] [--max-translation-mm T] [--no-refine]\n"
    "       picker calib twopoint --image FILE --robot-a X,Y --robot-b X,Y --out FILE.yaml\n"
    "           [--min-radius PX] [--max-radius PX]\n"
    "       picker calib homography --points FILE.csv (u,v,x_mm,y_mm per line) --out FILE.yaml [--max-rms MM]\n"
    "       picker calib sim-capture --out DIR [--poses N] [--seed N] [--config station.yaml]\n"
    "  Robot poses: x y z in mm and rx ry rz in degrees (fixed-axis XYZ), or a 4x4 matrix.\n";

namespace picker::cli {
namespace {
using namespace picker::calibration;

int fail(const std::string& what) {
  std::fprintf(stderr, "picker calib: %s\n", what.c_str());
  return 1;
}

int usage(const std::string& what) {
  if (!what.empty()) std::fprintf(stderr, "picker calib: %s\n", what.c_str());
  std::fputs(kCalibUsage, stderr);
  return 2;
}

std::vector<std::string> expand(const std::string& pattern) {
  std::vector<std::string> files;
  glob_t g{};
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0)
    for (size_t i = 0; i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
  ::globfree(&g);
  return files;  // glob sorts
}

bool parseBoard(const std::string& text, cv::Size& size) {
  int w = 0, h = 0;
  char x = 0;
  std::istringstream in(text);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || w < 2 || h < 2) return false;
  size = {w, h};
  return true;
}

bool parsePair(const std::string& text, cv::Point2d& p) {
  char comma = 0;
  std::istringstream in(text);
  return static_cast<bool>(in >> p.x >> comma >> p.y) && comma == ',';
}

std::string stem(const std::string& out) { return (std::filesystem::path(out).parent_path() / std::filesystem::path(out).stem()).string(); }

Status writeText(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return f ? success() : Status(Error{path + ": cannot write"});
}

Expected<BoardOptions> boardFrom(const ArgParser& a) {
  BoardOptions b;
  if (!parseBoard(a.get("--board", "9x6"), b.inner_corners)) return Error{"--board takes COLSxROWS, for example 9x6"};
  try {
    b.square_mm = std::stod(a.get("--square-mm", "25"));
    b.marker_mm = std::stod(a.get("--marker-mm", "0"));
  } catch (const std::exception&) {
    return Error{"--square-mm and --marker-mm take numbers"};
  }
  const std::string target = a.get("--target", "chessboard");
  if (target == "charuco")
    b.target = Target::kCharuco;
  else if (target != "chessboard")
    return Error{"--target must be chessboard or charuco, not '" + target + "'"};
  b.dictionary = a.get("--dictionary", b.dictionary);
  return b;
}

int intrinsics(const ArgParser& a) {
  if (!a.has("--images") || !a.has("--out")) return usage("intrinsics needs --images and --out");
  IntrinsicsOptions o;
  auto board = boardFrom(a);
  if (!board) return usage(board.error().message);
  o.board = *board;
  o.fix_aspect_ratio = a.has("--fix-aspect-ratio");
  o.fix_principal_point = a.has("--fix-principal-point");
  o.zero_tangential = a.has("--zero-tangential");
  o.rational_model = a.has("--rational-model");
  o.drop_outliers = a.has("--drop-outliers");
  try {
    o.max_rms_px = std::stod(a.get("--max-rms", "1.0"));
    o.min_views = std::stoi(a.get("--min-views", "6"));
  } catch (const std::exception&) {
    return usage("--max-rms and --min-views take numbers");
  }
  const auto files = expand(a.get("--images"));
  if (files.empty()) return fail("no image matches '" + a.get("--images") + "'");
  auto r = calibrateIntrinsics(files, o);
  if (!r) return fail(r.error().message);
  CalibrationFile c;
  c.kind = "intrinsics";
  c.image_size = r->image_size;
  c.camera_matrix = r->camera_matrix;
  c.distortion_coefficients = r->distortion_coefficients;
  c.rms_px = r->rms_px;
  c.flags = r->flags;
  for (const auto& v : r->views)
    if (v.used) c.per_view_errors_px.push_back(v.error_px);
  const std::string out = a.get("--out");
  if (auto s = writeCalibrationFile(out, c); !s) return fail(s.error().message);
  const std::string text = intrinsicsReport(*r);
  const std::string report = a.get("--report", stem(out) + "_report.txt");
  const std::string png = a.get("--report-png", stem(out) + "_report.png");
  if (auto s = writeText(report, text); !s) return fail(s.error().message);
  if (!cv::imwrite(png, intrinsicsPicture(*r, o.board))) return fail(png + ": cannot write");
  std::fputs(text.c_str(), stdout);
  std::printf("wrote %s, %s, %s\n", out.c_str(), report.c_str(), png.c_str());
  return 0;
}

// Board poses from images: the board found in each, its pose by PnP with the given intrinsics.
Expected<std::vector<Pose>> boardPosesFromImages(const std::vector<std::string>& files, const CalibrationFile& intr,
                                                 const BoardOptions& board, BoardObservations& observations) {
  std::vector<Pose> poses;
  observations.camera_matrix = cv::Matx33d(intr.camera_matrix);
  observations.distortion_coefficients = intr.distortion_coefficients.clone();
  for (const auto& f : files) {
    const cv::Mat gray = cv::imread(f, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) return Error{f + ": not a readable image"};
    std::vector<cv::Point2f> img;
    std::vector<cv::Point3f> obj;
    if (!detectBoard(gray, board, img, obj)) return Error{f + ": board not found (every hand-eye view needs it)"};
    cv::Mat rvec, tvec, R;
    if (!cv::solvePnP(obj, img, intr.camera_matrix, intr.distortion_coefficients, rvec, tvec, false, cv::SOLVEPNP_IPPE) ||
        !cv::solvePnP(obj, img, intr.camera_matrix, intr.distortion_coefficients, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE))
      return Error{f + ": no board pose"};
    cv::Rodrigues(rvec, R);
    observations.object_points.push_back(obj);
    observations.image_points.push_back(img);
    cv::Mat T = cv::Mat::eye(4, 4, CV_64F);
    R.copyTo(T(cv::Rect(0, 0, 3, 3)));
    tvec.copyTo(T(cv::Rect(3, 0, 1, 3)));
    poses.push_back(toPose(T));
  }
  return poses;
}

int handeye(const ArgParser& a) {
  if (!a.has("--out")) return usage("handeye needs --out");
  const std::string unit = a.get("--unit", a.has("--pairs") ? "m" : "mm");
  if (unit != "mm" && unit != "m") return usage("--unit must be mm or m");
  const double unit_mm = unit == "m" ? 1000.0 : 1.0;
  HandEyeOptions o;
  const std::string setup = a.get("--setup", "eye-to-hand");
  if (setup == "eye-in-hand")
    o.setup = HandEyeSetup::kEyeInHand;
  else if (setup != "eye-to-hand")
    return usage("--setup must be eye-to-hand or eye-in-hand");
  o.refine = !a.has("--no-refine");
  try {
    o.max_rms_rotation_deg = std::stod(a.get("--max-rotation-deg", "1.0"));
    o.max_rms_translation_mm = std::stod(a.get("--max-translation-mm", "5.0"));
  } catch (const std::exception&) {
    return usage("--max-rotation-deg and --max-translation-mm take numbers");
  }
  std::vector<Pose> robot, boards;
  CalibrationFile c;
  if (a.has("--pairs")) {
    auto p = readPairsFile(a.get("--pairs"), unit_mm);
    if (!p) return fail(p.error().message);
    robot = p->base_T_flange;
    boards = p->camera_T_board;
  } else {
    if (!a.has("--robot-poses")) return usage("handeye needs --robot-poses (or --pairs)");
    auto r = readPoseFile(a.get("--robot-poses"), unit_mm);
    if (!r) return fail(r.error().message);
    robot = *r;
    if (a.has("--board-poses")) {
      auto b = readPoseFile(a.get("--board-poses"), unit_mm);
      if (!b) return fail(b.error().message);
      boards = *b;
    } else {
      if (!a.has("--images") || !a.has("--intrinsics")) return usage("handeye needs --board-poses, or --images and --intrinsics");
      auto intr = readCalibrationFile(a.get("--intrinsics"));
      if (!intr) return fail(intr.error().message);
      if (intr->camera_matrix.empty()) return fail(a.get("--intrinsics") + ": no camera_matrix");
      auto board = boardFrom(a);
      if (!board) return usage(board.error().message);
      const auto files = expand(a.get("--images"));
      if (files.size() != robot.size())
        return fail(std::to_string(files.size()) + " images match '" + a.get("--images") + "' but there are " +
                    std::to_string(robot.size()) + " robot poses");
      auto b = boardPosesFromImages(files, *intr, *board, o.observations);
      if (!b) return fail(b.error().message);
      boards = *b;
      c = *intr;  // the output carries the intrinsics too
    }
  }
  auto r = calibrateHandEye(robot, boards, o);
  if (!r) return fail(r.error().message);
  c.kind = "handeye";
  c.setup = name(o.setup);
  c.method = r->best.method;
  if (o.setup == HandEyeSetup::kEyeToHand) {
    c.base_T_camera = r->best.camera;
    c.flange_T_board = r->best.board;
  } else {
    c.flange_T_camera = r->best.camera;
    c.base_T_board = r->best.board;
  }
  c.rms_rotation_deg = r->best.rms_rotation_deg;
  c.rms_translation_mm = r->best.rms_translation_mm;
  const std::string out = a.get("--out");
  if (auto s = writeCalibrationFile(out, c); !s) return fail(s.error().message);
  const std::string text = handEyeReport(*r, o.setup);
  const std::string report = a.get("--report", stem(out) + "_report.txt");
  const std::string png = a.get("--report-png", stem(out) + "_report.png");
  if (auto s = writeText(report, text); !s) return fail(s.error().message);
  if (!cv::imwrite(png, handEyePicture(*r))) return fail(png + ": cannot write");
  std::fputs(text.c_str(), stdout);
  std::printf("wrote %s, %s, %s\n", out.c_str(), report.c_str(), png.c_str());
  return 0;
}

int twopoint(const ArgParser& a) {
  cv::Point2d wa, wb;
  if (!a.has("--image") || !a.has("--out")) return usage("twopoint needs --image and --out");
  if (!parsePair(a.get("--robot-a"), wa) || !parsePair(a.get("--robot-b"), wb))
    return usage("--robot-a and --robot-b take X,Y in mm");
  CircleOptions co;
  try {
    co.min_radius_px = std::stod(a.get("--min-radius", "5"));
    co.max_radius_px = std::stod(a.get("--max-radius", "200"));
  } catch (const std::exception&) {
    return usage("--min-radius and --max-radius take numbers");
  }
  const cv::Mat gray = cv::imread(a.get("--image"), cv::IMREAD_GRAYSCALE);
  if (gray.empty()) return fail(a.get("--image") + ": not a readable image");
  auto marks = findTwoMarks(gray, co);
  if (!marks) return fail(marks.error().message);
  auto r = twoPoint(marks->first, wa, marks->second, wb);
  if (!r) return fail(r.error().message);
  CalibrationFile c;
  c.kind = "twopoint";
  c.image_size = gray.size();
  c.pixel_to_world = (cv::Mat_<double>(3, 3) << r->xbar, 0, r->x_range, 0, r->ybar, r->y_range, 0, 0, 1);
  c.rms_mm = 0;  // two points fit exactly; check with a third point
  if (auto s = writeCalibrationFile(a.get("--out"), c); !s) return fail(s.error().message);
  std::printf("mark A at pixel (%.2f, %.2f) = robot (%.2f, %.2f) mm\nmark B at pixel (%.2f, %.2f) = robot (%.2f, %.2f) mm\n"
              "xbar %.5f mm/px, ybar %.5f mm/px, x_range %.3f mm, y_range %.3f mm (Eq. 3-4)\n"
              "two points fit exactly: check the mapping at a third point before production\nwrote %s\n",
              marks->first.x, marks->first.y, wa.x, wa.y, marks->second.x, marks->second.y, wb.x, wb.y, r->xbar, r->ybar,
              r->x_range, r->y_range, a.get("--out").c_str());
  return 0;
}

int homographyCmd(const ArgParser& a) {
  if (!a.has("--points") || !a.has("--out")) return usage("homography needs --points and --out");
  std::ifstream in(a.get("--points"));
  if (!in) return fail(a.get("--points") + ": cannot read");
  std::vector<cv::Point2d> px, world;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto n = numbersOnLine(line);
    if (n && n->empty()) continue;
    if (!n || n->size() != 4) {
      if (number == 1) continue;  // header
      return fail(a.get("--points") + ":" + std::to_string(number) + ": expected u,v,x_mm,y_mm");
    }
    const double u = (*n)[0], v = (*n)[1], x = (*n)[2], y = (*n)[3];
    px.emplace_back(u, v);
    world.emplace_back(x, y);
  }
  HomographyOptions o;
  try {
    o.max_rms_mm = std::stod(a.get("--max-rms", "2.0"));
  } catch (const std::exception&) {
    return usage("--max-rms takes a number");
  }
  auto r = homography(px, world, o);
  if (!r) return fail(r.error().message);
  CalibrationFile c;
  c.kind = "homography";
  c.pixel_to_world = r->H;
  c.rms_mm = r->rms_mm;
  if (auto s = writeCalibrationFile(a.get("--out"), c); !s) return fail(s.error().message);
  std::printf("homography from %zu points: RMS %.3f mm, max %.3f mm\n", px.size(), r->rms_mm, r->max_mm);
  for (size_t i = 0; i < px.size(); ++i)
    std::printf("  (%.1f, %.1f) px -> %.3f mm off\n", px[i].x, px[i].y, r->errors_mm[i]);
  std::printf("wrote %s\n", a.get("--out").c_str());
  return 0;
}

// The sim robot holds a chessboard on its flange at N poses under the sim camera; writes the
// intensity images, the robot poses and the camera's nominal intrinsics, ready for
// `picker calib handeye`.
int simCapture(const ArgParser& a) {
  if (!a.has("--out")) return usage("sim-capture needs --out");
  auto config = loadStationConfig(a.get("--config", PICKER_DEFAULT_CONFIG));
  if (!config) return fail(config.error().message);
  int n = 0, seed = 0;
  try {
    n = std::stoi(a.get("--poses", "20"));
    seed = std::stoi(a.get("--seed", "1"));
  } catch (const std::exception&) {
    return usage("--poses and --seed take integers");
  }
  const std::string out = a.get("--out");
  std::filesystem::create_directories(out);
  sim::SimCell cell(config.value());
  cell.generate(config->sim.scenario, 0, 0, static_cast<uint64_t>(seed));
  const sim::BoardSpec spec{9, 6, 30};
  // The board 40 mm beyond the flange, facing back along the flange's z (up, towards the camera).
  const Pose flange_T_board = poseFromXyzRpyDeg({15, -10, 40}, {180, 0, 3});
  const Pose base_T_camera = config->camera.mount_base_T_camera;
  const Eigen::Vector3d below_camera = base_T_camera * Eigen::Vector3d(0, 0, 600);
  std::mt19937_64 rng(static_cast<uint64_t>(seed));
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Pose> poses;
  int attempts = 0;
  while (static_cast<int>(poses.size()) < n && attempts++ < n * 20) {
    const Pose base_T_flange = poseFromXyzRpyDeg(below_camera + Eigen::Vector3d(120 * u(rng), 90 * u(rng), 120 * u(rng)),
                                                 {180 + 25 * u(rng), 25 * u(rng), 20 * u(rng)});
    cell.setBoard(base_T_flange * flange_T_board, spec);
    const auto frame = cell.render(true, static_cast<uint64_t>(seed) * 1000 + static_cast<uint64_t>(attempts));
    cv::Mat ir(frame.height, frame.width, CV_16UC1, const_cast<uint16_t*>(frame.intensity.data())), ir8;
    cv::normalize(ir, ir8, 0, 255, cv::NORM_MINMAX, CV_8U);
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(ir8, cv::Size(spec.inner_cols, spec.inner_rows), corners)) continue;
    char name[64];
    std::snprintf(name, sizeof name, "/view%02zu.png", poses.size());
    cv::imwrite(out + name, ir8);
    poses.push_back(base_T_flange);
  }
  if (static_cast<int>(poses.size()) < n) return fail("the board was seen in only " + std::to_string(poses.size()) + " poses");
  if (auto s = writePoseFile(out + "/robot_poses.yaml", poses); !s) return fail(s.error().message);
  CalibrationFile intr;
  intr.kind = "intrinsics";
  const auto& k = config->camera.intrinsics;
  intr.image_size = {k.width, k.height};
  intr.camera_matrix = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  intr.distortion_coefficients = (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
  intr.rms_px = 0;
  if (auto s = writeCalibrationFile(out + "/intrinsics.yaml", intr); !s) return fail(s.error().message);
  std::printf("%s: %d views of a %dx%d board (%.0f mm squares), robot_poses.yaml, intrinsics.yaml (the camera's own)\n",
              out.c_str(), n, spec.inner_cols, spec.inner_rows, spec.square_mm);
  return 0;
}

}  // namespace

int calib(const Args& args) {
  ArgParser a(args, {"--fix-aspect-ratio", "--fix-principal-point", "--zero-tangential", "--rational-model",
                     "--drop-outliers", "--no-refine"});
  if (!a.error().empty()) return usage(a.error());
  const std::string what = a.positional().empty() ? "" : a.positional()[0];
  if (what == "intrinsics") return intrinsics(a);
  if (what == "handeye") return handeye(a);
  if (what == "twopoint") return twopoint(a);
  if (what == "homography") return homographyCmd(a);
  if (what == "sim-capture") return simCapture(a);
  return usage(what.empty() ? "" : "unknown calib step '" + what + "'");
}

}  // namespace picker::cli
