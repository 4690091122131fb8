#include "camera/file_camera.hpp"

#include <glob.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include "core/camera_yaml.hpp"

namespace picker {
namespace fs = std::filesystem;
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool isPcd(const std::string& path) { return lower(fs::path(path).extension().string()) == ".pcd"; }

bool isDepthImage(const fs::path& p) {
  const auto ext = lower(p.extension().string());
  return (ext == ".png" || ext == ".tif" || ext == ".tiff") &&
         lower(p.filename().string()).find("depth") != std::string::npos;
}

}  // namespace

Expected<std::vector<std::string>> listFrameFiles(const std::string& path) {
  std::vector<std::string> files;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    for (const auto& e : fs::directory_iterator(path, ec))
      if (e.is_regular_file() && (isDepthImage(e.path()) || isPcd(e.path().string())))
        files.push_back(e.path().string());
    if (ec) return Error{path + ": cannot list: " + ec.message()};
    if (files.empty())
      return Error{path + ": no frames (files named *depth*.png, *depth*.tif(f) or *.pcd) in the folder"};
  } else {
    glob_t g{};
    const int rc = ::glob(path.c_str(), 0, nullptr, &g);
    for (size_t i = 0; rc == 0 && i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
    globfree(&g);
    if (files.empty()) return Error{path + ": no such folder, or no file matches"};
  }
  std::sort(files.begin(), files.end());
  return files;
}

Expected<DepthFrame> readDepthImageFrame(const std::string& path, const CameraIntrinsics& k) {
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  } catch (const std::exception& e) {  // cv::Exception, or what a codec lets through
    return Error{path + ": " + e.what()};
  }
  if (img.empty()) return Error{path + ": cannot read the depth image"};
  if (img.type() != CV_16UC1)
    return Error{path + ": not a 16-bit single-channel depth image (" + std::to_string(img.channels()) +
                 " channel(s), " + std::to_string(img.elemSize1() * 8) + "-bit)"};
  if (img.cols != k.width || img.rows != k.height)
    return Error{path + ": image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                 " but the camera file says " + std::to_string(k.width) + "x" + std::to_string(k.height)};
  DepthFrame f;
  f.intrinsics = k;
  f.depth.assign(img.begin<uint16_t>(), img.end<uint16_t>());
  const fs::path p(path);
  std::string name = p.filename().string();
  // The intensity image beside it, named with "intensity" for "depth" (a name without "depth" has none).
  const auto at = lower(name).find("depth");
  if (at != std::string::npos) name.replace(at, 5, "intensity");
  const auto sibling = (p.parent_path() / name).string();
  if (at != std::string::npos && fs::exists(sibling)) {
    const cv::Mat ir = cv::imread(sibling, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
    if (!ir.empty() && ir.cols == k.width && ir.rows == k.height) {
      cv::Mat ir16;
      ir.convertTo(ir16, CV_16U, ir.depth() == CV_8U ? 256.0 : 1.0);
      f.intensity.assign(ir16.begin<uint16_t>(), ir16.end<uint16_t>());
    }
  }
  return f;
}

namespace {
// PCL 1.13's PCDReader reads past its buffers on some malformed bodies (found by fuzzing: an
// ASCII line with fewer values than the header's fields). The body is checked against the header
// first: every ASCII line holds one number per field, a binary body is as long as it says.
Status checkPcdBody(const std::string& path, pcl::PCDReader& reader) {
  // PCL sizes its buffers from the header before it reads a byte of the body (found by fuzzing: a
  // negative SIZE): field sizes are 1, 2, 4 or 8, and no count is larger than the file's bytes (a
  // compressed body, which may hold many more points than bytes, than 2^28).
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Error{path + ": cannot open the PCD file"};
    in.seekg(0, std::ios::end);
    const auto file_size = static_cast<uint64_t>(in.tellg());
    in.seekg(0);
    std::string line, data_kind;
    std::vector<std::pair<std::string, uint64_t>> counts;
    for (int n = 0; n < 64 && std::getline(in, line); ++n) {
      std::istringstream words(line);
      std::string key;
      words >> key;
      if (key == "DATA" && (words >> data_kind) &&
          (data_kind == "ascii" || data_kind == "binary" || data_kind == "binary_compressed"))
        break;  // the body starts here
      if (key == "SIZE" || key == "COUNT") {
        for (std::string w; words >> w;)
          if (key == "SIZE" ? (w != "1" && w != "2" && w != "4" && w != "8")
                            : (w.empty() || w.size() > 6 || w.find_first_not_of("0123456789") != std::string::npos || w == "0"))
            return Error{path + ": PCD header " + key + " '" + w.substr(0, 20) + "' is not a field " +
                         (key == "SIZE" ? "size (1, 2, 4 or 8)" : "count")};
        continue;
      }
      if (key != "WIDTH" && key != "HEIGHT" && key != "POINTS") continue;
      uint64_t v = 0;
      if (!(words >> v)) return Error{path + ": PCD header " + key + " is not a count"};
      counts.emplace_back(key, v);
    }
    const uint64_t limit = data_kind == "binary_compressed" ? (uint64_t{1} << 28) : file_size;
    for (const auto& [key, v] : counts)
      if (v > limit) return Error{path + ": PCD header " + key + " " + std::to_string(v) + " is more than this file can hold"};
  }
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  if (reader.readHeader(path, header, origin, orientation, version, data_type, data_idx) < 0)
    return Error{path + ": not a readable PCD header"};
  size_t values = 0;
  for (const auto& f : header.fields) values += f.count;
  const uint64_t points = static_cast<uint64_t>(header.width) * header.height;
  if (header.fields.empty() || points == 0) return Error{path + ": the PCD header names no fields or no points"};
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path + ": cannot open the PCD file"};
  in.seekg(0, std::ios::end);
  const uint64_t file_size = static_cast<uint64_t>(in.tellg());
  if (data_type == 1) {
    if (data_idx + points * header.point_step > file_size)
      return Error{path + ": the binary body is shorter than " + std::to_string(points) + " points"};
    return success();
  }
  if (data_type != 0) return success();  // binary_compressed: PCL checks its sizes itself
  in.seekg(data_idx);  // the first byte after the DATA line
  std::string line;
  uint64_t n = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::istringstream words(line);
    size_t count = 0;
    for (std::string w; words >> w; ++count) {
      char* end = nullptr;
      std::strtod(w.c_str(), &end);
      if (end == w.c_str() || *end != '\0')
        return Error{path + ": ASCII point " + std::to_string(n) + " has '" + w.substr(0, 20) + "', not a number"};
    }
    if (count != values)
      return Error{path + ": ASCII point " + std::to_string(n) + " has " + std::to_string(count) + " values, the header " +
                   std::to_string(values)};
    ++n;
  }
  if (n != points)
    return Error{path + ": " + std::to_string(n) + " ASCII points, the header says " + std::to_string(points)};
  return success();
}
}  // namespace

Expected<DepthFrame> readPcdFrame(const std::string& path, const CameraIntrinsics* given) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::PCDReader reader;
  try {  // PCL's header parser throws on some malformed headers (found by fuzzing)
    if (auto s = checkPcdBody(path, reader); !s) return Error{s.error().message};
    if (reader.read(path, cloud) < 0) return Error{path + ": cannot read the PCD file"};
  } catch (const std::exception& e) {
    return Error{path + ": not a readable PCD file: " + e.what()};
  }
  const double unit_mm = given ? given->depth_unit_mm : 1.0;
  auto counts = [&](double z_m) {
    const double c = std::round(z_m * 1000.0 / unit_mm);
    return c >= 1 && c <= 65535 ? static_cast<uint16_t>(c) : uint16_t{0};
  };
  DepthFrame f;
  if (cloud.isOrganized() && cloud.height > 1) {
    if (given) {
      f.intrinsics = *given;
      if (given->width != static_cast<int>(cloud.width) || given->height != static_cast<int>(cloud.height))
        return Error{path + ": organized cloud is " + std::to_string(cloud.width) + "x" +
                     std::to_string(cloud.height) + " but the camera file says " + std::to_string(given->width) +
                     "x" + std::to_string(given->height)};
    } else {
      // u = fx x/z + cx and v = fy y/z + cy over every valid point, by least squares.
      Eigen::Matrix2d au = Eigen::Matrix2d::Zero(), av = Eigen::Matrix2d::Zero();
      Eigen::Vector2d bu = Eigen::Vector2d::Zero(), bv = Eigen::Vector2d::Zero();
      size_t n = 0;
      for (uint32_t v = 0; v < cloud.height; ++v)
        for (uint32_t u = 0; u < cloud.width; ++u) {
          const auto& p = cloud.at(u, v);
          if (!std::isfinite(p.z) || p.z <= 0) continue;
          const Eigen::Vector2d ru(p.x / p.z, 1.0), rv(p.y / p.z, 1.0);
          au += ru * ru.transpose();
          bu += ru * u;
          av += rv * rv.transpose();
          bv += rv * v;
          ++n;
        }
      if (n < 100) return Error{path + ": organized cloud has too few valid points (" + std::to_string(n) + ") to find its intrinsics"};
      const Eigen::Vector2d su = au.ldlt().solve(bu), sv = av.ldlt().solve(bv);
      f.intrinsics.width = static_cast<int>(cloud.width);
      f.intrinsics.height = static_cast<int>(cloud.height);
      f.intrinsics.fx = su[0];
      f.intrinsics.cx = su[1];
      f.intrinsics.fy = sv[0];
      f.intrinsics.cy = sv[1];
      f.intrinsics.depth_unit_mm = 1.0;
      f.intrinsics.k1 = f.intrinsics.k2 = f.intrinsics.p1 = f.intrinsics.p2 = f.intrinsics.k3 = 0;
    }
    f.depth.resize(static_cast<size_t>(cloud.width) * cloud.height);
    for (size_t i = 0; i < cloud.size(); ++i) {
      const auto& p = cloud[i];
      f.depth[i] = std::isfinite(p.z) ? counts(p.z) : 0;
    }
    return f;
  }
  if (!given)
    return Error{path + ": cloud is not organized; camera.file.camera_file must give the intrinsics to project it"};
  f.intrinsics = *given;
  const auto& k = *given;
  f.depth.assign(static_cast<size_t>(k.width) * k.height, 0);
  for (const auto& p : cloud) {
    if (!std::isfinite(p.z) || p.z <= 0) continue;
    const long u = std::lround(k.fx * p.x / p.z + k.cx), v = std::lround(k.fy * p.y / p.z + k.cy);
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    auto& d = f.depth[static_cast<size_t>(v) * k.width + u];
    const uint16_t c = counts(p.z);
    if (c && (d == 0 || c < d)) d = c;
  }
  return f;
}

FileCamera::FileCamera(const FileCameraConfig& config, const Clock& clock) : config_(config), clock_(clock) {}

Status FileCamera::connect() {
  auto files = listFrameFiles(config_.path);
  if (!files) return Error{"camera (file): " + files.error().message};
  files_ = std::move(files.value());
  std::string camera_file = config_.camera_file;
  if (camera_file.empty()) {
    std::error_code ec;
    const fs::path folder = fs::is_directory(config_.path, ec) ? fs::path(config_.path)
                                                               : fs::path(files_.front()).parent_path();
    if (fs::exists(folder / "camera.yaml")) camera_file = (folder / "camera.yaml").string();
  }
  have_intrinsics_ = false;
  if (!camera_file.empty()) {
    auto k = readCameraYaml(camera_file);
    if (!k) return Error{"camera (file): " + k.error().message};
    intrinsics_ = k.value();
    have_intrinsics_ = true;
  }
  const bool all_pcd = std::all_of(files_.begin(), files_.end(), isPcd);
  if (!have_intrinsics_ && !all_pcd)
    return Error{"camera (file): " + config_.path +
                 ": depth images need a camera.yaml (camera.file.camera_file, or camera.yaml beside the frames)"};
  next_ = 0;
  connected_ = true;
  return success();
}

void FileCamera::disconnect() { connected_ = false; }

Expected<DepthFrame> FileCamera::capture() {
  if (!connected_) return Error{"camera (file): not connected", ErrorCode::kDisconnected};
  if (next_ >= files_.size()) {
    if (!config_.loop) {
      connected_ = false;
      return Error{"camera (file): the recording has ended after " + std::to_string(files_.size()) + " frames",
                   ErrorCode::kDisconnected};
    }
    next_ = 0;
  }
  if (config_.period_ms > 0 && last_ != TimePoint{}) {
    const auto due = last_ + fromMs(config_.period_ms);
    while (clock_.now() < due) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const std::string& file = files_[next_++];
  auto frame = isPcd(file) ? readPcdFrame(file, have_intrinsics_ ? &intrinsics_ : nullptr)
                           : readDepthImageFrame(file, intrinsics_);
  if (!frame) return Error{"camera (file): " + frame.error().message, ErrorCode::kBadData};
  last_ = clock_.now();
  frame->stamp = last_;
  frame->sequence = ++sequence_;
  return frame;
}

}  // namespace picker
