#include "core/config.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <fstream>

#include "core/config_reader.hpp"
#include "core/ipv4_net.hpp"

namespace picker {
namespace {

using config::MapReader;

// Each reader fills a freshly made struct and takes its defaults from it, so that a default is
// written once, in config.hpp, and the docs print the same value the code starts from.

const std::vector<std::string> kDioInputs = {"start", "stop", "reset", "estop", "gripper_open",
                                             "gripper_close", "part_present"};
const std::vector<std::string> kDioOutputs = {"ready", "running", "fault", "part_in_gripper",
                                              "bin_empty", "heartbeat", "valve_open",
                                              "valve_close"};

void readCamera(MapReader m, CameraConfig& c) {
  c.backend = m.choice("backend", c.backend, "camera backend");
  {
    auto f = m.map("file");
    c.file.path = f.text("path", c.file.path, "file: folder or glob of depth PNG/TIFF or PCD frames");
    c.file.camera_file = f.filePath("camera_file", "", false, "file: camera.yaml of the depth images");
    c.file.loop = f.flag("loop", c.file.loop, "file: start again after the last frame");
    c.file.period_ms = f.number("period_ms", c.file.period_ms, 0, 60000, "ms", "file: least time between frames");
    f.finish();
    if (c.backend == CameraBackend::kFile && c.file.path.empty())
      f.fail(YAML::Node(), "path", "no value", "a folder or glob of recorded frames (camera backend file)");
  }
  {
    auto o = m.map("openni2");
    c.openni2.uri = o.text("uri", c.openni2.uri, "openni2: device URI or .oni file; empty: first device");
    c.openni2.width = o.integer("width", c.openni2.width, 0, 8192, "px", "openni2: depth mode width; 0 device default");
    c.openni2.height = o.integer("height", c.openni2.height, 0, 8192, "px", "openni2: depth mode height; 0 device default");
    c.openni2.fps = o.integer("fps", c.openni2.fps, 1, 300, "Hz", "openni2: depth mode frame rate");
    c.openni2.ir = o.flag("ir", c.openni2.ir, "openni2: also stream IR as the intensity image");
    o.finish();
  }
  {
    auto i = m.map("intrinsics");
    auto& k = c.intrinsics;
    k.width = i.integer("width", k.width, 16, 8192, "px", "image width");
    k.height = i.integer("height", k.height, 16, 8192, "px", "image height");
    k.fx = i.number("fx", k.fx, 1, 100000, "px", "focal length x");
    k.fy = i.number("fy", k.fy, 1, 100000, "px", "focal length y");
    k.cx = i.number("cx", k.cx, -10000, 20000, "px", "principal point x");
    k.cy = i.number("cy", k.cy, -10000, 20000, "px", "principal point y");
    k.k1 = i.number("k1", k.k1, -10, 10, "", "radial distortion");
    k.k2 = i.number("k2", k.k2, -10, 10, "", "radial distortion");
    k.p1 = i.number("p1", k.p1, -1, 1, "", "tangential distortion");
    k.p2 = i.number("p2", k.p2, -1, 1, "", "tangential distortion");
    k.k3 = i.number("k3", k.k3, -10, 10, "", "radial distortion");
    k.depth_unit_mm = i.number("depth_unit_mm", k.depth_unit_mm, 0.01, 100, "mm", "one depth count");
    i.finish();
  }
  c.min_range_mm = m.number("min_range_mm", c.min_range_mm, 0, 20000, "mm", "nearest valid depth");
  c.max_range_mm = m.number("max_range_mm", c.max_range_mm, 1, 20000, "mm", "farthest valid depth");
  if (c.max_range_mm <= c.min_range_mm)
    m.fail(YAML::Node(), "max_range_mm", std::to_string(c.max_range_mm),
           "a value above min_range_mm");
  c.base_T_camera = m.pose("base_T_camera", c.base_T_camera,
                           "camera pose in the robot base frame (eye-to-hand)");
  c.mount_base_T_camera = c.base_T_camera;
  c.calibration_file = m.filePath("calibration_file", "", false,
                                  "hand-eye result (picker calib handeye); overrides base_T_camera");
  {
    auto n = m.map("noise");
    auto& z = c.noise;
    z.axial = n.flag("axial", z.axial, "sim: Kinect V2 axial noise (Fankhauser 2015)");
    z.lateral = n.flag("lateral", z.lateral, "sim: lateral (pixel) noise");
    z.grazing_dropout = n.flag("grazing_dropout", z.grazing_dropout, "sim: no data past the grazing angle");
    z.flying_pixels = n.flag("flying_pixels", z.flying_pixels, "sim: mixed depths at discontinuities");
    z.random_dropouts = n.flag("random_dropouts", z.random_dropouts, "sim: random missing pixels");
    z.grazing_angle_deg = n.number("grazing_angle_deg", z.grazing_angle_deg, 10, 89.9, "deg", "sim: incidence limit");
    z.dropout_fraction = n.number("dropout_fraction", z.dropout_fraction, 0, 0.5, "", "sim: random dropouts");
    z.flying_pixel_fraction =
        n.number("flying_pixel_fraction", z.flying_pixel_fraction, 0, 1, "", "sim: share of edge pixels that fly");
    z.seed = static_cast<uint64_t>(n.integer("seed", static_cast<int>(z.seed), 0, 2147483647, "", "sim: noise seed"));
    n.finish();
  }
  c.capture_timeout_ms = m.number("capture_timeout_ms", c.capture_timeout_ms, 10, 60000, "ms", "capture step timeout; with perception.timeout_ms, a scan's budget (wall clock)");
  c.fault = config::readFault(m.map("fault"));
  m.finish();
}

void readPerception(MapReader m, PerceptionConfig& p) {
  p.method = m.choice("method", p.method,
                      "recognition: pca_icp (yarn-bobbin cell) or features (sorting cell: ISS3D, descriptors, grouping)");
  p.descriptor = m.choice("descriptor", p.descriptor, "features: keypoint descriptor");
  p.grouping = m.choice("grouping", p.grouping, "features: correspondence grouping");
  p.descriptor_radius_mm = m.number("descriptor_radius_mm", p.descriptor_radius_mm, 2, 500, "mm", "features: descriptor support radius");
  p.group_size_mm = m.number("group_size_mm", p.group_size_mm, 0.5, 200, "mm", "features: consensus size (gc) or bin size (hough)");
  p.group_threshold = m.integer("group_threshold", p.group_threshold, 3, 1000, "correspondences", "features: smallest group");
  p.voxel_mm = m.number("voxel_mm", p.voxel_mm, 0.5, 50, "mm", "voxel grid leaf size");
  p.plane_threshold_mm = m.number("plane_threshold_mm", p.plane_threshold_mm, 0.5, 50, "mm", "MSAC inlier distance");
  p.above_plane_mm = m.number("above_plane_mm", p.above_plane_mm, 0.5, 100, "mm", "points closer to the floor are floor");
  p.roi_margin_mm = m.number("roi_margin_mm", p.roi_margin_mm, 0, 100, "mm", "kept away from the bin walls");
  p.flying_pixel_mm = m.number("flying_pixel_mm", p.flying_pixel_mm, 0, 1000, "mm",
                               "a depth pixel with fewer than 2 of its 8 neighbours this near its depth (and on no measurable ramp) is a "
                               "mixed (flying) pixel at an edge: it goes onto the nearer surface it borders, or is dropped; 0: off "
                               "(10 tried: see docs/benchmarks.md)");
  p.face_fit = m.flag("face_fit", p.face_fit,
                      "a found part with a flat convex face towards the camera (a block's top) is refined against that "
                      "face's outline in the depth image: moved across the face's plane and turned about its normal "
                      "(depth images only); one the fit would move more than 5 mm or 12 deg is disputed, and grasped last");
  p.segmentation = m.choice("segmentation", p.segmentation,
                            "part segmentation: distance only (organized: between neighbouring pixels of the depth "
                            "image, faster, splits a part where pixels drop out), or normals and curvature (splits "
                            "touching parts)");
  p.smoothness_deg = m.number("smoothness_deg", p.smoothness_deg, 0.5, 90, "deg", "region_growing: normal turn between neighbours");
  p.max_curvature = m.number("max_curvature", p.max_curvature, 0.0001, 1, "", "region_growing: flatter points seed growth");
  p.cluster_tolerance_mm = m.number("cluster_tolerance_mm", p.cluster_tolerance_mm, 0.5, 100, "mm", "Euclidean clustering distance");
  p.min_cluster_points = m.integer("min_cluster_points", p.min_cluster_points, 3, 1000000, "points", "smaller groups are dropped (a rotationally symmetric part's join the nearest cluster within 10 mm)");
  p.icp_max_correspondence_mm = m.number("icp_max_correspondence_mm", p.icp_max_correspondence_mm, 0.5, 200, "mm", "ICP pairing distance");
  p.icp_iterations = m.integer("icp_iterations", p.icp_iterations, 1, 1000, "", "ICP iterations");
  p.icp_metric = m.choice("icp_metric", p.icp_metric,
                          "ICP error: point-to-point as the papers, or a point-to-plane final stage");
  p.min_fitness = m.number("min_fitness", p.min_fitness, 0, 1, "", "share of cluster points the model explains");
  p.min_coverage = m.number("min_coverage", p.min_coverage, 0, 1, "", "share of the model's visible side the scene supports");
  p.max_rmse_mm = m.number("max_rmse_mm", p.max_rmse_mm, 0.01, 100, "mm", "ICP inlier RMSE limit");
  p.floor_contact_mm = m.number("floor_contact_mm", p.floor_contact_mm, 0, 50, "mm",
                                "a part found with its lowest point this near the bin floor rests on it (ICP pairs it with the floor); 0: off");
  p.floor_rest_mm = m.number("floor_rest_mm", p.floor_rest_mm, 0, 50, "mm",
                             "a found part with flat faces (a block) whose face towards the floor lies within 3 deg of it and, "
                             "at every corner, this near it is turned to lie flat on it; 0: off");
  p.max_free_space_violation = m.number("max_free_space_violation", p.max_free_space_violation, 0, 1, "",
                                        "a found pose is rejected when the depth image saw past more than this share of "
                                        "the part's samples facing the camera (depth images only); 1: off");
  p.free_space_tolerance_mm = m.number("free_space_tolerance_mm", p.free_space_tolerance_mm, 0.5, 200, "mm",
                                       "the depth image saw past a sample when it measured this much farther");
  p.max_covered = m.number("max_covered", p.max_covered, 0, 1, "",
                           "a found part more of whose side facing the camera than this something nearer hides lies "
                           "under another and is not grasped (depth images only); 1: off");
  p.grasp_order = m.choice("grasp_order", p.grasp_order,
                           "grasp priority (a part whose outline the image disputes comes after all others)");
  p.approach_cone_deg = m.number("approach_cone_deg", p.approach_cone_deg, 0, 90, "deg", "allowed approach tilt from vertical");
  p.timeout_ms = m.number("timeout_ms", p.timeout_ms, 10, 600000, "ms", "perception step timeout; with camera.capture_timeout_ms, a scan's budget (wall clock, whatever sim.time_scale)");
  m.finish();
}

void readRobot(MapReader m, RobotConfig& r) {
  r.backend = m.choice("backend", r.backend, "robot backend");
  {
    auto d = m.map("dds");
    r.dds.domain_id = d.integer("domain_id", r.dds.domain_id, 0, 232, "", "dds: DDS domain (ROS_DOMAIN_ID)");
    r.dds.ns = d.text("namespace", r.dds.ns, "dds: topics rt/<namespace>/motion_request, robot_state");
    r.dds.deadline_ms = d.number("deadline_ms", r.dds.deadline_ms, 10, 60000, "ms", "dds: robot state deadline; missed = RobotLost");
    r.dds.connect_timeout_ms =
        d.number("connect_timeout_ms", r.dds.connect_timeout_ms, 10, 600000, "ms", "dds: wait for the first robot state");
    d.finish();
  }
  r.max_speed_mm_s = m.number("max_speed_mm_s", r.max_speed_mm_s, 1, 5000, "mm/s", "Cartesian speed limit");
  r.max_accel_mm_s2 = m.number("max_accel_mm_s2", r.max_accel_mm_s2, 1, 50000, "mm/s^2", "Cartesian acceleration limit");
  r.home = m.pose("home", r.home, "home TCP pose, base frame");
  r.move_timeout_ms = m.number("move_timeout_ms", r.move_timeout_ms, 100, 600000, "ms", "one move's timeout");
  r.fault = config::readFault(m.map("fault"));
  m.finish();
}

void readGripper(MapReader m, GripperConfig& g) {
  g.backend = m.choice("backend", g.backend, "gripper backend (dio: valve_open/valve_close outputs, part_present input)");
  {
    auto c = m.map("can");
    g.can.interface = c.text("interface", g.can.interface, "can: SocketCAN interface; sim: in-process simulated gripper");
    g.can.node_id = c.integer("node_id", g.can.node_id, 1, 127, "", "can: CANopen node id");
    g.can.force_n = c.number("force_n", g.can.force_n, 1, 1000, "N", "can: gripping force");
    g.can.sdo_timeout_ms = c.number("sdo_timeout_ms", g.can.sdo_timeout_ms, 1, 10000, "ms", "can: SDO answer timeout");
    g.can.heartbeat_timeout_ms =
        c.number("heartbeat_timeout_ms", g.can.heartbeat_timeout_ms, 10, 60000, "ms", "can: no heartbeat this long = gripper lost");
    g.can.sim_part_width_mm =
        c.number("sim_part_width_mm", g.can.sim_part_width_mm, 0, 1000, "mm", "can sim: part width every close meets; 0 none");
    c.finish();
  }
  // A mandrel is not a gripper of its own: it rides on a suction pad (mandrel_diameter_mm).
  g.kind = *parseName<GripperKind>(m.choice("kind", std::string(name(g.kind)), {"parallel", "suction"},
                                            "parallel: two fingers; suction: a cup or needle pad sealing on the part's surface"));
  g.stroke_mm = m.number("stroke_mm", g.stroke_mm, 1, 1000, "mm", "finger gap when open");
  g.finger_length_mm = m.number("finger_length_mm", g.finger_length_mm, 1, 500, "mm", "finger length below the TCP");
  g.finger_width_mm = m.number("finger_width_mm", g.finger_width_mm, 1, 200, "mm", "finger width across the closing axis");
  g.finger_thickness_mm = m.number("finger_thickness_mm", g.finger_thickness_mm, 1, 100, "mm", "finger thickness along the closing axis");
  g.close_time_ms = m.number("close_time_ms", g.close_time_ms, 1, 10000, "ms", "full close or open time");
  g.tolerance_mm = m.number("tolerance_mm", g.tolerance_mm, 0, 100, "mm",
                            "allowed part offset between the fingers (suction: centre of mass off the pad's axis)");
  g.pad_diameter_mm = m.number("pad_diameter_mm", g.pad_diameter_mm, 5, 300, "mm", "suction: the pad's diameter");
  g.tool_length_mm = m.number("tool_length_mm", g.tool_length_mm, 10, 1000, "mm", "suction: from the pad to the flange, the pad's width all along");
  g.seal_depth_mm = m.number("seal_depth_mm", g.seal_depth_mm, 0.5, 50, "mm",
                             "suction: how far the bellows give; the surface under the pad may be this far from flat");
  g.mandrel_diameter_mm = m.number("mandrel_diameter_mm", g.mandrel_diameter_mm, 0, 300, "mm",
                                   "suction: an expanding mandrel on the pad's axis for grasps `gripper: mandrel` (a bore, a core tube), "
                                   "its diameter closed; 0 none");
  g.mandrel_length_mm = m.number("mandrel_length_mm", g.mandrel_length_mm, 1, 500, "mm", "suction: how far the mandrel reaches beyond the pad");
  g.mandrel_expand_mm = m.number("mandrel_expand_mm", g.mandrel_expand_mm, 0.5, 100, "mm",
                                 "suction: how much the mandrel's diameter grows when it closes; it holds a bore up to its diameter plus this");
  if (g.mandrel_diameter_mm > 0 && g.kind != GripperKind::kSuction)
    m.fail(YAML::Node(), "mandrel_diameter_mm", config::fmt(g.mandrel_diameter_mm) + " mm" + " on a " + name(g.kind) + " gripper",
           "0 (a mandrel sits on a suction pad's axis)");
  if (g.mandrel_diameter_mm >= g.pad_diameter_mm && g.mandrel_diameter_mm > 0)
    m.fail(YAML::Node(), "mandrel_diameter_mm", config::fmt(g.mandrel_diameter_mm) + " mm",
           "less than pad_diameter_mm (" + config::fmt(g.pad_diameter_mm) + " mm" + ")");
  g.command_timeout_ms = m.number("command_timeout_ms", g.command_timeout_ms, 10, 60000, "ms", "open/close timeout");
  g.fault = config::readFault(m.map("fault"));
  m.finish();
}

void readDio(MapReader m, DioConfig& d) {
  d.backend = m.choice("backend", d.backend, "digital I/O backend");
  d.debounce_ms = m.number("debounce_ms", d.debounce_ms, 0, 1000, "ms", "input debounce time");
  d.inputs = m.channelMap("inputs", kDioInputs, 255, "24 V inputs to channels");
  d.outputs = m.channelMap("outputs", kDioOutputs, 255, "24 V outputs to channels");
  d.remote_address = m.text("remote_address", d.remote_address, "modbus-remote-io: coupler address");
  d.remote_port = m.integer("remote_port", d.remote_port, 1, 65535, "", "modbus-remote-io: coupler port");
  d.remote_unit_id = m.integer("remote_unit_id", d.remote_unit_id, 0, 255, "", "modbus-remote-io: unit id");
  d.poll_ms = m.number("poll_ms", d.poll_ms, 1, 1000, "ms", "modbus-remote-io: poll period");
  d.fault = config::readFault(m.map("fault"));
  m.finish();
}

void readPlc(MapReader m, PlcConfig& p) {
  p.backend = m.choice("backend", p.backend, "PLC link");
  p.bind_address = m.text("bind_address", p.bind_address, "listen address; 0.0.0.0 only when intended");
  p.port = m.integer("port", p.port, 1, 65535, "", "TCP port (502 on a real station)");
  p.unit_id = m.integer("unit_id", p.unit_id, 0, 255, "", "Modbus unit id answered; others ignored");
  p.max_clients = m.integer("max_clients", p.max_clients, 1, 64, "connections", "beyond this the longest-idle is dropped");
  p.idle_timeout_ms = m.number("idle_timeout_ms", p.idle_timeout_ms, 100, 86400000, "ms", "idle connections are dropped");
  p.byte_timeout_ms = m.number("byte_timeout_ms", p.byte_timeout_ms, 1, 60000, "ms", "a half-sent frame is dropped after this");
  p.heartbeat_timeout_ms = m.number("heartbeat_timeout_ms", p.heartbeat_timeout_ms, 0, 600000, "ms", "PLC heartbeat watchdog; 0 disables");
  p.heartbeat_loss_action = m.choice("heartbeat_loss_action", p.heartbeat_loss_action, "what heartbeat loss does");
  p.word_order = m.choice("word_order", p.word_order, "32-bit word order");
  const auto address = [](const std::string& t) { return t != "any" && parseIpv4Net(t).has_value(); };
  const auto address_or_any = [](const std::string& t) { return parseIpv4Net(t).has_value(); };
  p.allow_clients = m.textList("allow_clients", "clients that may connect; empty: any", address,
                               "IPv4 addresses or networks (192.168.10.20, 192.168.10.0/24)");
  p.writers = m.textList("writers",
                         "clients whose writes (commands) are taken; empty: this machine only (127.0.0.0/8). "
                         "Commissioning: name the PLC",
                         address_or_any, "IPv4 addresses or networks, or any");
  auto fault = m.map("fault");
  p.fault_throw_after_requests =
      fault.integer("throw_after_requests", p.fault_throw_after_requests, 0, 1000000, "requests",
                    "fault injection: request N throws inside the Modbus server, as a defect would; 0 never");
  fault.finish();
  m.finish();
}

void readParts(MapReader& root, std::vector<PartConfig>& parts) {
  auto list = root.mapList("parts", "part recipes; PartId indexes this list");
  if (list.empty())
    root.fail(YAML::Node(), "parts", "no parts", "a list with at least one part");
  for (auto& m : list) {
    PartConfig p;
    p.name = m.text("name", p.name, "part name");
    if (p.name.empty()) m.fail(YAML::Node(), "name", "no value", "a non-empty name");
    p.mesh_path = m.filePath("mesh", "", true, "PLY, STL or OBJ mesh in millimetres; part frame = mesh frame");
    p.symmetry = m.choice("symmetry", p.symmetry, "rotational symmetry about the part z axis");
    p.mass_kg = m.number("mass_kg", p.mass_kg, 0.001, 100, "kg", "sim: mass for settling");
    for (auto& g : m.mapList("grasps", "grasp frames on the part (z approach, x closing)")) {
      GraspConfig gc;
      gc.name = g.text("name", gc.name, "grasp name");
      gc.part_T_grasp = g.pose("part_T_grasp", gc.part_T_grasp, "grasp frame in the part frame");
      gc.gripper = g.choice("gripper", gc.gripper, "the gripper kind the grasp is for (suction: origin on the surface, z into it; mandrel: origin at the bore's mouth, z along its axis into the bore)");
      g.finish();
      p.grasps.push_back(gc);
    }
    if (p.grasps.empty()) m.fail(YAML::Node(), "grasps", "no grasps", "at least one grasp");
    m.finish();
    parts.push_back(std::move(p));
  }
}

void readBin(MapReader m, BinConfig& b) {
  const auto s = m.numberList("inner_size_mm", 2, {b.inner_size_mm[0], b.inner_size_mm[1]}, 10, 5000, "mm", "inner length x width");
  b.inner_size_mm = {s[0], s[1]};
  b.wall_height_mm = m.number("wall_height_mm", b.wall_height_mm, 1, 2000, "mm", "wall height above the floor");
  b.wall_thickness_mm = m.number("wall_thickness_mm", b.wall_thickness_mm, 1, 200, "mm", "wall thickness");
  b.base_T_bin = m.pose("base_T_bin", b.base_T_bin,
                        "centre of the inner floor, base frame, z up");
  b.roi_above_rim_mm = m.number("roi_above_rim_mm", b.roi_above_rim_mm, 0, 2000, "mm",
                                "perception looks inside the walls from the floor up to this far above the rim");
  b.floor_search_mm = m.number("floor_search_mm", b.floor_search_mm, 0, 200, "mm",
                               "when over 0, the configured floor is refined per scan from the depths this near it, where "
                               "enough of it shows (for a cell whose calibration drifts); 0: the configured floor");
  b.empty_height_mm = m.number("empty_height_mm", b.empty_height_mm, 1, 500, "mm",
                               "anything higher than this above the floor is bin contents");
  b.empty_area_mm2 = m.number("empty_area_mm2", b.empty_area_mm2, 1, 1e7, "mm2",
                              "the bin is empty when its contents cover less than this, seen from the camera");
  m.finish();
}

void readSim(MapReader m, SimCellConfig& s, size_t part_count) {
  s.time_scale = m.number("time_scale", s.time_scale, 0.1, 1000, "", "simulated seconds per real second");
  s.scenario = m.choice("scenario", s.scenario,
                        "how parts lie in the bin: apart on the floor, a few stacked, or a heap over the whole bin");
  s.part_count = m.integer("part_count", s.part_count, 0, 200, "parts", "parts in the bin");
  s.seed = static_cast<uint64_t>(m.integer("seed", static_cast<int>(s.seed), 0, 2147483647, "", "scene seed"));
  s.part_index = m.integer("part_index", s.part_index, 0, 1000, "", "which entry of parts fills the bin");
  if (static_cast<size_t>(s.part_index) >= part_count)
    m.fail(YAML::Node(), "part_index", std::to_string(s.part_index),
           "an index below the number of parts (" + std::to_string(part_count) + ")");
  m.finish();
}

void readCycle(MapReader m, CycleConfig& c) {
  for (auto& p : m.mapList("place_poses", "TCP poses at release, base frame; PlaceSlot indexes"))
    c.place_poses.push_back(p.selfPose());
  c.approach_mm = m.number("approach_mm", c.approach_mm, 0, 1000, "mm", "approach distance above a grasp");
  c.lift_mm = m.number("lift_mm", c.lift_mm, 0, 2000, "mm", "lift after grasping");
  c.blend_mm = m.number("blend_mm", c.blend_mm, 0, 500, "mm",
                        "how far from a point the robot passes without stopping (above the grasp, the lift, above "
                        "and leaving the place) its path may round the corner; never more than half of either "
                        "segment; 0: it stops at every point");
  c.target_count = m.integer("target_count", c.target_count, 0, 1000000, "parts", "parts to place; 0 until the bin is empty");
  c.max_retries = m.integer("max_retries", c.max_retries, 0, 100, "", "grasp candidates tried per cycle after the first");
  c.failed_grasp_radius_mm = m.number("failed_grasp_radius_mm", c.failed_grasp_radius_mm, 0, 1000, "mm",
                                      "a part on which a grasp failed is not tried again (by any grasp) while it lies "
                                      "this near where it lay, nor a push from this near where one started, until "
                                      "a part has been picked; 0: off");
  c.step_timeout_ms = m.number("step_timeout_ms", c.step_timeout_ms, 10, 600000, "ms", "timeout of each cycle step");
  c.empty_scans_before_suspend =
      m.integer("empty_scans_before_suspend", c.empty_scans_before_suspend, 1, 100, "scans", "empty scans that mean the bin is empty");
  {
    auto p = m.map("push");
    auto& push = c.push;
    push.max_in_a_row = p.integer("max_in_a_row", push.max_in_a_row, 0, 100, "pushes",
                                  "when parts are found but none can be grasped (or every grasp found has failed), "
                                  "the topmost is pushed over with the tool and the bin scanned again, this many times "
                                  "until a part is picked; 0: off "
                                  "(the station suspends, StopReason 21)");
    push.below_top_mm = p.number("below_top_mm", push.below_top_mm, 5, 500, "mm",
                                 "the tool's tip meets the part this far below its top (at most half its height)");
    push.distance_mm = p.number("distance_mm", push.distance_mm, 10, 1000, "mm", "how far the tool goes on past where it meets the part");
    push.speed = p.number("speed", push.speed, 0.01, 0.5, "", "fraction of the robot's speed and acceleration limits while pushing");
    push.clearance_mm = p.number("clearance_mm", push.clearance_mm, 1, 100, "mm",
                                 "between the tool and the part (and anything else) where the tool comes down");
    p.finish();
  }
  m.finish();
}

void readWeb(MapReader m, WebConfig& w) {
  w.enabled = m.flag("enabled", w.enabled, "serve the web view (pages, JSON API, /metrics)");
  w.bind_address = m.text("bind_address", w.bind_address, "listen address; 0.0.0.0 to reach it from the plant network");
  in_addr parsed{};
  if (inet_pton(AF_INET, w.bind_address.c_str(), &parsed) != 1)
    m.fail(YAML::Node(), "bind_address", "'" + w.bind_address + "'", "an IPv4 address such as 127.0.0.1 or 0.0.0.0");
  w.port = m.integer("port", w.port, 1, 65535, "", "TCP port of the web view");
  w.token_file = m.text("token_file", w.token_file,
                        "file holding the token for commands in Maintenance and Manual mode; missing: no web commands");
  w.max_clients = m.integer("max_clients", w.max_clients, 4, 1024, "connections", "served at once");
  w.max_streams = m.integer("max_streams", w.max_streams, 1, 1024, "streams", "live event streams at once");
  if (w.max_streams >= w.max_clients)
    m.fail(YAML::Node(), "max_streams", std::to_string(w.max_streams),
           "fewer than web.max_clients (" + std::to_string(w.max_clients) + "), so that API calls are still served");
  m.finish();
}

void readDiagnostics(MapReader m, DiagnosticsConfig& d) {
  d.scan_folder = m.text("scan_folder", d.scan_folder, "where failed scans are saved");
  d.max_scans = m.integer("max_scans", d.max_scans, 0, 100000, "scans", "oldest removed beyond this");
  d.fault_log_size = m.integer("fault_log_size", d.fault_log_size, 1, 100000, "faults", "bounded fault log");
  m.finish();
}

}  // namespace

namespace config {

FaultInjection readFault(MapReader m) {
  FaultInjection f;
  f.fail_on_connect = m.flag("fail_on_connect", f.fail_on_connect, "device refuses to connect");
  f.fail_after_ops = m.integer("fail_after_ops", f.fail_after_ops, 0, 1000000, "operations",
                               "operation N and every later one fail; 0 never");
  f.latency_ms = m.number("latency_ms", f.latency_ms, 0, 60000, "ms", "added to every operation");
  f.disconnect_after_ops = m.integer("disconnect_after_ops", f.disconnect_after_ops, 0, 1000000, "operations",
                                     "device vanishes during operation N; 0 never");
  f.throw_after_ops = m.integer("throw_after_ops", f.throw_after_ops, 0, 1000000, "operations",
                                "operation N throws an exception, once, as a driver's defect would; 0 never");
  m.finish();
  return f;
}

}  // namespace config

Expected<StationConfig> parseStationConfig(const std::string& path,
                                           std::vector<config::KeyDoc>* docs) {
  config::ReadContext ctx{path, docs};
  const auto file = config::loadYamlFile(path, "the station configuration");
  if (!file.error.empty()) return Error{file.error};
  const YAML::Node& doc = file.root;
  try {
    if (!doc.IsMap()) {
      MapReader(doc, "", &ctx).fail(doc, "(top level)", config::describe(doc), "a map of sections");
    }
    StationConfig c;
    c.source_file = path;
    MapReader root(doc, "", &ctx);
    {
      auto s = root.map("station");
      c.name = s.text("name", c.name, "station name, in logs and telemetry");
      c.tick_ms = s.number("tick_ms", c.tick_ms, 1, 100, "ms", "supervisor tick");
      c.kind = s.choice("kind", c.kind,
                        "bin: parts from a bin with a depth camera; conveyor: bits sorted off a belt with a 2D camera (the conveyor section)");
      s.finish();
    }
    const bool conveyor = c.kind == StationKind::kConveyor;
    readCamera(root.map("camera"), c.camera);
    readPerception(root.map("perception"), c.perception);
    readRobot(root.map("robot"), c.robot);
    readGripper(root.map("gripper"), c.gripper);
    readDio(root.map("dio"), c.dio);
    readPlc(root.map("plc"), c.plc);
    if (conveyor) {
      if (root.mapList("parts", "part recipes; PartId indexes this list").size())
        root.fail(YAML::Node(), "parts", "part recipes", "none on a conveyor station (station.kind conveyor: its classes are conveyor.detector.classes)");
      root.map("conveyor");  // read by the conveyor loader
    } else {
      readParts(root, c.parts);
      if (root.map("conveyor").present())
        root.fail(YAML::Node(), "conveyor", "a conveyor section", "none on a bin station (station.kind bin)");
    }
    readBin(root.map("bin"), c.bin);
    readSim(root.map("sim"), c.sim, conveyor ? 1 : c.parts.size());
    readCycle(root.map("cycle"), c.cycle);
    if (c.cycle.place_poses.empty())
      root.fail(YAML::Node(), "cycle.place_poses", "no place poses", "at least one pose");
    readDiagnostics(root.map("diagnostics"), c.diagnostics);
    {
      auto t = root.map("telemetry");
      c.telemetry.dds = t.flag("dds", c.telemetry.dds, "publish station telemetry on DDS");
      c.telemetry.domain_id = t.integer("domain_id", c.telemetry.domain_id, 0, 232, "", "telemetry DDS domain");
      c.telemetry.period_ms = t.number("period_ms", c.telemetry.period_ms, 10, 60000, "ms", "telemetry period");
      t.finish();
    }
    readWeb(root.map("web"), c.web);
    if (c.web.enabled && c.plc.backend == PlcBackend::kModbusTcp && c.web.port == c.plc.port && c.web.bind_address == c.plc.bind_address)
      root.fail(YAML::Node(), "web.port", std::to_string(c.web.port), "a port other than plc.port");
    if (c.gripper.backend == GripperBackend::kSim && c.robot.backend != RobotBackend::kSim)
      root.fail(YAML::Node(), "gripper.backend", std::string("sim with robot backend ") + name(c.robot.backend),
                "can or dio (the simulated gripper moves simulated parts with the simulated robot)");
    for (size_t i = 0; i < c.parts.size(); ++i) {
      const auto& grasps = c.parts[i].grasps;
      if (std::none_of(grasps.begin(), grasps.end(), [&](const GraspConfig& g) { return c.gripper.makes(g.gripper); }))
        root.fail(YAML::Node(), "parts[" + std::to_string(i) + "].grasps",
                  std::string("no grasp for gripper.kind ") + name(c.gripper.kind),
                  "at least one grasp with that gripper");
    }
    if (c.gripper.backend == GripperBackend::kDio) {
      if (!c.dio.outputs.count("valve_close"))
        root.fail(YAML::Node(), "dio.outputs.valve_close", "no channel", "a channel (gripper backend dio)");
      if (!c.dio.inputs.count("part_present"))
        root.fail(YAML::Node(), "dio.inputs.part_present", "no channel", "a channel (gripper backend dio)");
    }
    root.finish();
    return c;
  } catch (const config::ConfigError& e) {
    return Error{e.what()};
  } catch (const std::exception& e) {
    return Error{path + ": " + e.what()};
  }
}

Expected<StationConfig> loadStationConfig(const std::string& path) {
  return parseStationConfig(path, nullptr);
}

}  // namespace picker
