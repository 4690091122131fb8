#pragma once
// The whole station in typed structs, with units in the names. Parsed once, at start-up, by
// loadStationConfig(); component code never sees YAML.
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker {

// Named fault-injection flags, per device (STYLE.md: never magic values).
struct FaultInjection {
  bool fail_on_connect = false;
  int fail_after_ops = 0;        // 0 = never; else the Nth operation and all later ones fail
  double latency_ms = 0.0;       // added to every operation
  int disconnect_after_ops = 0;  // 0 = never; else the device vanishes during operation N
  int throw_after_ops = 0;       // 0 = never; else operation N throws (once)
};

struct CameraIntrinsics {
  int width = 512;
  int height = 424;
  double fx = 365.5, fy = 365.5, cx = 254.9, cy = 205.4;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  double depth_unit_mm = 1.0;
  bool hasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
};

struct DepthNoiseConfig {
  bool axial = true;
  bool lateral = true;
  bool grazing_dropout = true;
  bool flying_pixels = true;
  bool random_dropouts = true;
  double grazing_angle_deg = 78.0;
  double dropout_fraction = 0.002;
  double flying_pixel_fraction = 0.3;  // of discontinuity pixels
  uint64_t seed = 1;
};

// camera backend file: recorded frames replayed as a camera.
struct FileCameraConfig {
  std::string path;         // a folder, or a glob such as frames/*_depth.tiff
  std::string camera_file;  // camera.yaml for depth images; optional for PCD files
  bool loop = true;         // start again after the last frame, else CameraLost
  double period_ms = 0.0;   // least time between frames; 0 = at once
};

// camera backend openni2: a live device or an .oni recording.
struct OpenNi2CameraConfig {
  std::string uri;     // empty: the first device found; a path ending .oni: playback
  int width = 0;       // 0: the device's default depth mode
  int height = 0;
  int fps = 30;
  bool ir = false;     // also stream IR into DepthFrame::intensity
};

// Each choice below is an enum with its names beside it (core/enum_names.hpp): the names are what
// the file says and the docs list.
enum class CameraBackend { kSim, kFile, kOpenNi2 };
constexpr std::array<EnumName<CameraBackend>, 3> enumNames(CameraBackend) {
  return {{{CameraBackend::kSim, "sim"}, {CameraBackend::kFile, "file"}, {CameraBackend::kOpenNi2, "openni2"}}};
}

struct CameraConfig {
  CameraBackend backend = CameraBackend::kSim;
  FileCameraConfig file;
  OpenNi2CameraConfig openni2;
  CameraIntrinsics intrinsics;
  double min_range_mm = 500.0;
  double max_range_mm = 4500.0;
  // What the station uses: the calibration file's hand-eye result when one is given, else the
  // nominal mount below.
  Pose base_T_camera = Pose::Identity();
  // base_T_camera as written in station.yaml: the nominal mount. The simulator renders from it.
  Pose mount_base_T_camera = Pose::Identity();
  std::string calibration_file;  // optional; overrides base_T_camera (applyCalibrationFile)
  DepthNoiseConfig noise;
  double capture_timeout_ms = 2000.0;
  FaultInjection fault;
};

// pca_icp: the yarn-bobbin cell's PCA and ICP; features: the sorting cell's ISS3D keypoints,
// descriptors, correspondence grouping, ICP and verification.
enum class RecognitionMethod { kPcaIcp, kFeatures };
constexpr std::array<EnumName<RecognitionMethod>, 2> enumNames(RecognitionMethod) {
  return {{{RecognitionMethod::kPcaIcp, "pca_icp"}, {RecognitionMethod::kFeatures, "features"}}};
}
enum class Descriptor { kShot, kFpfh };
constexpr std::array<EnumName<Descriptor>, 2> enumNames(Descriptor) {
  return {{{Descriptor::kShot, "shot"}, {Descriptor::kFpfh, "fpfh"}}};
}
// gc: geometric consistency; hough: Hough 3D voting.
enum class Grouping { kGeometricConsistency, kHough };
constexpr std::array<EnumName<Grouping>, 2> enumNames(Grouping) {
  return {{{Grouping::kGeometricConsistency, "gc"}, {Grouping::kHough, "hough"}}};
}
enum class Segmentation { kEuclidean, kOrganized, kRegionGrowing };
constexpr std::array<EnumName<Segmentation>, 3> enumNames(Segmentation) {
  return {{{Segmentation::kEuclidean, "euclidean"}, {Segmentation::kOrganized, "organized"},
           {Segmentation::kRegionGrowing, "region_growing"}}};
}
enum class IcpMetric { kPointToPoint, kPointToPlane };
constexpr std::array<EnumName<IcpMetric>, 2> enumNames(IcpMetric) {
  return {{{IcpMetric::kPointToPoint, "point_to_point"}, {IcpMetric::kPointToPlane, "point_to_plane"}}};
}
enum class GraspOrder { kTopmost, kMostVisible };
constexpr std::array<EnumName<GraspOrder>, 2> enumNames(GraspOrder) {
  return {{{GraspOrder::kTopmost, "topmost"}, {GraspOrder::kMostVisible, "most_visible"}}};
}

struct PerceptionConfig {
  RecognitionMethod method = RecognitionMethod::kPcaIcp;
  Descriptor descriptor = Descriptor::kShot;  // method features
  Grouping grouping = Grouping::kGeometricConsistency;  // method features
  double descriptor_radius_mm = 25.0;
  double group_size_mm = 10.0;
  int group_threshold = 5;
  double voxel_mm = 2.5;
  double plane_threshold_mm = 3.0;
  double above_plane_mm = 4.0;
  double roi_margin_mm = 6.0;
  double flying_pixel_mm = 0.0;  // mixed-pixel repair (cloudFromDepth); 10 is the measured setting, see docs/benchmarks.md
  // Refine a found part against the depth image's outline of a flat convex face towards the
  // camera (a block's top; perception/face_fit.hpp); depth images only.
  bool face_fit = true;
  Segmentation segmentation = Segmentation::kEuclidean;
  double smoothness_deg = 10.0;            // region_growing: normal turn allowed between neighbours
  double max_curvature = 0.05;             // region_growing: flatter points seed growth
  double cluster_tolerance_mm = 5.0;
  int min_cluster_points = 60;
  double icp_max_correspondence_mm = 8.0;
  int icp_iterations = 40;
  IcpMetric icp_metric = IcpMetric::kPointToPoint;  // point-to-point as the papers; point-to-plane: a final stage
  double min_fitness = 0.6;
  double min_coverage = 0.5;
  double max_rmse_mm = 3.0;
  double floor_contact_mm = 3.0;  // a found part this near the floor rests on it; 0: off
  // A found block whose bottom lies this near the floor, within 3 deg of it, is turned to lie
  // flat on it (perception/face_fit.hpp, restOnFloor); 0: off.
  double floor_rest_mm = 2.0;
  // A found pose is rejected when the depth image saw more than free_space_tolerance_mm past more
  // than this share of its camera-facing samples (perception/verification.hpp); 1: off.
  double max_free_space_violation = 0.015;
  double free_space_tolerance_mm = 8.0;
  // A found part more of whose camera-facing side than this something nearer hides (by more than
  // free_space_tolerance_mm) lies under another and is not grasped; 1: off.
  double max_covered = 0.03;
  GraspOrder grasp_order = GraspOrder::kTopmost;
  double approach_cone_deg = 35.0;
  double timeout_ms = 10000.0;
};

// robot backend dds: Cyclone DDS topics a robot driver (or picker-robot-sim, or ROS 2) serves.
struct DdsRobotConfig {
  int domain_id = 0;
  std::string ns = "picker";      // topics rt/<ns>/motion_request and rt/<ns>/robot_state
  double deadline_ms = 500.0;      // robot state must arrive at least this often, else RobotLost
  double connect_timeout_ms = 3000.0;
};

enum class RobotBackend { kSim, kDds };
constexpr std::array<EnumName<RobotBackend>, 2> enumNames(RobotBackend) {
  return {{{RobotBackend::kSim, "sim"}, {RobotBackend::kDds, "dds"}}};
}

struct RobotConfig {
  RobotBackend backend = RobotBackend::kSim;
  DdsRobotConfig dds;
  double max_speed_mm_s = 1000.0;
  double max_accel_mm_s2 = 2000.0;
  Pose home = poseFromXyzRpyDeg({300, 0, 500}, {180, 0, 0});
  double move_timeout_ms = 15000.0;
  FaultInjection fault;
};

// gripper backend can: a CANopen-style electric gripper.
struct CanGripperConfig {
  std::string interface = "sim";  // SocketCAN interface (can0); sim: in-process simulated gripper
  int node_id = 12;
  double force_n = 40.0;
  double sdo_timeout_ms = 100.0;
  double heartbeat_timeout_ms = 500.0;  // no heartbeat this long: gripper lost
  double sim_part_width_mm = 60.0;      // sim: width of the part every close meets; 0: none
};

// The gripper's kind: two fingers closing on the part, or a suction cup (or a needle pad) sealing
// on its surface. A grasp frame names the kind it is for (GraspConfig::gripper): mandrel names the
// expanding mandrel a suction tool may carry at its pad's centre (GripperConfig::mandrel_diameter_mm),
// which holds a part by a bore, such as a bobbin's core tube.
enum class GripperKind { kParallel, kSuction, kMandrel };
constexpr std::array<EnumName<GripperKind>, 3> enumNames(GripperKind) {
  return {{{GripperKind::kParallel, "parallel"}, {GripperKind::kSuction, "suction"}, {GripperKind::kMandrel, "mandrel"}}};
}
// dio: valve_open/valve_close outputs and a part_present input.
enum class GripperBackend { kSim, kCan, kDio };
constexpr std::array<EnumName<GripperBackend>, 3> enumNames(GripperBackend) {
  return {{{GripperBackend::kSim, "sim"}, {GripperBackend::kCan, "can"}, {GripperBackend::kDio, "dio"}}};
}

struct GripperConfig {
  GripperBackend backend = GripperBackend::kSim;
  GripperKind kind = GripperKind::kParallel;
  CanGripperConfig can;
  double stroke_mm = 140.0;  // fully open finger gap
  double finger_length_mm = 70.0;
  double finger_width_mm = 20.0;
  double finger_thickness_mm = 10.0;
  double close_time_ms = 300.0;
  double tolerance_mm = 10.0;  // lateral slack a part may have between the fingers (suction: off the pad's axis)
  // kind suction: the pad's diameter, the tool's length from the pad to the flange (a cylinder of
  // the pad's diameter), and how far the bellows give along the approach (the surface under the
  // pad may lie this far from flat).
  double pad_diameter_mm = 40.0;
  double tool_length_mm = 150.0;
  double seal_depth_mm = 6.0;
  // kind suction: an expanding mandrel on the pad's axis, 0: none. It reaches mandrel_length_mm
  // beyond the pad and springs back into the tool where the pad meets a surface; where the pad
  // meets a bore instead, it enters and, closing with the vacuum, grows mandrel_expand_mm in
  // diameter to hold the bore's wall.
  double mandrel_diameter_mm = 0.0;
  double mandrel_length_mm = 50.0;
  double mandrel_expand_mm = 10.0;
  double command_timeout_ms = 3000.0;
  FaultInjection fault;

  // Whether the grasps for `k` can be made with this gripper.
  bool makes(GripperKind k) const { return k == kind || (k == GripperKind::kMandrel && mandrel_diameter_mm > 0); }

  // The tool seen from above as a circle, for pushing parts with it (CycleConfig::push): the pad
  // (suction), or around the open fingers (parallel); and how far it reaches back from the TCP.
  double toolRadiusMm() const {
    return kind == GripperKind::kSuction ? pad_diameter_mm / 2
                                         : std::hypot(stroke_mm / 2 + finger_thickness_mm, finger_width_mm / 2);
  }
  double toolLengthMm() const { return kind == GripperKind::kSuction ? tool_length_mm : finger_length_mm; }
};

enum class DioBackend { kSim, kModbusRemoteIo };
constexpr std::array<EnumName<DioBackend>, 2> enumNames(DioBackend) {
  return {{{DioBackend::kSim, "sim"}, {DioBackend::kModbusRemoteIo, "modbus-remote-io"}}};
}

struct DioConfig {
  DioBackend backend = DioBackend::kSim;
  double debounce_ms = 10.0;
  std::map<std::string, int> inputs;   // signal -> channel
  std::map<std::string, int> outputs;  // signal -> channel
  std::string remote_address = "127.0.0.1";  // modbus-remote-io only
  int remote_port = 502;
  int remote_unit_id = 1;
  double poll_ms = 10.0;
  FaultInjection fault;
};

// abcd: the high word first.
enum class WordOrder { kAbcd, kCdab };
constexpr std::array<EnumName<WordOrder>, 2> enumNames(WordOrder) {
  return {{{WordOrder::kAbcd, "abcd"}, {WordOrder::kCdab, "cdab"}}};
}
enum class HeartbeatLossAction { kHold, kStop, kAbort };
constexpr std::array<EnumName<HeartbeatLossAction>, 3> enumNames(HeartbeatLossAction) {
  return {{{HeartbeatLossAction::kHold, "hold"}, {HeartbeatLossAction::kStop, "stop"}, {HeartbeatLossAction::kAbort, "abort"}}};
}
enum class PlcBackend { kModbusTcp };
constexpr std::array<EnumName<PlcBackend>, 1> enumNames(PlcBackend) { return {{{PlcBackend::kModbusTcp, "modbus-tcp"}}}; }

struct PlcConfig {
  PlcBackend backend = PlcBackend::kModbusTcp;
  std::string bind_address = "127.0.0.1";
  int port = 1502;
  int unit_id = 1;
  int max_clients = 4;
  double idle_timeout_ms = 60000.0;
  double byte_timeout_ms = 500.0;
  double heartbeat_timeout_ms = 1000.0;  // 0 disables the PLC heartbeat watchdog
  HeartbeatLossAction heartbeat_loss_action = HeartbeatLossAction::kHold;
  WordOrder word_order = WordOrder::kAbcd;
  std::vector<std::string> allow_clients;  // addresses or networks; empty: any
  std::vector<std::string> writers;        // addresses, networks or "any"; empty: loopback only
  int fault_throw_after_requests = 0;      // fault injection: request N throws in the server; 0 never
};

struct GraspConfig {
  std::string name = "grasp";
  // grasp z: approach direction. Parallel: origin between the finger tips, x the closing axis.
  // Suction: origin at the pad's centre on the part's surface.
  Pose part_T_grasp = Pose::Identity();
  GripperKind gripper = GripperKind::kParallel;  // the gripper kind this grasp is for
};

enum class Symmetry { kNone, kRotationalZ };
constexpr std::array<EnumName<Symmetry>, 2> enumNames(Symmetry) {
  return {{{Symmetry::kNone, "none"}, {Symmetry::kRotationalZ, "rotational_z"}}};
}

struct PartConfig {
  std::string name;
  std::string mesh_path;  // absolute after loading
  Symmetry symmetry = Symmetry::kNone;
  double mass_kg = 0.5;
  std::vector<GraspConfig> grasps;
};

struct BinConfig {
  std::array<double, 2> inner_size_mm{400.0, 300.0};
  double wall_height_mm = 150.0;
  double wall_thickness_mm = 10.0;
  Pose base_T_bin = poseFromXyzRpyDeg({500, 0, 0}, {0, 0, 0});  // bin frame: origin at the centre of the inner floor, z up
  // Perception looks inside the walls up to this far above the rim (a heap may stand above it).
  double roi_above_rim_mm = 100.0;
  // When over 0, the floor from base_T_bin is refined per scan from the depths within this of it,
  // where enough of it shows; a heap that covers it leaves the configured floor.
  double floor_search_mm = 0.0;
  // Empty means the depth image shows less than empty_area_mm2 of anything higher than
  // empty_height_mm above the floor inside the walls.
  double empty_height_mm = 10.0;
  double empty_area_mm2 = 400.0;
};

// How the simulator fills the bin: parts apart on the floor, dropped onto each other, or a heap.
enum class Scenario { kSeparated, kStacked, kPile };
constexpr std::array<EnumName<Scenario>, 3> enumNames(Scenario) {
  return {{{Scenario::kSeparated, "separated"}, {Scenario::kStacked, "stacked"}, {Scenario::kPile, "pile"}}};
}

struct SimCellConfig {
  double time_scale = 4.0;  // simulated seconds per real second
  Scenario scenario = Scenario::kSeparated;
  int part_count = 9;
  uint64_t seed = 1;
  int part_index = 0;  // which of `parts` fills the bin
};

// When a scan finds parts but a grasp on none (they stand on end, tilt past the approach cone, or
// leave the tool no room), the robot pushes the topmost of them over with its tool and the bin is
// scanned again: at most max_in_a_row pushes until a part is picked, then the station suspends
// with StopReason 21 as it does at once when pushing is off (0).
struct PushConfig {
  int max_in_a_row = 0;
  double below_top_mm = 30.0;   // the tool's tip meets the part this far below its top
  double distance_mm = 100.0;   // and goes on this far past where it met the part
  double speed = 0.1;           // fraction of the robot's limits during the push
  double clearance_mm = 5.0;    // between the tool and the part where the push starts
};

struct CycleConfig {
  std::vector<Pose> place_poses;  // base_T_tcp at release
  double approach_mm = 100.0;
  double lift_mm = 150.0;
  // Zone at the points the robot passes without stopping (above the grasp, the lift, above the
  // place, leaving the place): motion/path.hpp. 0 stops at every point.
  double blend_mm = 50.0;
  int target_count = 0;  // 0 = until the bin is empty
  int max_retries = 3;
  // A grasp that failed is not tried again within this of where it failed until a part has been
  // picked (the heap has changed); 0: every scan's grasps are tried as they come.
  double failed_grasp_radius_mm = 20.0;
  double step_timeout_ms = 15000.0;
  int empty_scans_before_suspend = 2;
  PushConfig push;
};

// Station telemetry on DDS, for a line controller watching many stations.
struct TelemetryConfig {
  bool dds = false;
  int domain_id = 0;
  double period_ms = 500.0;
};

struct DiagnosticsConfig {
  std::string scan_folder = "/var/lib/picker/scans";
  int max_scans = 50;
  int fault_log_size = 100;
};

// The commissioning and operator web view, served by pickerd on its own threads.
struct WebConfig {
  bool enabled = true;
  std::string bind_address = "127.0.0.1";
  int port = 8080;
  // Holds the token that Maintenance and Manual mode commands must carry (postinst creates it).
  std::string token_file = "/var/lib/picker/web-token";
  int max_clients = 64;  // connections served at once; each live page holds one
  int max_streams = 32;  // live event streams at once; more are answered 503
};

// A bin station picks parts from a bin with a depth camera (the sections camera, perception,
// parts, bin); a conveyor station sorts bits off a belt with a 2D camera (the `conveyor` section,
// read by src/conveyor/conveyor_config.cpp from the same file).
enum class StationKind { kBin, kConveyor };
constexpr std::array<EnumName<StationKind>, 2> enumNames(StationKind) {
  return {{{StationKind::kBin, "bin"}, {StationKind::kConveyor, "conveyor"}}};
}

struct StationConfig {
  std::string source_file;
  std::string name = "picker";
  StationKind kind = StationKind::kBin;
  double tick_ms = 5.0;
  CameraConfig camera;
  PerceptionConfig perception;
  RobotConfig robot;
  GripperConfig gripper;
  DioConfig dio;
  PlcConfig plc;
  std::vector<PartConfig> parts;
  BinConfig bin;
  SimCellConfig sim;
  CycleConfig cycle;
  DiagnosticsConfig diagnostics;
  TelemetryConfig telemetry;
  WebConfig web;
};

// Reads and validates the whole file. The error names the file, the key path and line, what was
// found and what is allowed.
Expected<StationConfig> loadStationConfig(const std::string& path);

namespace config {
struct KeyDoc;
class MapReader;
// A device's `fault:` map (fault injection, for commissioning and tests).
FaultInjection readFault(MapReader m);
}  // namespace config
// The same, recording every key read (with type, unit, default, range) for the generated docs.
Expected<StationConfig> parseStationConfig(const std::string& path, std::vector<config::KeyDoc>* docs);

}  // namespace picker
