// 2D cameras through OpenCV's VideoCapture, on what this machine can hold: a folder of images, a
// video file, and a GStreamer test pipeline (where OpenCV was built with GStreamer and the base
// plugins are installed). Every frame is checked against the configured size.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "camera/video_camera.hpp"

namespace picker {
namespace {

namespace fs = std::filesystem;
using Backend = Camera2dConfig::Backend;

struct Folder : ::testing::Test {
  void SetUp() override {
    dir = fs::temp_directory_path() / ("picker-video-" + std::to_string(::getpid()) + "-" +
                                      ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }
  // Frame k is a flat grey of 10 * (k + 1), so the order can be read back.
  void write(int k, cv::Size size = {64, 48}) {
    char name[32];
    std::snprintf(name, sizeof name, "frame-%03d.png", k);
    cv::imwrite((dir / name).string(), cv::Mat(size, CV_8UC3, cv::Scalar::all(10 * (k + 1))));
  }
  Camera2dConfig config(Backend b) {
    Camera2dConfig c;
    c.backend = b;
    c.source = dir.string();
    c.size = {64, 48};
    return c;
  }
  fs::path dir;
  ManualClock clock;
};

TEST_F(Folder, ReplaysTheImagesInNameOrderAndLoops) {
  for (int k : {2, 0, 1}) write(k);
  std::ofstream(dir / "notes.txt") << "not an image";
  VideoCamera cam(config(Backend::kFolder), clock);
  EXPECT_FALSE(cam.capture().ok());  // not connected
  ASSERT_TRUE(cam.connect().ok());
  for (int k : {0, 1, 2, 0}) {
    auto f = cam.capture();
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->bgr.at<cv::Vec3b>(0, 0)[0], 10 * (k + 1));
    EXPECT_EQ(f->stamp, clock.now());
  }
}

TEST_F(Folder, TheEndOfAReplayThatDoesNotLoopIsALostCamera) {
  write(0);
  auto c = config(Backend::kFolder);
  c.loop = false;
  VideoCamera cam(c, clock);
  ASSERT_TRUE(cam.connect().ok());
  ASSERT_TRUE(cam.capture().ok());
  const auto end = cam.capture();
  ASSERT_FALSE(end.ok());
  EXPECT_NE(end.error().message.find("last image"), std::string::npos) << end.error().message;
  EXPECT_FALSE(cam.connected());
}

TEST_F(Folder, AFrameOfAnotherSizeIsRefusedByName) {
  write(0, {80, 48});
  VideoCamera cam(config(Backend::kFolder), clock);
  ASSERT_TRUE(cam.connect().ok());
  const auto f = cam.capture();
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("80 x 48"), std::string::npos) << f.error().message;
  EXPECT_NE(f.error().message.find("64 x 48"), std::string::npos) << f.error().message;
}

TEST_F(Folder, AnEmptyOrMissingFolderDoesNotConnect) {
  VideoCamera empty(config(Backend::kFolder), clock);
  const auto e = empty.connect();
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("no PNG"), std::string::npos) << e.error().message;
  auto c = config(Backend::kFolder);
  c.source = (dir / "absent").string();
  EXPECT_FALSE(VideoCamera(c, clock).connect().ok());
}

TEST_F(Folder, AVideoFileIsReadFrameByFrame) {
  const std::string path = (dir / "belt.avi").string();
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(64, 48));
    if (!w.isOpened()) GTEST_SKIP() << "OpenCV here writes no MJPG AVI";
    for (int k = 0; k < 3; ++k) w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(40 + 80 * k)));
  }
  auto c = config(Backend::kFile);
  c.source = path;
  c.loop = false;
  VideoCamera cam(c, clock);
  ASSERT_TRUE(cam.connect().ok());
  for (int k = 0; k < 3; ++k) {
    auto f = cam.capture();
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_NEAR(f->bgr.at<cv::Vec3b>(24, 32)[1], 40 + 80 * k, 12);  // JPEG's loss
  }
  EXPECT_FALSE(cam.capture().ok());
  EXPECT_FALSE(cam.connected());
  c.source = (dir / "absent.avi").string();
  EXPECT_FALSE(VideoCamera(c, clock).connect().ok());
}

TEST_F(Folder, AGstreamerPipelineGivesFrames) {
  auto c = config(Backend::kGstreamer);
  c.source = "videotestsrc num-buffers=5 ! video/x-raw,width=64,height=48 ! videoconvert ! appsink";
  VideoCamera cam(c, clock);
  const auto s = cam.connect();
  if (!s.ok()) GTEST_SKIP() << "no GStreamer here: " << s.error().message;
  auto f = cam.capture();
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->bgr.size(), cv::Size(64, 48));
}

TEST_F(Folder, AMissingV4l2DeviceDoesNotConnect) {
  auto c = config(Backend::kV4l2);
  c.source = "/dev/video-picker-absent";
  const auto s = VideoCamera(c, clock).connect();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("v4l2 /dev/video-picker-absent"), std::string::npos) << s.error().message;
}

}  // namespace
}  // namespace picker
