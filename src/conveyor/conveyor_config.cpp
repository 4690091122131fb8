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

Expected<ConveyorConfig> loadConveyorConfig(const std::string& path, std::vector<config::KeyDoc>* docs) {
  config::ReadContext ctx{path, docs};
  const auto file = config::loadYamlFile(path, "the conveyor configuration");
  if (!file.error.empty()) return Error{file.error};
  const YAML::Node& doc = file.root;
  try {
    if (!doc.IsMap()) MapReader(doc, "", &ctx).fail(doc, "(top level)", config::describe(doc), "a map of sections");
    ConveyorConfig c;
    c.source_file = path;
    MapReader root(doc, "", &ctx);
    {
      auto s = root.map("station");
      c.name = s.text("name", "conveyor", "station name, in logs");
      s.finish();
    }
    auto cv = root.map("conveyor");
    {
      auto cam = cv.map("camera");
      const auto size = cam.numberList("image_size", 2, {640, 480}, 64, 8192, "px", "the 2D camera's frame, width and height");
      c.image_size = cv::Size(static_cast<int>(size[0]), static_cast<int>(size[1]));
      c.calibration_file = cam.filePath("calibration_file", "", true,
                                        "pixel to belt millimetres: a `picker calib twopoint` or `picker calib homography` file");
      cam.finish();
    }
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
    cv.finish();
    root.finish();
    return c;
  } catch (const config::ConfigError& e) {
    return Error{e.what()};
  } catch (const std::exception& e) {
    return Error{path + ": " + e.what()};
  }
}

}  // namespace picker::conveyor
