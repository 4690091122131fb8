#pragma once
// Camera backend `file`: recorded frames replayed as a camera, for commissioning on recorded bins.
// A folder (its *depth*.png/.tif/.tiff and *.pcd files, in name order) or a glob. Depth images are
// uint16 with the intrinsics of camera.yaml (camera.file.camera_file, else <folder>/camera.yaml);
// PCD files hold points in metres, organized clouds giving their own intrinsics.
#include <string>
#include <vector>

#include "camera/camera.hpp"

namespace picker {

// The frame files a camera.file.path names, sorted; an error when there are none.
Expected<std::vector<std::string>> listFrameFiles(const std::string& path_or_glob);

// A 16-bit single-channel PNG or TIFF; the image size must be the intrinsics'. A sibling file with
// "intensity" in place of "depth" in its name, when present, becomes the intensity image.
Expected<DepthFrame> readDepthImageFrame(const std::string& path, const CameraIntrinsics& k);

// A PCD cloud (metres, camera frame). An organized cloud keeps its grid and, without `given`,
// fits fx, fy, cx, cy to its points; an unorganized one needs `given` and is projected (nearest
// point wins). Depth is written in given->depth_unit_mm (else 1 mm) counts.
Expected<DepthFrame> readPcdFrame(const std::string& path, const CameraIntrinsics* given);

class FileCamera final : public Camera {
 public:
  FileCamera(const FileCameraConfig& config, const Clock& clock);
  Status connect() override;
  void disconnect() override;
  bool connected() const override { return connected_; }
  Expected<DepthFrame> capture() override;
  size_t frameCount() const { return files_.size(); }

 private:
  FileCameraConfig config_;
  const Clock& clock_;
  std::vector<std::string> files_;
  bool have_intrinsics_ = false;
  CameraIntrinsics intrinsics_;
  bool connected_ = false;
  size_t next_ = 0;
  uint64_t sequence_ = 0;
  TimePoint last_{};
};

}  // namespace picker
