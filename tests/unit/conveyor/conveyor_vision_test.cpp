// The conveyor station's vision: its configuration's errors, the detector's model checks,
// letterboxing and output layouts, and the whole frame (detect, orient, place on the belt) against
// the simulated belt's truth, on seeds training never used.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "conveyor/bit_classifier.hpp"
#include "conveyor/bit_detector.hpp"
#include "conveyor/conveyor_config.hpp"
#include "conveyor/conveyor_vision.hpp"
#include "sim/conveyor.hpp"

namespace picker::conveyor {
namespace {

namespace fs = std::filesystem;
const std::string kCfgDir = PICKER_SOURCE_DIR "/firmware_cfg";
const std::string kShipped = kCfgDir + "/conveyor.yaml";

std::string readFile(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

double gap(double a, double b, double period) {
  const double d = std::fmod(std::abs(a - b), period);
  return std::min(d, period - d);
}

double iou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double inter = (a & b).area();
  return inter <= 0 ? 0 : inter / (a.area() + b.area() - inter);
}

// The shipped file with its relative paths made absolute, edited, in a temporary folder.
class ConveyorConfigVariant : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("picker-conveyor-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    original_ = readFile(kShipped);
    replace(original_, "model: models/", "model: " + kCfgDir + "/models/");  // the detector's
    replace(original_, "model: models/", "model: " + kCfgDir + "/models/");  // the classifier's
    replace(original_, "calibration_file: conveyor-calibration.yaml", "calibration_file: " + kCfgDir + "/conveyor-calibration.yaml");
  }
  void TearDown() override { fs::remove_all(dir_); }
  static void replace(std::string& t, const std::string& from, const std::string& to) {
    const auto at = t.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
  }
  std::string variant(const std::string& from, const std::string& to) {
    std::string t = original_;
    replace(t, from, to);
    const std::string p = (dir_ / "conveyor.yaml").string();
    std::ofstream(p) << t;
    return p;
  }
  std::string error(const std::string& from, const std::string& to) {
    auto c = loadConveyorConfig(variant(from, to));
    EXPECT_FALSE(c.ok()) << "taken: " << from << " -> " << to;
    return c.ok() ? "" : c.error().message;
  }
  fs::path dir_;
  std::string original_;
};

TEST(ConveyorConfig, ShippedFileLoads) {
  auto c = loadConveyorConfig(kShipped);
  ASSERT_TRUE(c.ok()) << c.error().message;
  ASSERT_EQ(c->detector.classes.size(), 12u);
  EXPECT_EQ(c->detector.classes[0].name, "1s");
  EXPECT_EQ(c->detector.classes[11].name, "PH2L");
  // The classes are the simulated belt's, in its class-id order.
  for (size_t i = 0; i < 12; ++i) EXPECT_EQ(c->detector.classes[i].name, sim::screwdriverBits()[i].name);
  EXPECT_EQ(c->image_size, cv::Size(640, 480));
}

TEST_F(ConveyorConfigVariant, ErrorsNameTheKey) {
  EXPECT_NE(error("    input_size: [640, 480]", "    input_size: [650, 480]").find("conveyor.detector.input_size"), std::string::npos);
  EXPECT_NE(error("    min_score: 0.4", "    min_score: 1.5").find("conveyor.detector.min_score"), std::string::npos);
  EXPECT_NE(error("    nms_iou: 0.5", "    nms_iou: 0.5\n    thresh: 3").find("conveyor.detector.thresh"), std::string::npos);
  const std::string dup = error("      - {name: \"3s\"}", "      - {name: \"1s\"}");
  EXPECT_NE(dup.find("conveyor.detector.classes[1].name"), std::string::npos) << dup;
  EXPECT_NE(dup.find("a name no other class has"), std::string::npos) << dup;
  const std::string canny = error("    canny_high: 90", "    canny_high: 20");
  EXPECT_NE(canny.find("conveyor.orientation.canny_high"), std::string::npos) << canny;
  const std::string model = error("model: " + kCfgDir + "/models/conveyor-bits.onnx", "model: /nowhere/bits.onnx");
  EXPECT_NE(model.find("conveyor.detector.model"), std::string::npos) << model;
  EXPECT_NE(model.find("/nowhere/bits.onnx"), std::string::npos) << model;
}

TEST_F(ConveyorConfigVariant, ACalibrationWithoutPixelToWorldIsRefused) {
  // A depth camera's hand-eye file is a calibration, but not one that maps the belt's pixels.
  const std::string handeye = (dir_ / "handeye.yaml").string();
  std::ofstream(handeye) << "%YAML:1.0\n---\ncalibration_type: handeye\n";
  auto c = loadConveyorConfig(variant("calibration_file: " + kCfgDir + "/conveyor-calibration.yaml", "calibration_file: " + handeye));
  ASSERT_TRUE(c.ok()) << c.error().message;
  auto v = ConveyorVision::create(c.value());
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.error().message.find("conveyor.camera.calibration_file"), std::string::npos) << v.error().message;
  EXPECT_NE(v.error().message.find("picker calib twopoint"), std::string::npos) << v.error().message;
}

DetectorOptions shippedDetector() {
  auto c = loadConveyorConfig(kShipped);
  EXPECT_TRUE(c.ok());
  return c.ok() ? c->detector : DetectorOptions{};
}

TEST(BitDetector, RefusesWhatIsNotItsModel) {
  auto o = shippedDetector();
  o.model = PICKER_SOURCE_DIR "/firmware_cfg/conveyor.yaml";  // YAML, not ONNX
  auto d = BitDetector::load(o);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.error().message.find("cannot read it as an ONNX network"), std::string::npos) << d.error().message;
  o = shippedDetector();
  o.classes.pop_back();  // 11 classes for a 12-class network
  d = BitDetector::load(o);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.error().message.find("for the 11 classes configured"), std::string::npos) << d.error().message;
  EXPECT_NE(d.error().message.find("x 17"), std::string::npos) << d.error().message;  // the shape it has
}

struct Frame {
  sim::ConveyorImage image;
  std::vector<Detection> found;
};

// Each truth bit: the detection that overlaps it best, or null.
const Detection* match(const std::vector<Detection>& found, const sim::BitTruth& t, double scale = 1) {
  const cv::Rect2d truth(t.box_px.x * scale, t.box_px.y * scale, t.box_px.width * scale, t.box_px.height * scale);
  const Detection* best = nullptr;
  double best_iou = 0.5;
  for (const auto& d : found)
    if (iou(d.box_px, truth) > best_iou) best_iou = iou(d.box_px, truth), best = &d;
  return best;
}

// As shipped, the detector only finds bits (the classifier names them): every one, tightly boxed.
TEST(BitDetector, FindsEveryBitOnUnseenBelts) {
  const auto o = shippedDetector();
  ASSERT_TRUE(o.class_agnostic);
  auto d = BitDetector::load(o);
  ASSERT_TRUE(d.ok()) << d.error().message;
  int bits = 0, boxed = 0, extra = 0;
  for (uint64_t seed : {880001u, 880002u, 880003u}) {
    const auto img = sim::renderConveyorImage(seed, 12, {});
    const auto found = d.value()->detect(img.bgr);
    for (const auto& t : img.bits) {
      ++bits;
      const auto* m = match(found, t);
      boxed += m && iou(m->box_px, cv::Rect2d(t.box_px)) > 0.75;
    }
    extra += static_cast<int>(found.size()) - static_cast<int>(img.bits.size());
  }
  EXPECT_GE(boxed, bits - 1) << "of " << bits;
  EXPECT_LE(extra, 1);
}

TEST(BitDetector, LetterboxedFramesComeBackInTheFramesPixels) {
  auto d = BitDetector::load(shippedDetector());
  ASSERT_TRUE(d.ok()) << d.error().message;
  const auto img = sim::renderConveyorImage(880011, 10, {});
  // Twice the size (scaled down into the network), and wider (padded above and below).
  cv::Mat big, wide(480, 800, CV_8UC3, cv::Scalar(40, 40, 40));
  cv::resize(img.bgr, big, cv::Size(1280, 960), 0, 0, cv::INTER_LINEAR);
  img.bgr.copyTo(wide(cv::Rect(80, 0, 640, 480)));
  const auto found_big = d.value()->detect(big);
  const auto found_wide = d.value()->detect(wide);
  int big_ok = 0, wide_ok = 0;
  for (const auto& t : img.bits) {
    const auto* b = match(found_big, t, 2.0);
    big_ok += b != nullptr;
    sim::BitTruth shifted = t;
    shifted.box_px.x += 80;
    const auto* w = match(found_wide, shifted);
    wide_ok += w != nullptr;
  }
  const int n = static_cast<int>(img.bits.size());
  EXPECT_GE(big_ok, n - 1) << "of " << n;
  EXPECT_GE(wide_ok, n - 1) << "of " << n;
}

TEST(BitDetector, ReadsTheYolov8LayoutAsTheYolov5One) {
  auto o5 = shippedDetector();
  o5.class_agnostic = false;  // scored by class: objectness x class score in both layouts
  auto o8 = o5;
  o8.model = PICKER_DATA_DIR "/conveyor/conveyor-bits-yolov8.onnx";
  auto d5 = BitDetector::load(o5);
  auto d8 = BitDetector::load(o8);
  ASSERT_TRUE(d5.ok()) << d5.error().message;
  ASSERT_TRUE(d8.ok()) << d8.error().message;
  const auto img = sim::renderConveyorImage(880021, 12, {});
  const auto a = d5.value()->detect(img.bgr), b = d8.value()->detect(img.bgr);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].class_id, b[i].class_id);
    EXPECT_NEAR(a[i].score, b[i].score, 1e-4);
    EXPECT_GT(iou(a[i].box_px, b[i].box_px), 0.999);
  }
}

// The cut the classifier sees (and scripts/train-conveyor-classifier.py trains on): centred on the
// bit, x along the heading (counter-clockwise as seen, image y up), y across it.
TEST(BitClassifier, CutsAlongTheHeading) {
  cv::Mat img(200, 300, CV_8UC3, cv::Scalar::all(0));
  const cv::Point2d c(150, 100);
  img.at<cv::Vec3b>(100, 170) = {255, 255, 255};  // 20 px to the right of the centre
  img.at<cv::Vec3b>(80, 150) = {0, 0, 255};       // 20 px above it
  const cv::Size patch(61, 21);
  const auto brightest = [](const cv::Mat& p, int channel) {
    cv::Mat plane;
    cv::extractChannel(p, plane, channel);
    double top = 0;
    cv::Point at;
    cv::minMaxLoc(plane, nullptr, &top, nullptr, &at);
    return top > 0 ? at : cv::Point(-1, -1);
  };
  // Heading 0: along +x; the white dot lies 20 px ahead of the patch's centre (30, 10).
  EXPECT_EQ(brightest(BitClassifier::cut(img, {c, 0}, patch), 0), cv::Point(50, 10));
  // Heading 90 (up in the image): the red dot is ahead, the white one 20 px across, outside.
  const cv::Mat up = BitClassifier::cut(img, {c, 90}, patch);
  EXPECT_EQ(brightest(up, 2), cv::Point(50, 10));
  EXPECT_EQ(brightest(up, 0), cv::Point(-1, -1));
  // Heading 180: the white dot behind the centre.
  EXPECT_EQ(brightest(BitClassifier::cut(img, {c, 180}, patch), 0), cv::Point(10, 10));
}

TEST(BitClassifier, RefusesAModelForAnotherClassCount) {
  auto c = loadConveyorConfig(kShipped);
  ASSERT_TRUE(c.ok()) << c.error().message;
  ASSERT_FALSE(c->classifier.model.empty());
  auto k = BitClassifier::load(c->classifier, 11);
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.error().message.find("not [1, 11]"), std::string::npos) << k.error().message;
  EXPECT_TRUE(BitClassifier::load(c->classifier, 12).ok());
}

TEST(ConveyorVision, EachBitHasItsClassAngleHeadingAndBeltPosition) {
  auto c = loadConveyorConfig(kShipped);
  ASSERT_TRUE(c.ok()) << c.error().message;
  auto v = ConveyorVision::create(c.value());
  ASSERT_TRUE(v.ok()) << v.error().message;
  int bits = 0, right = 0;
  for (uint64_t seed : {880031u, 880032u}) {
    const auto img = sim::renderConveyorImage(seed, 12, {});
    VisionTiming t;
    auto r = v.value()->process(img.bgr, &t);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_GT(t.detection_ms, 0);
    EXPECT_GE(t.total_ms, t.detection_ms);
    for (const auto& truth : img.bits) {
      ++bits;
      for (const auto& b : r.value()) {
        if (std::hypot(b.center_px.x - truth.center_px.x, b.center_px.y - truth.center_px.y) > 6) continue;
        const bool ok = b.oriented && b.class_id == truth.class_id && gap(b.angle_deg, truth.angle_deg, 180) < 2 &&
                        gap(b.heading_deg, truth.heading_deg, 360) < 90 &&
                        std::hypot(b.position_mm.x - truth.center_mm.x, b.position_mm.y - truth.center_mm.y) < 1.0;
        right += ok;
        EXPECT_TRUE(ok) << truth.name << " at " << truth.center_px << ": " << b.class_name << " " << b.angle_deg << " "
                        << b.heading_deg << " " << b.position_mm << " " << b.why_not;
        break;
      }
    }
  }
  EXPECT_GE(right, bits - 1) << "of " << bits;
}

TEST(ConveyorVision, AFrameOfAnotherSizeIsRefused) {
  auto c = loadConveyorConfig(kShipped);
  ASSERT_TRUE(c.ok());
  auto v = ConveyorVision::create(c.value());
  ASSERT_TRUE(v.ok()) << v.error().message;
  auto r = v.value()->process(cv::Mat(600, 800, CV_8UC3, cv::Scalar::all(50)));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("conveyor.camera.image_size"), std::string::npos) << r.error().message;
  // A grey frame of the right size is taken, and an empty belt has no bits.
  auto grey = v.value()->process(cv::Mat(480, 640, CV_8UC1, cv::Scalar::all(50)));
  ASSERT_TRUE(grey.ok()) << grey.error().message;
  EXPECT_TRUE(grey->empty());
}

}  // namespace
}  // namespace picker::conveyor
