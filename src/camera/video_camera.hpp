#pragma once
// 2D cameras through OpenCV's VideoCapture: V4L2 devices (a UVC webcam such as a C922), GStreamer
// pipelines and video files; and a folder of images replayed in name order. Resolution, frame rate
// and exposure are asked of the device from the config, and every frame is checked against the
// configured size (the pixel-to-belt calibration holds for that size only).
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "camera/camera2d.hpp"

namespace cv {
class VideoCapture;
}

namespace picker {

class VideoCamera final : public Camera2D {
 public:
  VideoCamera(Camera2dConfig config, const Clock& clock);
  ~VideoCamera() override;
  Status connect() override;
  void disconnect() override;
  bool connected() const override { return connected_; }
  Expected<ImageFrame> capture() override;

 private:
  Expected<cv::Mat> next();
  Camera2dConfig config_;
  const Clock& clock_;
  std::unique_ptr<cv::VideoCapture> capture_;
  std::vector<std::string> files_;  // folder backend
  size_t next_file_ = 0;
  std::atomic<bool> connected_{false};  // read by the supervisor while the vision worker captures
  uint64_t sequence_ = 0;
};

}  // namespace picker
