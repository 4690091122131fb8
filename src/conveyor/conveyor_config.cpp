#include "conveyor/conveyor_config.hpp"

#include "core/config_reader.hpp"

namespace picker::conveyor {

using config::MapReader;

namespace {

void readDetector(MapReader d, DetectorOptions& o) {
  o.model = d.filePath("model", "", true, "the detector's ONNX network (YOLOv5 or YOLOv8 output layout)");
  const auto size = d.numberList("input_size", 2, {640, 480}, 32, 4096, "px",
                                 "the network's input, width and height (multiples of 32); frames are letterboxed into it");
  o.input_size = cv::Size(static_cast<int>(size[0]), static_cast<int>(size[1]));
  if (o.input_size.width % 32 || o.input_size.height % 32)
    d.fail(YAML::Node(), "input_size", std::to_string(o.input_size.width) + " x " + std::to_string(o.input_size.height),
           "multiples of 32");
  o.rgb = d.flag("rgb", false, "the network takes RGB (ultralytics exports); false: BGR, as picker's own model");
  o.threads = d.integer("threads", 0, 0, 64, "", "OpenCV's worker threads for the network; 0: as many as cores");
  const double min_score = d.number("min_score", 0.5, 0.01, 1, "", "lowest score kept, for classes that do not set their own");
  const double nms_iou = d.number("nms_iou", 0.5, 0.05, 1, "",
                                  "two boxes of one class (of any, with a classifier) overlapping more (IoU) are one part, for classes that do not set their own");
  o.nms_iou = nms_iou;
  o.cross_class_iou = d.number("cross_class_iou", 0.7, 0.05, 1, "",
                               "boxes of two classes overlapping more (IoU) are one part: the weaker is dropped");
  o.classes.clear();
  for (auto& k : d.mapList("classes", "the classes, in the network's output order; class_id indexes this list")) {
    DetectorClass c;
    c.name = k.text("name", "", "class name, as the sorting recipe and the PLC name it");
    if (c.name.empty()) k.fail(YAML::Node(), "name", "no value", "a non-empty name");
    for (const auto& other : o.classes)
      if (other.name == c.name) k.fail(YAML::Node(), "name", "\"" + c.name + "\" again", "a name no other class has");
    c.min_score = k.number("min_score", min_score, 0.01, 1, "", "lowest score kept for this class");
    c.nms_iou = k.number("nms_iou", nms_iou, 0.05, 1, "", "IoU above which two boxes of this class are one part");
    k.finish();
    o.classes.push_back(c);
  }
  if (o.classes.empty()) d.fail(YAML::Node(), "classes", "no classes", "at least one class");
  d.finish();
}

void readOrientation(MapReader m, OrientationOptions& o) {
  o.blur_sigma_px = m.number("blur_sigma_px", o.blur_sigma_px, 0, 10, "px", "Gaussian smoothing before Canny");
  o.canny_low = m.number("canny_low", o.canny_low, 1, 1000, "", "Canny's lower hysteresis threshold");
  o.canny_high = m.number("canny_high", o.canny_high, 1, 1000, "", "Canny's upper hysteresis threshold");
  if (o.canny_high <= o.canny_low)
    m.fail(YAML::Node(), "canny_high", std::to_string(o.canny_high), "more than canny_low");
  o.pad_px = m.integer("pad_px", o.pad_px, 0, 100, "px", "margin around a detection box searched for the part's edges");
  o.end_share = m.number("end_share", o.end_share, 0.05, 0.45, "",
                         "share of the length, at each end, whose widths tell the shank from the tip");
  m.finish();
}

}  // namespace

namespace {

void readModbusBelt(MapReader m, ModbusBeltConfig& k) {
  k.address = m.text("address", k.address, "modbus-tcp belt: the drive's (or coupler's) address");
  k.port = m.integer("port", k.port, 1, 65535, "", "its TCP port");
  k.unit_id = m.integer("unit_id", k.unit_id, 0, 255, "", "its Modbus unit id");
  k.poll_ms = m.number("poll_ms", k.poll_ms, 1, 1000, "ms", "one exchange (run, speed, encoder, fault) every this long");
  k.response_timeout_ms = m.number("response_timeout_ms", k.response_timeout_ms, 10, 5000, "ms",
                                   "no answer this long: the drive is lost (and tried again every 500 ms)");
  k.run_coil = m.integer("run_coil", k.run_coil, 0, 65535, "", "coil address (0-based): on runs the belt");
  k.speed_register = m.integer("speed_register", k.speed_register, 0, 65535, "", "holding register address: the set speed");
  k.speed_units_per_mm_s = m.number("speed_units_per_mm_s", k.speed_units_per_mm_s, 0.001, 1000, "",
                                    "the speed register's units per mm/s (10: tenths of a mm/s)");
  k.encoder_register = m.integer("encoder_register", k.encoder_register, 0, 65534, "",
                                 "input register address: the encoder's 32-bit count, in it and the next");
  k.encoder_word_order = m.choice("encoder_word_order", k.encoder_word_order, "the count's word order (abcd: high word first)");
  k.counts_per_mm = m.number("counts_per_mm", k.counts_per_mm, 0.001, 100000, "counts/mm",
                             "encoder counts per millimetre of belt (negative travel: swap the encoder's channels)");
  k.fault_input = m.integer("fault_input", k.fault_input, -1, 65535, "",
                            "discrete input address, on while the drive is in fault; -1: the drive has none");
  m.finish();
}

void readCamera(MapReader cam, ConveyorConfig& c) {
  using B = Camera2dConfig::Backend;
  auto& k = c.camera;
  k.backend = cam.choice("backend", k.backend,
                         "where frames come from: the simulated belt, a V4L2 device (a UVC webcam), a GStreamer pipeline, a video file, or a folder of images");
  if (k.backend == B::kFile || k.backend == B::kFolder)
    k.source = cam.filePath("source", "", true, "v4l2: the device (/dev/video0); gstreamer: a pipeline ending in appsink; file: a video; folder: images, replayed in name order");
  else
    k.source = cam.text("source", "", "v4l2: the device (/dev/video0); gstreamer: a pipeline ending in appsink; file: a video; folder: images, replayed in name order");
  if ((k.backend == B::kV4l2 || k.backend == B::kGstreamer) && k.source.empty())
    cam.fail(YAML::Node(), "source", "no value", std::string("the ") + name(k.backend) + (k.backend == B::kV4l2 ? " device" : " pipeline"));
  const auto size = cam.numberList("image_size", 2, {640, 480}, 64, 8192, "px", "the 2D camera's frame, width and height");
  c.image_size = cv::Size(static_cast<int>(size[0]), static_cast<int>(size[1]));
  k.size = c.image_size;
  k.fps = cam.number("fps", 10, 0.5, 240, "Hz", "frames asked of the camera, and the rate the vision runs at");
  k.exposure = cam.number("exposure", -1, -1, 100000, "V4L2 units (100 us)", "fixed exposure; -1: the camera's automatic exposure");
  k.capture_timeout_ms = cam.number("capture_timeout_ms", 1000, 10, 60000, "ms", "no frame for this long: the camera is lost");
  k.latency_ms = cam.number("latency_ms", 0, 0, 1000, "ms", "from exposure to the frame's arrival: the encoder is read back by it");
  k.loop = cam.flag("loop", true, "file and folder: start again at the end; false: the end is a lost camera");
  c.calibration_file = cam.filePath("calibration_file", "", true,
                                    "pixel to belt millimetres: a `picker calib twopoint` or `picker calib homography` file");
  c.camera_fault = config::readFault(cam.map("fault"));
  cam.finish();
}

void readPick(MapReader m, PickConfig& p) {
  p.base_T_belt = m.pose("base_T_belt", p.base_T_belt,
                         "the belt frame in the robot's base frame: origin under the image's centre on the belt's surface, x along the travel, y across (the image's up), z up");
  const auto w = m.numberList("window_mm", 2, {p.window_from_mm, p.window_to_mm}, -10000, 10000, "mm",
                              "the robot's reach along the belt (belt x), upstream end first");
  p.window_from_mm = w[0];
  p.window_to_mm = w[1];
  if (p.window_to_mm <= p.window_from_mm)
    m.fail(YAML::Node(), "window_mm", "[" + std::to_string(w[0]) + ", " + std::to_string(w[1]) + "]", "an upstream end below the downstream end");
  p.grasp_height_mm = m.number("grasp_height_mm", p.grasp_height_mm, 0, 50, "mm", "the TCP above the belt when the fingers meet");
  p.approach_speed = m.number("approach_speed", p.approach_speed, 0.01, 1, "", "the move above a bit, as a share of the robot's maximum");
  p.descend_speed = m.number("descend_speed", p.descend_speed, 0.01, 1, "", "the move down onto it");
  p.lead_ms = m.number("lead_ms", p.lead_ms, 0, 5000, "ms", "the robot is above the bit at least this long before it descends (timing margin)");
  p.min_class_share = m.number("min_class_share", p.min_class_share, 0, 1, "",
                               "the voted class's share of a bit's votes below which it is rejected, not sorted");
  p.attempts_per_bit = m.integer("attempts_per_bit", p.attempts_per_bit, 1, 100, "",
                                 "failed grasps on one bit before it is left: to pass by (counted missed) or, on a standing belt, to the operator");
  p.neighbour_margin_mm = m.number("neighbour_margin_mm", p.neighbour_margin_mm, 0, 50, "mm",
                                   "each neighbour's seen outline is grown by this before the fingers' footprint is checked against it "
                                   "(the vision's error); a bit the fingers cannot reach without touching one is not picked until they have gone "
                                   "(on a standing belt: left to the operator, StopReason 21)");
  m.finish();
}

void readSorting(MapReader m, SortingConfig& s, const std::vector<DetectorClass>& classes, int place_slots) {
  const int max_slot = place_slots > 0 ? place_slots - 1 : 65535;
  const std::string slots_text = place_slots > 0 ? " (cycle.place_poses has " + std::to_string(place_slots) + ")" : "";
  s.reject_slot = m.integer("reject_slot", 0, 0, 65535, "", "place slot of bits whose class has none, or whose class the votes left unsure");
  if (s.reject_slot > max_slot) m.fail(YAML::Node(), "reject_slot", "\"" + std::to_string(s.reject_slot) + "\"", "a place slot" + slots_text);
  s.slot_of_class.assign(classes.size(), s.reject_slot);
  std::vector<bool> set(classes.size(), false);
  for (auto& r : m.mapList("slots", "class to place slot (an index into cycle.place_poses)")) {
    const std::string name = r.text("class", "", "a class name from conveyor.detector.classes");
    const int slot = r.integer("slot", 0, 0, 65535, "", "its place slot");
    size_t i = 0;
    while (i < classes.size() && classes[i].name != name) ++i;
    if (i == classes.size()) r.fail(YAML::Node(), "class", "\"" + name + "\"", "a class of conveyor.detector.classes");
    if (set[i]) r.fail(YAML::Node(), "class", "\"" + name + "\" again", "one slot per class");
    if (slot > max_slot) r.fail(YAML::Node(), "slot", "\"" + std::to_string(slot) + "\"", "a place slot" + slots_text);
    r.finish();
    set[i] = true;
    s.slot_of_class[i] = slot;
  }
  m.finish();
}

void readTracking(MapReader m, TrackerOptions& t) {
  t.gate_mm = m.number("gate_mm", t.gate_mm, 0.5, 100, "mm", "a detection this near a tracked bit's place on the belt is that bit");
  t.confirm_hits = m.integer("confirm_hits", t.confirm_hits, 1, 100, "frames", "seen this often before it may be picked");
  t.max_misses = m.integer("max_misses", t.max_misses, 1, 100, "frames", "an unconfirmed bit not seen this often where the camera looks is dropped");
  t.vanish_misses = m.integer("vanish_misses", t.vanish_misses, 1, 10000, "frames",
                              "a confirmed bit not seen this often in a row where the camera looks, the belt standing since it was "
                              "last seen, has gone (taken by hand, or a second sighting of one picked) and is dropped");
  m.finish();
}

void readSim(MapReader m, ConveyorSimConfig& s) {
  s.pitch_mm = m.number("pitch_mm", s.pitch_mm, 20, 10000, "mm", "simulated belt: belt per bit, on average (bits lie at random, apart)");
  s.px_per_mm = m.number("px_per_mm", s.px_per_mm, 0.5, 50, "px/mm", "the simulated camera's scale (the calibration file must agree)");
  s.exposure_ms = m.number("exposure_ms", s.exposure_ms, 0, 100, "ms", "the simulated camera's exposure: motion blur at belt speed");
  s.noise_sigma = m.number("noise_sigma", s.noise_sigma, 0, 50, "grey levels", "the simulated camera's sensor noise");
  s.min_gap_mm = m.number("min_gap_mm", s.min_gap_mm, 0, 100, "mm",
                          "simulated belt: the least gap between two bits' outlines (1 mm: touching; 6 mm: room for a finger between most pairs, though not beside a long bit lying parallel)");
  m.finish();
}

}  // namespace

Expected<ConveyorConfig> loadConveyorConfig(const std::string& path, std::vector<config::KeyDoc>* docs, int place_slots) {
  config::ReadContext ctx{path, docs};
  const auto file = config::loadYamlFile(path, "the conveyor configuration");
  if (!file.error.empty()) return Error{file.error};
  const YAML::Node& doc = file.root;
  try {
    if (!doc.IsMap()) MapReader(doc, "", &ctx).fail(doc, "(top level)", config::describe(doc), "a map of sections");
    ConveyorConfig c;
    c.source_file = path;
    // The top level and its other sections are the station loader's.
    MapReader root(doc, "", &ctx);
    auto cv = root.map("conveyor");
    readCamera(cv.map("camera"), c);
    readDetector(cv.map("detector"), c.detector);
    {
      auto k = cv.map("classifier");
      c.classifier.model = k.filePath("model", "", false,
                                      "the classifier's ONNX network; empty: the detector's own class stands");
      const auto patch = k.numberList("patch_px", 2, {304, 48}, 16, 1024, "px",
                                      "the cut along each bit the classifier sees, length and width (as it was trained)");
      c.classifier.patch = cv::Size(static_cast<int>(patch[0]), static_cast<int>(patch[1]));
      k.finish();
      c.detector.class_agnostic = !c.classifier.model.empty();
    }
    readOrientation(cv.map("orientation"), c.orientation);
    {
      auto b = cv.map("belt");
      c.belt.backend = b.choice("backend", c.belt.backend,
                                "the belt's drive and encoder: the simulated belt, or a Modbus TCP drive or coupler (the modbus section)");
      c.belt.speed_mm_s = b.number("speed_mm_s", c.belt.speed_mm_s, 0, 2000, "mm/s", "the belt's speed while the station runs; 0: a stopped belt (the seed's case)");
      c.belt.stall_timeout_ms = b.number("stall_timeout_ms", c.belt.stall_timeout_ms, 50, 60000, "ms",
                                         "the drive runs but its encoder counts no travel this long: the belt is stalled or "
                                         "its encoder lost, and the station aborts (StopReason 26)");
      c.belt.fault = config::readFault(b.map("fault"));
      readModbusBelt(b.map("modbus"), c.belt.modbus);
      b.finish();
    }
    readPick(cv.map("pick"), c.pick);
    readSorting(cv.map("sorting"), c.sorting, c.detector.classes, place_slots);
    readTracking(cv.map("tracking"), c.tracking);
    c.tracking.classes = static_cast<int>(c.detector.classes.size());
    readSim(cv.map("sim"), c.sim);
    c.empty_belt_s = cv.number("empty_belt_s", c.empty_belt_s, 0.5, 86400, "s",
                               "no bit seen or on its way for this long: Suspended with StopReason BeltEmpty");
    cv.finish();
    return c;
  } catch (const config::ConfigError& e) {
    return Error{e.what()};
  } catch (const std::exception& e) {
    return Error{path + ": " + e.what()};
  }
}

}  // namespace picker::conveyor
