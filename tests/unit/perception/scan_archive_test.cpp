// Saved scans: one folder per scan with the depth, camera file, result and picture; bounded,
// oldest removed first.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "core/camera_yaml.hpp"
#include "camera/file_camera.hpp"
#include "perception/result_io.hpp"
#include "perception/folder_scan_archive.hpp"

namespace picker::perception {
namespace {
namespace fs = std::filesystem;

DepthFrame frame() {
  DepthFrame f;
  f.intrinsics.width = 64;
  f.intrinsics.height = 48;
  f.depth.assign(64 * 48, 1000);
  f.depth[5] = 0;
  return f;
}

TEST(ScanArchive, WritesAFolderPerScanAndKeepsTheNewest) {
  const fs::path dir = fs::temp_directory_path() / ("picker-scans-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  FolderScanArchive archive(dir.string(), 3, nullptr, 140);
  PerceptionResult r;
  r.reason = "no cluster matched the part model";
  std::vector<std::string> folders;
  for (int i = 0; i < 5; ++i) {
    auto f = archive.save("grasp failed: test " + std::to_string(i), frame(), &r, 0);
    ASSERT_TRUE(f) << f.error().message;
    folders.push_back(f.value());
  }
  size_t count = 0;
  for (const auto& e : fs::directory_iterator(dir)) count += e.is_directory();
  EXPECT_EQ(count, 3u);
  EXPECT_FALSE(fs::exists(folders[0]));
  EXPECT_FALSE(fs::exists(folders[1]));
  const fs::path last = folders.back();
  for (const char* name : {"depth.png", "camera.yaml", "result.json", "annotated.png", "reason.txt"})
    EXPECT_TRUE(fs::exists(last / name)) << name;
  // The saved depth reads back exactly, with its camera.
  auto k = readCameraYaml((last / "camera.yaml").string());
  ASSERT_TRUE(k) << k.error().message;
  auto back = readDepthImageFrame((last / "depth.png").string(), k.value());
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->depth, frame().depth);
  std::ifstream reason(last / "reason.txt");
  std::string line;
  std::getline(reason, line);
  EXPECT_EQ(line, "grasp failed: test 4");
  fs::remove_all(dir);
}

TEST(ScanArchive, ZeroScansMeansDisabled) {
  FolderScanArchive archive("/nonexistent/never", 0, nullptr, 140);
  EXPECT_FALSE(archive.save("x", frame(), nullptr, 0));
}

TEST(ResultIo, JsonCarriesTheContract) {
  PerceptionResult r;
  PerceivedPart o;
  o.camera_T_part = poseFromXyzRpyDeg({1, 2, 900}, {0, 0, 90});
  o.score = 0.75;
  o.outline_disagrees = true;
  r.objects.push_back(o);
  r.timing_ms["total"] = 12;
  const auto j = resultToJson(r);
  EXPECT_TRUE(j["objects"][0]["outline_disagrees"].get<bool>());
  EXPECT_DOUBLE_EQ(j["objects"][0]["position_mm"][2].get<double>(), 900);
  EXPECT_NEAR(j["objects"][0]["rotation"][1][0].get<double>(), 1.0, 1e-12);  // Rz(90): x -> y
  EXPECT_DOUBLE_EQ(j["objects"][0]["score"].get<double>(), 0.75);
  EXPECT_TRUE(j["grasps"].is_array());
  EXPECT_DOUBLE_EQ(j["timing_ms"]["total"].get<double>(), 12);
  EXPECT_TRUE(j["rejected"].empty());
}

TEST(ResultIo, PushesGiveThePartAndWhereTheToolStartsAndEnds) {
  PerceptionResult r;
  r.objects.resize(2);
  PushCandidate push;
  push.object = 1;
  push.base_T_start = poseFromXyzRpyDeg({450, 20, 130}, {180, 0, 0});
  push.base_T_end = poseFromXyzRpyDeg({560, 20, 130}, {180, 0, 0});
  r.pushes = {push};
  const auto j = resultToJson(r);
  ASSERT_EQ(j["pushes"].size(), 1u);
  EXPECT_EQ(j["pushes"][0]["object"], 1);
  EXPECT_DOUBLE_EQ(j["pushes"][0]["start"]["position_mm"][0].get<double>(), 450);
  EXPECT_DOUBLE_EQ(j["pushes"][0]["end"]["position_mm"][0].get<double>(), 560);
  EXPECT_NEAR(j["pushes"][0]["end"]["rotation"][2][2].get<double>(), -1.0, 1e-12);  // the tool points down
}

TEST(ResultIo, RejectedPosesSayWhy) {
  PerceptionResult r;
  r.rejected.push_back({poseFromXyzRpyDeg({5, 6, 950}, {0, 0, 0}), "the depth image saw past 40 % of its visible side"});
  const auto j = resultToJson(r);
  ASSERT_EQ(j["rejected"].size(), 1u);
  EXPECT_DOUBLE_EQ(j["rejected"][0]["position_mm"][2].get<double>(), 950);
  EXPECT_EQ(j["rejected"][0]["why"], "the depth image saw past 40 % of its visible side");
  EXPECT_TRUE(j["objects"].empty());
}

}  // namespace
}  // namespace picker::perception
