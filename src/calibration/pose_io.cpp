#include "calibration/pose_io.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>

namespace picker::calibration {
namespace {

Expected<Pose> fromNumbers(const std::vector<double>& v, double unit_mm, const std::string& where) {
  Pose p = Pose::Identity();
  if (v.size() == 6) {
    p = poseFromXyzRpyDeg(Eigen::Vector3d(v[0], v[1], v[2]) * unit_mm, {v[3], v[4], v[5]});
  } else if (v.size() == 16) {
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = v[static_cast<size_t>(r * 4 + c)];
      p.translation()(r) = v[static_cast<size_t>(r * 4 + 3)] * unit_mm;
    }
    if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
      return Error{where + ": the 3x3 part is not a rotation"};
    p.linear() = orthonormalized(R);
  } else {
    return Error{where + ": " + std::to_string(v.size()) + " numbers; a pose is 6 (x y z mm, rx ry rz deg) or 16 (4x4)"};
  }
  return p;
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::optional<std::vector<double>> numbersOnLine(std::string line) {
  if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
  for (char& ch : line)
    if (ch == ',' || ch == ';' || ch == '\t') ch = ' ';
  std::istringstream words(line);
  std::vector<double> v;
  std::string w;
  while (words >> w) {
    try {
      size_t used = 0;
      v.push_back(std::stod(w, &used));
      if (used != w.size()) return std::nullopt;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return v;
}

Expected<std::vector<Pose>> readPoseFile(const std::string& path, double unit_mm) {
  std::ifstream in(path);
  if (!in) return Error{path + ": cannot read"};
  std::vector<Pose> poses;
  if (endsWith(path, ".csv") || endsWith(path, ".txt")) {
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
      ++number;
      const auto v = numbersOnLine(line);
      if (v && v->empty()) continue;
      if (!v) {
        if (poses.empty() && number == 1) continue;  // a header line
        return Error{path + ":" + std::to_string(number) + ": not a list of numbers"};
      }
      auto p = fromNumbers(*v, unit_mm, path + ":" + std::to_string(number));
      if (!p) return p.error();
      poses.push_back(*p);
    }
    return poses;
  }
  try {
    const YAML::Node root = YAML::LoadFile(path);
    const YAML::Node list = root["poses"];
    if (!list || !list.IsSequence()) return Error{path + ": no 'poses' list"};
    for (size_t i = 0; i < list.size(); ++i) {
      const YAML::Node n = list[i];
      const std::string where = path + ":" + std::to_string(n.Mark().line + 1) + ": poses[" + std::to_string(i) + "]";
      std::vector<double> v;
      if (n["matrix"]) {
        v = n["matrix"].as<std::vector<double>>();
      } else if (n["position_mm"] && n["rpy_deg"]) {
        v = n["position_mm"].as<std::vector<double>>();
        if (v.size() != 3) return Error{where + ": position_mm needs 3 numbers"};
        const auto r = n["rpy_deg"].as<std::vector<double>>();
        if (r.size() != 3) return Error{where + ": rpy_deg needs 3 numbers"};
        v.insert(v.end(), r.begin(), r.end());
      } else {
        return Error{where + ": needs position_mm and rpy_deg, or matrix"};
      }
      auto p = fromNumbers(v, unit_mm, where);
      if (!p) return p.error();
      poses.push_back(*p);
    }
  } catch (const YAML::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  return poses;
}

Status writePoseFile(const std::string& path, const std::vector<Pose>& poses) {
  std::ofstream out(path);
  if (!out) return Error{path + ": cannot write"};
  out << "# base_T_flange per view: position_mm, rpy_deg (fixed-axis XYZ)\nposes:\n";
  out.precision(10);
  for (const auto& p : poses) {
    const Eigen::Vector3d t = p.translation(), r = rpyDegFromRotation(p.linear());
    out << "  - {position_mm: [" << t.x() << ", " << t.y() << ", " << t.z() << "], rpy_deg: [" << r.x() << ", " << r.y()
        << ", " << r.z() << "]}\n";
  }
  return out ? success() : Status(Error{path + ": write failed"});
}

Expected<PosePairs> readPairsFile(const std::string& path, double unit_mm) {
  PosePairs pairs;
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) return Error{path + ": not a readable OpenCV YAML file"};
    const int n = static_cast<int>(fs["frameCount"]);
    if (n <= 0) return Error{path + ": no frameCount"};
    for (int i = 0; i < n; ++i) {
      for (auto [key, list] : {std::pair{"T1_", &pairs.base_T_flange}, {"T2_", &pairs.camera_T_board}}) {
        cv::Mat m;
        fs[std::string(key) + std::to_string(i)] >> m;
        if (m.rows != 4 || m.cols != 4) return Error{path + ": " + key + std::to_string(i) + " is not a 4x4 matrix"};
        m.convertTo(m, CV_64F);
        std::vector<double> v(m.begin<double>(), m.end<double>());
        auto p = fromNumbers(v, unit_mm, path + ": " + key + std::to_string(i));
        if (!p) return p.error();
        list->push_back(*p);
      }
    }
  } catch (const cv::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  return pairs;
}

}  // namespace picker::calibration
