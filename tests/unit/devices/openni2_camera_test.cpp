// Camera backend `openni2` on OpenNI2's own Dummy device driver: the real OpenNI2 code path
// (device open, mode selection, streams, frames, Recorder) without hardware.
// Debian 12's Dummy driver leaves its frame thread running after a stream is destroyed, on freed
// memory, so a process that opens and closes Dummy streams several times crashes sooner or later.
// ctest runs each case in its own process (gtest_discover_tests); run them that way by hand too.
#include "camera/openni2_camera.hpp"

#include <OpenNI.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "unit/temp_dir.hpp"

namespace picker {
namespace {

OpenNi2CameraConfig dummy() {
  OpenNi2CameraConfig c;
  c.uri = "Dummy";
  return c;
}

CameraIntrinsics qvga() {
  CameraIntrinsics k;
  k.width = 320;
  k.height = 240;
  k.fx = k.fy = 285.0;
  k.cx = 159.5;
  k.cy = 119.5;
  return k;
}

TEST(OpenNi2Camera, CapturesDepthFramesFromTheDummyDevice) {
  SteadyClock clock;
  const CameraIntrinsics k = qvga();
  OpenNi2Camera cam(dummy(), 2000, clock, &k);
  ASSERT_TRUE(cam.connect());
  EXPECT_TRUE(cam.connected());
  EXPECT_EQ(cam.uri(), "Dummy");
  uint64_t last = 0;
  for (int i = 0; i < 3; ++i) {
    auto f = cam.capture();
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->intrinsics.width, 320);
    EXPECT_EQ(f->intrinsics.height, 240);
    EXPECT_EQ(f->intrinsics.fx, 285.0) << "the calibration file's intrinsics for this size";
    EXPECT_EQ(f->intrinsics.depth_unit_mm, 1.0);
    ASSERT_EQ(f->depth.size(), 320u * 240u);
    EXPECT_EQ(f->depth[0], 2000) << "the Dummy driver's pattern";
    EXPECT_GT(f->sequence, last);
    last = f->sequence;
  }
}

TEST(OpenNi2Camera, WithoutFieldOfViewOrCalibrationItAsksForTheCalibrationFile) {
  SteadyClock clock;
  OpenNi2Camera cam(dummy(), 2000, clock, nullptr);
  ASSERT_TRUE(cam.connect());
  auto f = cam.capture();
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("reports no field of view; give camera.calibration_file"), std::string::npos)
      << f.error().message;
}

TEST(OpenNi2Camera, AModeTheDeviceLacksIsRefusedListingTheModesItHas) {
  SteadyClock clock;
  auto c = dummy();
  c.width = 1280;
  c.height = 1024;
  OpenNi2Camera cam(c, 2000, clock, nullptr);
  auto s = cam.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("no mode 1280x1024@30 (it has 320x240@30"), std::string::npos) << s.error().message;
  EXPECT_FALSE(cam.connected());
  c.width = 320;
  c.height = 240;
  OpenNi2Camera ok(c, 2000, clock, nullptr);
  EXPECT_TRUE(ok.connect());
}

TEST(OpenNi2Camera, NoSuchDeviceNamesTheUri) {
  SteadyClock clock;
  auto c = dummy();
  c.uri = "/dev/no-such-camera";
  OpenNi2Camera cam(c, 2000, clock, nullptr);
  auto s = cam.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("cannot open OpenNI2 device '/dev/no-such-camera'"), std::string::npos);
}

TEST(OpenNi2Camera, UnpluggedIsLostAtOnceAndConnectRecovers) {
  SteadyClock clock;
  const CameraIntrinsics k = qvga();
  OpenNi2Camera cam(dummy(), 2000, clock, &k);
  ASSERT_TRUE(cam.connect());
  ASSERT_TRUE(cam.capture());
  cam.onDeviceDisconnected("some-other-device");  // another camera going away changes nothing
  EXPECT_TRUE(cam.connected());
  cam.onDeviceDisconnected("Dummy");  // what OpenNI2's disconnect listener delivers
  EXPECT_FALSE(cam.connected());
  EXPECT_FALSE(cam.capture());
  ASSERT_TRUE(cam.connect()) << "Reset opens the device again with the configured mode";
  auto f = cam.capture();
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->depth[0], 2000);
}

TEST(OpenNi2Camera, RecordsAnOniFileThroughTheRecorder) {
  TempDir dir;
  const std::string out = (dir.path / "bin.oni").string();
  auto n = recordOni(dummy(), out, 10, 2000);
  ASSERT_TRUE(n) << n.error().message;
  EXPECT_EQ(n.value(), 10);
  ASSERT_TRUE(std::filesystem::exists(out));
  // The file is an OpenNI recording that OpenNI2 opens, with the frames in it.
  openni::Device file;
  ASSERT_EQ(file.open(out.c_str()), openni::STATUS_OK) << openni::OpenNI::getExtendedError();
  EXPECT_TRUE(file.isFile());
  openni::VideoStream depth;
  ASSERT_EQ(depth.create(file, openni::SENSOR_DEPTH), openni::STATUS_OK);
  EXPECT_GE(file.getPlaybackControl()->getNumberOfFrames(depth), 9);
  EXPECT_EQ(depth.getVideoMode().getResolutionX(), 320);
  depth.destroy();
  file.close();
}

TEST(OpenNi2Camera, RecordingRefusesAnUnwritablePath) {
  auto n = recordOni(dummy(), "/no/such/folder/x.oni", 3, 2000);
  ASSERT_FALSE(n);
  EXPECT_NE(n.error().message.find("cannot create /no/such/folder/x.oni"), std::string::npos) << n.error().message;
}

}  // namespace
}  // namespace picker

namespace picker {
namespace {

// Replay through the station's own backend (camera.openni2.uri = the .oni file) must give back the
// recorded frames exactly. Debian 12's OniFile driver (OpenNI2 2.2.0.33) opens Dummy recordings
// and counts their frames but delivers none of them, so this skips, with that reason, where the
// player delivers nothing; anywhere it does deliver, every pixel is compared.
TEST(OpenNi2Camera, ReplaysARecordingFrameForFrame) {
  TempDir dir;
  const std::string out = (dir.path / "bin.oni").string();
  ASSERT_TRUE(recordOni(dummy(), out, 10, 2000));
  SteadyClock clock;
  const CameraIntrinsics k = qvga();
  OpenNi2CameraConfig c;
  c.uri = out;
  OpenNi2Camera replay(c, 1500, clock, &k);
  ASSERT_TRUE(replay.connect());
  auto f = replay.capture();
  if (!f && f.error().message.find("no depth frame within") != std::string::npos)
    GTEST_SKIP() << "this OpenNI2's .oni player delivers no frames: " << f.error().message;
  ASSERT_TRUE(f) << f.error().message;
  OpenNi2Camera live(dummy(), 2000, clock, &k);
  ASSERT_TRUE(live.connect());
  auto g = live.capture();
  ASSERT_TRUE(g);
  EXPECT_EQ(f->depth, g->depth) << "the Dummy device's frames are all alike";
}

}  // namespace
}  // namespace picker
