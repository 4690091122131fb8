#pragma once
// 2D (colour) camera contract, as the depth camera's: connect() once (or again after a fault), then
// capture() from one thread at a time. capture() may block up to the configured capture timeout;
// the conveyor's vision worker calls it, never the supervisor's thread.
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

#include "core/clock.hpp"
#include "core/enum_names.hpp"
#include "core/error.hpp"

namespace picker {

struct Camera2dConfig {
  enum class Backend { kSim, kV4l2, kGstreamer, kFile, kFolder };
  friend constexpr std::array<EnumName<Backend>, 5> enumNames(Backend) {
    return {{{Backend::kSim, "sim"}, {Backend::kV4l2, "v4l2"}, {Backend::kGstreamer, "gstreamer"},
             {Backend::kFile, "file"}, {Backend::kFolder, "folder"}}};
  }
  Backend backend = Backend::kSim;
  // v4l2: the device (/dev/video0); gstreamer: a pipeline ending in appsink; file: a video file;
  // folder: a folder of PNG, JPEG or BMP images, replayed in name order.
  std::string source;
  cv::Size size{640, 480};
  double fps = 10;                  // frames asked of the device, and the vision worker's rate
  double exposure = -1;             // < 0: the camera's automatic exposure; else V4L2 units (100 us)
  double capture_timeout_ms = 1000;  // no frame for this long: the camera is lost
  double latency_ms = 0;            // from exposure to capture() returning: the encoder is read back by it
  bool loop = true;                 // file and folder: start again at the end (else the end is a lost camera)
};

struct ImageFrame {
  cv::Mat bgr;  // 8-bit, 3 channels
  TimePoint stamp{};
  uint64_t sequence = 0;
};

class Camera2D {
 public:
  virtual ~Camera2D() = default;
  Camera2D() = default;
  Camera2D(const Camera2D&) = delete;
  Camera2D& operator=(const Camera2D&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual bool connected() const = 0;
  virtual Expected<ImageFrame> capture() = 0;
};

}  // namespace picker
