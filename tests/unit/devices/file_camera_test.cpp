// Camera backend `file` on PCL's real PrimeSense frames (tests/data/pcl/grabber_sequences) and
// on a simulator scene folder.
#include "camera/file_camera.hpp"

#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "core/camera_yaml.hpp"
#include "unit/temp_dir.hpp"

namespace picker {
namespace {
namespace fs = std::filesystem;

const std::string kSeq = std::string(PICKER_DATA_DIR) + "/pcl/grabber_sequences";

CameraIntrinsics primeSense() {
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 525.0;
  // intrinsics.xml's values; the PCD points fit these exactly (MANIFEST.md says 319.5 / 239.5).
  k.cx = 320.0;
  k.cy = 240.0;
  k.depth_unit_mm = 1.0;
  return k;
}

TEST(FileCamera, ListsTheFramesAGlobNamesInOrder) {
  auto files = listFrameFiles(kSeq + "/tiff/*_depth.tiff");
  ASSERT_TRUE(files) << files.error().message;
  ASSERT_EQ(files->size(), 3u);
  EXPECT_NE(files->front().find("142255.814212"), std::string::npos);
  EXPECT_NE(files->back().find("142256.332395"), std::string::npos);
  auto none = listFrameFiles(kSeq + "/tiff/*.nothing");
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message.find("no file matches"), std::string::npos);
}

TEST(FileCamera, PcdFramesGiveTheSameDepthAsTheTiffsAndTheirOwnIntrinsics) {
  auto tiffs = listFrameFiles(kSeq + "/tiff/*_depth.tiff");
  auto pcds = listFrameFiles(kSeq + "/pcd");
  ASSERT_TRUE(tiffs && pcds);
  ASSERT_EQ(pcds->size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    auto img = readDepthImageFrame((*tiffs)[i], primeSense());
    auto pcd = readPcdFrame((*pcds)[i], nullptr);
    ASSERT_TRUE(img) << img.error().message;
    ASSERT_TRUE(pcd) << pcd.error().message;
    // The organized cloud's intrinsics, fitted from its points, are the recording's camera.
    EXPECT_NEAR(pcd->intrinsics.fx, 525.0, 0.01);
    EXPECT_NEAR(pcd->intrinsics.fy, 525.0, 0.01);
    EXPECT_NEAR(pcd->intrinsics.cx, 320.0, 0.01);
    EXPECT_NEAR(pcd->intrinsics.cy, 240.0, 0.01);
    ASSERT_EQ(pcd->depth.size(), img->depth.size());
    size_t valid = 0, differ = 0;
    for (size_t p = 0; p < img->depth.size(); ++p) {
      if (img->depth[p] == 0) {
        EXPECT_EQ(pcd->depth[p], 0) << "pixel " << p;
        continue;
      }
      ++valid;
      if (std::abs(int(img->depth[p]) - int(pcd->depth[p])) > 0) ++differ;
    }
    EXPECT_GT(valid, 200000u);
    EXPECT_EQ(differ, 0u) << "frame " << i;
  }
}

TEST(FileCamera, ReplaysAFolderInALoopOrOnce) {
  TempDir dir;
  auto tiffs = listFrameFiles(kSeq + "/tiff/*_depth.tiff");
  ASSERT_TRUE(tiffs);
  for (const auto& f : *tiffs) fs::copy_file(f, dir.path / fs::path(f).filename());
  std::string rgb = (*tiffs)[0];
  rgb.replace(rgb.rfind("depth"), 5, "rgb");
  fs::copy_file(rgb, dir.path / "colour_rgb.tiff");  // not a depth frame: the folder listing leaves it out
  ASSERT_TRUE(writeCameraYaml((dir.path / "camera.yaml").string(), primeSense()));
  SteadyClock clock;
  FileCameraConfig c;
  c.path = dir.path.string();
  c.loop = true;
  FileCamera loop(c, clock);
  ASSERT_TRUE(loop.connect());
  EXPECT_EQ(loop.frameCount(), 3u);
  std::vector<uint16_t> first;
  for (int i = 0; i < 4; ++i) {
    auto f = loop.capture();
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->sequence, uint64_t(i + 1));
    EXPECT_EQ(f->intrinsics.fx, 525.0);
    if (i == 0) first = f->depth;
    if (i == 3) {
      EXPECT_EQ(f->depth, first) << "the fourth frame is the first again";
    }
  }
  c.loop = false;
  FileCamera once(c, clock);
  ASSERT_TRUE(once.connect());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(once.capture());
  auto end = once.capture();
  ASSERT_FALSE(end);
  EXPECT_NE(end.error().message.find("ended after 3 frames"), std::string::npos);
  EXPECT_FALSE(once.connected()) << "the supervisor reports CameraLost";
}

TEST(FileCamera, RefusesWhatItCannotReplayAndSaysWhy) {
  TempDir dir;
  SteadyClock clock;
  FileCameraConfig c;
  c.path = (dir.path / "*_depth.png").string();
  cv::imwrite((dir.path / "a_depth.png").string(), cv::Mat(48, 64, CV_16UC1, cv::Scalar(900)));
  {
    FileCamera cam(c, clock);
    auto s = cam.connect();
    ASSERT_FALSE(s);
    EXPECT_NE(s.error().message.find("need a camera.yaml"), std::string::npos) << s.error().message;
  }
  CameraIntrinsics k = primeSense();
  ASSERT_TRUE(writeCameraYaml((dir.path / "camera.yaml").string(), k));
  {
    FileCamera cam(c, clock);
    ASSERT_TRUE(cam.connect());
    auto f = cam.capture();
    ASSERT_FALSE(f);
    EXPECT_NE(f.error().message.find("64x48 but the camera file says 640x480"), std::string::npos) << f.error().message;
  }
  cv::imwrite((dir.path / "b_depth.png").string(), cv::Mat(480, 640, CV_8UC3, cv::Scalar(1, 2, 3)));
  auto colour = readDepthImageFrame((dir.path / "b_depth.png").string(), k);
  ASSERT_FALSE(colour);
  EXPECT_NE(colour.error().message.find("b_depth.png: not a 16-bit single-channel depth image (3 channel(s), 8-bit)"),
            std::string::npos)
      << colour.error().message;
  auto unorganized = readPcdFrame(std::string(PICKER_DATA_DIR) + "/pcl/bun0.pcd", nullptr);
  ASSERT_FALSE(unorganized);
  EXPECT_NE(unorganized.error().message.find("not organized"), std::string::npos);
}

// Found by the depth fuzzer (tests/fuzz): PCL read past its buffers on an ASCII line short of values.
TEST(FileCamera, APcdWhoseBodyDisagreesWithItsHeaderIsAnError) {
  CameraIntrinsics k = primeSense();
  auto short_line = readPcdFrame(PICKER_SOURCE_DIR "/tests/fuzz/regressions/depth_pcd_ascii_line_short_of_values.pcd", &k);
  ASSERT_FALSE(short_line);
  EXPECT_NE(short_line.error().message.find("depth_pcd_ascii_line_short_of_values.pcd"), std::string::npos);
  TempDir dir;
  const auto write = [&](const std::string& name, const std::string& body) {
    std::ofstream((dir.path / name).string()) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                                 "COUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
                                              << body;
    return (dir.path / name).string();
  };
  auto few = readPcdFrame(write("few.pcd", "DATA ascii\n1 2 1000\n"), &k);
  ASSERT_FALSE(few);
  EXPECT_NE(few.error().message.find("1 ASCII points, the header says 2"), std::string::npos) << few.error().message;
  auto binary = readPcdFrame(write("short.pcd", "DATA binary\n0123456789"), &k);
  ASSERT_FALSE(binary);
  EXPECT_NE(binary.error().message.find("binary body is shorter"), std::string::npos) << binary.error().message;
  { std::ofstream((dir.path / "empty.pcd").string()); }
  auto empty = readPcdFrame((dir.path / "empty.pcd").string(), &k);  // PCL itself crashed on it
  ASSERT_FALSE(empty);
  EXPECT_NE(empty.error().message.find("no fields or no points"), std::string::npos) << empty.error().message;
  // PCL sized a buffer from this header's negative SIZE.
  auto negative = readPcdFrame(PICKER_SOURCE_DIR "/tests/fuzz/regressions/depth_pcd_negative_field_size.pcd", &k);
  ASSERT_FALSE(negative);
  EXPECT_NE(negative.error().message.find("SIZE '-6404'"), std::string::npos) << negative.error().message;
  // PCL's header parser threw out of the loader on this one.
  auto throws = readPcdFrame(PICKER_SOURCE_DIR "/tests/fuzz/regressions/depth_pcd_header_parser_throws.pcd", &k);
  ASSERT_FALSE(throws);
  EXPECT_NE(throws.error().message.find("depth_pcd_header_parser_throws.pcd"), std::string::npos);
  auto fine = readPcdFrame(write("fine.pcd", "DATA ascii\n10 20 1000\nnan nan nan\n"), &k);
  EXPECT_TRUE(fine) << fine.error().message;
}

// Any file name reads (`picker perceive --depth scan.png`); only a name with "depth" in it has an
// intensity sibling to look for (a name without one threw std::out_of_range and aborted).
TEST(FileCamera, ReadsADepthImageWhateverItsName) {
  TempDir dir;
  CameraIntrinsics k = primeSense();
  k.width = 64;
  k.height = 48;
  const auto path = (dir.path / "scan5.png").string();
  cv::imwrite(path, cv::Mat(48, 64, CV_16UC1, cv::Scalar(900)));
  auto f = readDepthImageFrame(path, k);
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->at(10, 10), 900);
  EXPECT_TRUE(f->intensity.empty());
  // With "depth" in the name (any case), its intensity sibling is still read.
  cv::imwrite((dir.path / "A_Depth.png").string(), cv::Mat(48, 64, CV_16UC1, cv::Scalar(900)));
  cv::imwrite((dir.path / "A_intensity.png").string(), cv::Mat(48, 64, CV_16UC1, cv::Scalar(1234)));
  auto g = readDepthImageFrame((dir.path / "A_Depth.png").string(), k);
  ASSERT_TRUE(g) << g.error().message;
  ASSERT_FALSE(g->intensity.empty());
  EXPECT_EQ(g->intensity[0], 1234);
}

TEST(FileCamera, ProjectsAnUnorganizedCloudWithTheGivenIntrinsics) {
  // Every 7th valid pixel of a real frame, back-projected into an unorganized ASCII PCD file.
  const CameraIntrinsics k = primeSense();
  auto tiffs = listFrameFiles(kSeq + "/tiff/*_depth.tiff");
  ASSERT_TRUE(tiffs);
  auto img = readDepthImageFrame(tiffs->front(), k);
  ASSERT_TRUE(img);
  std::vector<std::array<double, 4>> points;  // u, v, z mm, index
  for (size_t p = 0; p < img->depth.size(); p += 7)
    if (img->depth[p]) points.push_back({double(p % 640), double(p / 640), double(img->depth[p]), double(p)});
  TempDir dir;
  const auto path = (dir.path / "cloud.pcd").string();
  {
    std::ofstream out(path);
    out << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << points.size()
        << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points.size() << "\nDATA ascii\n";
    out.precision(9);
    for (const auto& q : points) {
      const double z = q[2] / 1000.0;
      out << (q[0] - k.cx) * z / k.fx << " " << (q[1] - k.cy) * z / k.fy << " " << z << "\n";
    }
  }
  auto f = readPcdFrame(path, &k);
  ASSERT_TRUE(f) << f.error().message;
  size_t same = 0, valid = 0;
  for (auto d : f->depth) valid += d != 0;
  for (const auto& q : points) same += f->depth[size_t(q[3])] == uint16_t(q[2]);
  EXPECT_EQ(valid, points.size());
  EXPECT_EQ(same, points.size()) << "each point back in its own pixel at its own depth";
}

}  // namespace
}  // namespace picker
