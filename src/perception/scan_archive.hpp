#pragma once
// Saved scans for diagnosis: one folder per scan (depth.png, camera.yaml, result.json,
// annotated.png, reason.txt) under a bounded parent folder; the oldest go first.
#include <string>

#include "perception/recognition.hpp"
#include "supervisor/scan_archive.hpp"

namespace picker::perception {

class FolderScanArchive final : public ScanArchive {
 public:
  FolderScanArchive(std::string folder, int max_scans, const PartModel* model, double stroke_mm);
  Expected<std::string> save(const std::string& reason, const DepthFrame& frame,
                             const PerceptionResult* result) override;

 private:
  void prune();
  std::string folder_;
  int max_scans_;
  const PartModel* model_;
  double stroke_mm_;
  uint64_t counter_ = 0;
};

}  // namespace picker::perception
