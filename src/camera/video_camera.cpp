#include "camera/video_camera.hpp"

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace picker {

namespace fs = std::filesystem;
using Backend = Camera2dConfig::Backend;

VideoCamera::VideoCamera(Camera2dConfig config, const Clock& clock) : config_(std::move(config)), clock_(clock) {}

VideoCamera::~VideoCamera() = default;

Status VideoCamera::connect() {
  disconnect();
  const std::string what = std::string("camera (") + name(config_.backend) + " " + config_.source + ")";
  if (config_.backend == Backend::kFolder) {
    std::error_code ec;
    files_.clear();
    for (fs::directory_iterator it(config_.source, ec), end; !ec && it != end; it.increment(ec)) {
      std::string ext = it->path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (it->is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp"))
        files_.push_back(it->path().string());
    }
    if (ec) return Error{what + ": cannot list the folder: " + ec.message()};
    if (files_.empty()) return Error{what + ": no PNG, JPEG or BMP images in the folder"};
    std::sort(files_.begin(), files_.end());
    next_file_ = 0;
    connected_ = true;
    return success();
  }
  auto cap = std::make_unique<cv::VideoCapture>();
  bool opened = false;
  try {
    switch (config_.backend) {
      case Backend::kV4l2: opened = cap->open(config_.source, cv::CAP_V4L2); break;
      case Backend::kGstreamer: opened = cap->open(config_.source, cv::CAP_GSTREAMER); break;
      case Backend::kFile: opened = cap->open(config_.source, cv::CAP_ANY); break;
      case Backend::kFolder:
      case Backend::kSim: return Error{what + ": not a VideoCapture backend"};
    }
  } catch (const cv::Exception& e) {
    return Error{what + ": " + e.what()};
  }
  if (!opened || !cap->isOpened()) return Error{what + ": OpenCV could not open it"};
  if (config_.backend == Backend::kV4l2) {
    // Asked, not assumed: the frame size is checked on every capture.
    cap->set(cv::CAP_PROP_FRAME_WIDTH, config_.size.width);
    cap->set(cv::CAP_PROP_FRAME_HEIGHT, config_.size.height);
    cap->set(cv::CAP_PROP_FPS, config_.fps);
    if (config_.exposure >= 0) {
      cap->set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // V4L2: manual
      cap->set(cv::CAP_PROP_EXPOSURE, config_.exposure);
    } else {
      cap->set(cv::CAP_PROP_AUTO_EXPOSURE, 3);  // V4L2: aperture priority (automatic)
    }
  }
  capture_ = std::move(cap);
  connected_ = true;
  return success();
}

void VideoCamera::disconnect() {
  if (capture_) capture_->release();
  capture_.reset();
  connected_ = false;
}

Expected<cv::Mat> VideoCamera::next() {
  if (config_.backend == Backend::kFolder) {
    if (next_file_ >= files_.size()) {
      if (!config_.loop) {
        connected_ = false;
        return Error{"camera: the folder's last image was replayed (loop: false)"};
      }
      next_file_ = 0;
    }
    const std::string& path = files_[next_file_++];
    cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
    if (m.empty()) return Error{"camera: cannot read " + path + " as an image"};
    return m;
  }
  cv::Mat m;
  bool ok = capture_->read(m);
  if ((!ok || m.empty()) && config_.backend == Backend::kFile && config_.loop) {
    capture_->set(cv::CAP_PROP_POS_FRAMES, 0);
    ok = capture_->read(m);
  }
  if (!ok || m.empty()) {
    connected_ = false;  // a device that stops giving frames is gone until a Reset reconnects it
    return Error{std::string("camera (") + name(config_.backend) + " " + config_.source + "): no frame"};
  }
  return m;
}

Expected<ImageFrame> VideoCamera::capture() {
  if (!connected_) return Error{"camera: not connected"};
  const TimePoint t = clock_.now();
  auto m = next();
  if (!m) return m.error();
  cv::Mat bgr = std::move(m.value());
  if (bgr.type() == CV_8UC1) cv::cvtColor(bgr, bgr, cv::COLOR_GRAY2BGR);
  if (bgr.type() != CV_8UC3)
    return Error{"camera: frame type " + std::to_string(bgr.type()) + ", expected 8-bit colour"};
  if (bgr.size() != config_.size)
    return Error{"camera: frame " + std::to_string(bgr.cols) + " x " + std::to_string(bgr.rows) + ", configured " +
                 std::to_string(config_.size.width) + " x " + std::to_string(config_.size.height) +
                 " (the calibration holds for that size only)"};
  ImageFrame f;
  f.bgr = std::move(bgr);
  f.stamp = t;
  f.sequence = ++sequence_;
  return f;
}

}  // namespace picker
