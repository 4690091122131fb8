// Station configuration: the shipped file loads, and each kind of bad file is refused with a
// message naming the file, line, key path, what was found and what is allowed.
#include <gtest/gtest.h>

#include <algorithm>

#include <filesystem>
#include <fstream>
#include <regex>

#include "core/config.hpp"

namespace picker {
namespace {
namespace fs = std::filesystem;

const std::string kStation = PICKER_SOURCE_DIR "/firmware_cfg/station.yaml";

std::string readFile(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A variant of the shipped file in a temporary folder (models copied along).
class ConfigVariant : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("picker-config-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    fs::copy(PICKER_SOURCE_DIR "/firmware_cfg/models", dir_ / "models", fs::copy_options::recursive);
    original_ = readFile(kStation);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& text) {
    const std::string p = (dir_ / "station.yaml").string();
    std::ofstream(p) << text;
    return p;
  }
  // Replaces the first occurrence of `from`, which must exist.
  std::string variant(const std::string& from, const std::string& to) {
    std::string t = original_;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    return write(t);
  }
  fs::path dir_;
  std::string original_;
};

TEST(Config, ShippedStationLoads) {
  auto c = loadStationConfig(kStation);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->camera.backend, CameraBackend::kSim);
  EXPECT_EQ(c->camera.intrinsics.width, 512);
  EXPECT_DOUBLE_EQ(c->camera.intrinsics.fx, 365.5);
  EXPECT_EQ(c->plc.port, 1502);
  EXPECT_EQ(c->plc.bind_address, "127.0.0.1");
  ASSERT_EQ(c->parts.size(), 3u);
  EXPECT_EQ(c->parts[0].symmetry, Symmetry::kRotationalZ);
  EXPECT_TRUE(fs::path(c->parts[0].mesh_path).is_absolute() || c->parts[0].mesh_path.find('/') != std::string::npos);
  EXPECT_EQ(c->cycle.place_poses.size(), 2u);
  EXPECT_NEAR(c->camera.base_T_camera.translation().z(), 1000, 1e-9);
  EXPECT_EQ(c->dio.inputs.at("estop"), 3);
}

TEST_F(ConfigVariant, UnknownKeyNamesPathLineAndAllowedKeys) {
  auto c = loadStationConfig(variant("  min_range_mm: 500", "  min_range_mmm: 500"));
  ASSERT_FALSE(c);
  const std::string& m = c.error().message;
  EXPECT_NE(m.find("station.yaml:"), std::string::npos) << m;
  EXPECT_NE(m.find("camera.min_range_mmm"), std::string::npos) << m;
  EXPECT_NE(m.find("unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("min_range_mm"), std::string::npos) << m;  // among the allowed
  EXPECT_TRUE(std::regex_search(m, std::regex(R"(station\.yaml:1[0-9]:)"))) << m;
}

TEST_F(ConfigVariant, WrongTypeNamesFoundValue) {
  auto c = loadStationConfig(variant("  port: 1502", "  port: fifteen"));
  ASSERT_FALSE(c);
  const std::string& m = c.error().message;
  EXPECT_NE(m.find("plc.port"), std::string::npos) << m;
  EXPECT_NE(m.find("\"fifteen\""), std::string::npos) << m;
  EXPECT_NE(m.find("an integer in [1, 65535]"), std::string::npos) << m;
}

TEST_F(ConfigVariant, OutOfRangeValueIsRefused) {
  auto c = loadStationConfig(variant("  stroke_mm: 140", "  stroke_mm: -3"));
  ASSERT_FALSE(c);
  const std::string& m = c.error().message;
  EXPECT_NE(m.find("gripper.stroke_mm"), std::string::npos) << m;
  EXPECT_NE(m.find("\"-3\""), std::string::npos) << m;
  EXPECT_NE(m.find("[1, 1000]"), std::string::npos) << m;
}

TEST_F(ConfigVariant, BadChoiceListsTheChoices) {
  auto c = loadStationConfig(variant("  heartbeat_loss_action: hold", "  heartbeat_loss_action: panic"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("one of hold, stop, abort"), std::string::npos) << c.error().message;
}

TEST_F(ConfigVariant, MissingFileIsNamed) {
  auto c = loadStationConfig((dir_ / "nope.yaml").string());
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("nope.yaml"), std::string::npos);
  EXPECT_NE(c.error().message.find("cannot open"), std::string::npos);
}

TEST_F(ConfigVariant, UnreadableMeshPathIsNamed) {
  auto c = loadStationConfig(variant("models/tower_bobbin.ply", "models/missing.ply"));
  ASSERT_FALSE(c);
  const std::string& m = c.error().message;
  EXPECT_NE(m.find("parts[1].mesh"), std::string::npos) << m;
  EXPECT_NE(m.find("missing.ply"), std::string::npos) << m;
  EXPECT_NE(m.find("No such file"), std::string::npos) << m;
}

TEST_F(ConfigVariant, BrokenYamlGivesLine) {
  auto c = loadStationConfig(write("camera:\n  backend: [sim\n"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("not valid YAML"), std::string::npos) << c.error().message;
  EXPECT_NE(c.error().message.find("station.yaml:"), std::string::npos);
}

TEST_F(ConfigVariant, DuplicateDioChannelIsRefused) {
  auto c = loadStationConfig(variant("estop: 3", "estop: 2"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("already used by reset"), std::string::npos) << c.error().message;
}

TEST_F(ConfigVariant, NoPlacePosesIsRefused) {
  std::string t = original_;
  const auto a = t.find("  place_poses:");
  const auto b = t.find("  approach_mm:");
  t.erase(a, b - a);
  auto c = loadStationConfig(write(t));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("cycle.place_poses"), std::string::npos) << c.error().message;
}

TEST_F(ConfigVariant, BadPoseListLengthIsRefused) {
  auto c = loadStationConfig(variant("position_mm: [500, 0, 1000]", "position_mm: [500, 0]"));
  ASSERT_FALSE(c);
  const std::string& m = c.error().message;
  EXPECT_NE(m.find("camera.base_T_camera.position_mm"), std::string::npos) << m;
  EXPECT_NE(m.find("3 numbers"), std::string::npos) << m;
}

TEST_F(ConfigVariant, FileCameraNeedsAPath) {
  auto c = loadStationConfig(variant("camera:\n  backend: sim", "camera:\n  backend: file"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("camera.file.path"), std::string::npos) << c.error().message;
  EXPECT_NE(c.error().message.find("a folder or glob of recorded frames"), std::string::npos) << c.error().message;
}

TEST_F(ConfigVariant, RealBackendsAreChosenByName) {
  auto c = loadStationConfig(variant("camera:\n  backend: sim",
                                     "camera:\n  backend: openni2\n  openni2: {uri: Dummy, width: 320, height: 240}"));
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->camera.backend, CameraBackend::kOpenNi2);
  EXPECT_EQ(c->camera.openni2.uri, "Dummy");
  EXPECT_EQ(c->camera.openni2.width, 320);
  auto d = loadStationConfig(variant("robot:\n  backend: sim", "robot:\n  backend: dds\n  dds: {domain_id: 7, namespace: cell2}"));
  ASSERT_FALSE(d) << "the simulated gripper cannot follow a DDS robot";
  EXPECT_NE(d.error().message.find("gripper.backend"), std::string::npos) << d.error().message;
  std::string t = original_;
  t.replace(t.find("robot:\n  backend: sim"), 21, "robot:\n  backend: dds\n  dds: {domain_id: 7, namespace: cell2}");
  t.replace(t.find("gripper:\n  backend: sim"), 23, "gripper:\n  backend: can\n  can: {node_id: 5, force_n: 25}");
  auto e = loadStationConfig(write(t));
  ASSERT_TRUE(e) << e.error().message;
  EXPECT_EQ(e->robot.dds.domain_id, 7);
  EXPECT_EQ(e->robot.dds.ns, "cell2");
  EXPECT_EQ(e->gripper.can.node_id, 5);
  EXPECT_EQ(e->gripper.can.interface, "sim");
}

TEST_F(ConfigVariant, PneumaticGripperNeedsItsValveAndSensor) {
  auto c = loadStationConfig(variant("gripper:\n  backend: sim", "gripper:\n  backend: dio"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("dio.outputs.valve_close"), std::string::npos) << c.error().message;
}

// A suction gripper needs each part to have a grasp for it: the shipped station's parts have
// finger grasps only, and the error names the first part's grasps. heap.yaml's parts have both.
TEST_F(ConfigVariant, SuctionGripperNeedsASuctionGraspOnEveryPart) {
  auto c = loadStationConfig(variant("gripper:\n  backend: sim", "gripper:\n  backend: sim\n  kind: suction"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("parts[0].grasps"), std::string::npos) << c.error().message;
  EXPECT_NE(c.error().message.find("no grasp for gripper.kind suction"), std::string::npos) << c.error().message;
  auto heap = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/heap.yaml");
  ASSERT_TRUE(heap) << heap.error().message;
  EXPECT_EQ(heap->gripper.kind, GripperKind::kSuction);
  for (const auto& part : heap->parts) {
    const auto n = std::count_if(part.grasps.begin(), part.grasps.end(),
                                 [](const GraspConfig& g) { return g.gripper == GripperKind::kSuction; });
    EXPECT_GE(n, 1) << part.name;
    EXPECT_LT(static_cast<size_t>(n), part.grasps.size()) << part.name << ": its finger grasps stay";
  }
}

// A mandrel sits on a suction pad's axis and inside its width; its grasps count for a part only
// when the gripper carries one.
TEST_F(ConfigVariant, AMandrelIsCheckedAgainstItsPadAndCountsForItsGrasps) {
  auto c = loadStationConfig(variant("gripper:\n  backend: sim", "gripper:\n  backend: sim\n  kind: mandrel"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("gripper.kind: found \"mandrel\"; allowed: one of parallel, suction"), std::string::npos)
      << c.error().message;
  c = loadStationConfig(variant("gripper:\n  backend: sim", "gripper:\n  backend: sim\n  mandrel_diameter_mm: 30"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("gripper.mandrel_diameter_mm: found 30 mm on a parallel gripper"), std::string::npos)
      << c.error().message;
  const std::string suction = "gripper:\n  backend: sim\n  kind: suction\n  pad_diameter_mm: 30\n";
  c = loadStationConfig(variant("gripper:\n  backend: sim", suction + "  mandrel_diameter_mm: 30"));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("less than pad_diameter_mm (30 mm)"), std::string::npos) << c.error().message;
  // Every part's grasps for the mandrel only: enough with a mandrel, none without.
  std::string t = original_;
  t.replace(t.find("gripper:\n  backend: sim"), std::string("gripper:\n  backend: sim").size(), suction + "  mandrel_diameter_mm: 20");
  for (size_t at = 0; (at = t.find("part_T_grasp:", at)) != std::string::npos; at += 20) t.insert(at, "gripper: mandrel, ");
  c = loadStationConfig(write(t));
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_TRUE(c->gripper.makes(GripperKind::kMandrel));
  EXPECT_EQ(c->parts[0].grasps[0].gripper, GripperKind::kMandrel);
  t.replace(t.find("  mandrel_diameter_mm: 20"), std::string("  mandrel_diameter_mm: 20").size(), "  mandrel_diameter_mm: 0");
  c = loadStationConfig(write(t));
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("no grasp for gripper.kind suction"), std::string::npos) << c.error().message;
}

TEST_F(ConfigVariant, TheWebViewsSettingsAreChecked) {
  auto ok = loadStationConfig(kStation);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_TRUE(ok->web.enabled);
  EXPECT_EQ(ok->web.port, 8080);
  EXPECT_EQ(ok->web.bind_address, "127.0.0.1");
  auto bad_address = loadStationConfig(variant("web:\n  enabled: true\n  bind_address: 127.0.0.1", "web:\n  enabled: true\n  bind_address: localhost"));
  ASSERT_FALSE(bad_address);
  EXPECT_NE(bad_address.error().message.find("web.bind_address"), std::string::npos) << bad_address.error().message;
  EXPECT_NE(bad_address.error().message.find("an IPv4 address"), std::string::npos) << bad_address.error().message;
  auto same_port = loadStationConfig(variant("  port: 8080", "  port: 1502"));
  ASSERT_FALSE(same_port);
  EXPECT_NE(same_port.error().message.find("web.port"), std::string::npos) << same_port.error().message;
  auto streams = loadStationConfig(variant("  port: 8080", "  port: 8080\n  max_clients: 8\n  max_streams: 8"));
  ASSERT_FALSE(streams);
  EXPECT_NE(streams.error().message.find("web.max_streams"), std::string::npos) << streams.error().message;
  auto off = loadStationConfig(variant("web:\n  enabled: true", "web:\n  enabled: false"));
  ASSERT_TRUE(off) << off.error().message;
  EXPECT_FALSE(off->web.enabled);
}

TEST_F(ConfigVariant, EachChoiceIsReadIntoItsEnum) {
  auto c = loadStationConfig(variant("  method: pca_icp",
                                     "  method: features\n  descriptor: fpfh\n  grouping: hough\n"
                                     "  segmentation: region_growing\n  icp_metric: point_to_plane\n  grasp_order: most_visible"));
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->perception.method, RecognitionMethod::kFeatures);
  EXPECT_EQ(c->perception.descriptor, Descriptor::kFpfh);
  EXPECT_EQ(c->perception.grouping, Grouping::kHough);
  EXPECT_EQ(c->perception.segmentation, Segmentation::kRegionGrowing);
  EXPECT_EQ(c->perception.icp_metric, IcpMetric::kPointToPlane);
  EXPECT_EQ(c->perception.grasp_order, GraspOrder::kMostVisible);
  auto bad = loadStationConfig(variant("  method: pca_icp", "  method: features\n  descriptor: sift"));
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("perception.descriptor"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find("one of shot, fpfh"), std::string::npos) << bad.error().message;
}

// Every name of a choice names one value, and each value's name reads back as that value.
template <class E>
void expectNamesRoundTrip() {
  const auto names = enumNames(E{});
  for (const auto& n : names) {
    EXPECT_EQ(parseName<E>(n.name), n.value) << n.name;
    EXPECT_STREQ(name(n.value), n.name);
    EXPECT_EQ(std::count_if(names.begin(), names.end(), [&](const auto& m) { return m.value == n.value; }), 1) << n.name;
  }
  EXPECT_FALSE(parseName<E>("no such name"));
}

TEST(Config, EveryChoiceNamesEachValueOnce) {
  expectNamesRoundTrip<CameraBackend>();
  expectNamesRoundTrip<RecognitionMethod>();
  expectNamesRoundTrip<Descriptor>();
  expectNamesRoundTrip<Grouping>();
  expectNamesRoundTrip<Segmentation>();
  expectNamesRoundTrip<IcpMetric>();
  expectNamesRoundTrip<GraspOrder>();
  expectNamesRoundTrip<RobotBackend>();
  expectNamesRoundTrip<GripperKind>();
  expectNamesRoundTrip<GripperBackend>();
  expectNamesRoundTrip<DioBackend>();
  expectNamesRoundTrip<WordOrder>();
  expectNamesRoundTrip<HeartbeatLossAction>();
  expectNamesRoundTrip<PlcBackend>();
  expectNamesRoundTrip<Symmetry>();
  expectNamesRoundTrip<Scenario>();
  expectNamesRoundTrip<StationKind>();
  EXPECT_EQ(allowedNames<Scenario>(), "separated, stacked or pile");
}

// A section the file leaves out has the struct's defaults: the loader writes none of its own.
TEST_F(ConfigVariant, AnAbsentSectionHasTheStructsDefaults) {
  auto c = loadStationConfig(write("parts:\n  - name: block\n    mesh: models/cube_block.ply\n"
                                   "    grasps: [{name: top, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}]\n"
                                   "cycle:\n  place_poses: [{position_mm: [300, -480, 250], rpy_deg: [180, 0, 0]}]\n"));
  ASSERT_TRUE(c) << c.error().message;
  const StationConfig d;
  EXPECT_EQ(c->bin.floor_search_mm, d.bin.floor_search_mm);
  EXPECT_TRUE(c->bin.base_T_bin.isApprox(d.bin.base_T_bin));
  EXPECT_TRUE(c->robot.home.isApprox(d.robot.home));
  EXPECT_EQ(c->perception.voxel_mm, d.perception.voxel_mm);
  EXPECT_EQ(c->perception.method, d.perception.method);
  EXPECT_EQ(c->cycle.empty_scans_before_suspend, d.cycle.empty_scans_before_suspend);
  EXPECT_EQ(c->camera.capture_timeout_ms, d.camera.capture_timeout_ms);
  EXPECT_EQ(c->camera.noise.seed, d.camera.noise.seed);
  EXPECT_EQ(c->plc.heartbeat_loss_action, d.plc.heartbeat_loss_action);
  EXPECT_EQ(c->web.max_streams, d.web.max_streams);
  EXPECT_EQ(c->parts.at(0).mass_kg, PartConfig{}.mass_kg);
}

}  // namespace
}  // namespace picker
