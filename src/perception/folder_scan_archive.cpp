#include "perception/folder_scan_archive.hpp"

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <system_error>

#include "core/camera_yaml.hpp"
#include "perception/result_io.hpp"

namespace picker::perception {
namespace fs = std::filesystem;

FolderScanArchive::FolderScanArchive(std::string folder, int max_scans, const std::vector<PartModel>* models,
                                     double stroke_mm)
    : folder_(std::move(folder)), max_scans_(max_scans), models_(models), stroke_mm_(stroke_mm) {}

Expected<std::string> FolderScanArchive::save(const std::string& reason, const DepthFrame& frame,
                                              const PerceptionResult* result, int part_index) {
  if (max_scans_ <= 0) return Error{"scan saving disabled (diagnostics.max_scans is 0)"};
  std::error_code ec;
  fs::create_directories(folder_, ec);
  if (ec) return Error{folder_ + ": " + ec.message()};
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%S", std::gmtime(&t));
  char name[64];
  std::snprintf(name, sizeof name, "%s-%06llu", stamp, static_cast<unsigned long long>(++counter_));
  const fs::path dir = fs::path(folder_) / name;
  fs::create_directories(dir, ec);
  if (ec) return Error{dir.string() + ": " + ec.message()};
  if (auto s = writeDepthPng((dir / "depth.png").string(), frame); !s) return s.error();
  if (auto s = writeCameraYaml((dir / "camera.yaml").string(), frame.intrinsics); !s) return s.error();
  {
    std::ofstream r(dir / "reason.txt");
    r << reason << "\n";
  }
  if (result) {
    std::ofstream j(dir / "result.json");
    j << resultToJson(*result).dump(2) << "\n";
    const PartModel* model = models_ && part_index >= 0 && static_cast<size_t>(part_index) < models_->size()
                                 ? &(*models_)[static_cast<size_t>(part_index)]
                                 : nullptr;
    cv::imwrite((dir / "annotated.png").string(), renderResult(frame, *result, model, stroke_mm_));
  }
  prune();
  return dir.string();
}

void FolderScanArchive::prune() {
  std::vector<fs::path> scans;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder_, ec))
    if (e.is_directory()) scans.push_back(e.path());
  std::sort(scans.begin(), scans.end());  // names start with a UTC stamp and a counter
  while (scans.size() > static_cast<size_t>(max_scans_)) {
    fs::remove_all(scans.front(), ec);
    scans.erase(scans.begin());
  }
}

}  // namespace picker::perception
