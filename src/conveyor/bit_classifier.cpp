#include "conveyor/bit_classifier.hpp"

#include <cmath>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "conveyor/onnx_net.hpp"

namespace picker::conveyor {

struct BitClassifier::Net {
  cv::dnn::Net net;
};

BitClassifier::BitClassifier(ClassifierOptions options, int classes, std::unique_ptr<Net> net)
    : options_(std::move(options)), classes_(classes), net_(std::move(net)) {}
BitClassifier::~BitClassifier() = default;

Expected<std::unique_ptr<BitClassifier>> BitClassifier::load(const ClassifierOptions& o, int classes) {
  const std::string where = "classifier model " + o.model;
  auto read = readOnnxNet(o.model, where);
  if (!read) return read.error();
  auto net = std::make_unique<Net>();
  net->net = read.value();
  auto ran = tryForward(net->net, cv::dnn::blobFromImage(cv::Mat(o.patch, CV_8UC3, cv::Scalar::all(60)), 1 / 255.0), where,
                        "a 3-channel " + std::to_string(o.patch.width) + " x " + std::to_string(o.patch.height) + " patch");
  if (!ran) return ran.error();
  const cv::Mat out = ran.value();
  if (out.dims != 2 || out.size[0] != 1 || out.size[1] != classes)
    return Error{where + ": its output is " + shapeOf(out) + ", not [1, " + std::to_string(classes) + "] for the " +
                 std::to_string(classes) + " classes configured"};
  return std::unique_ptr<BitClassifier>(new BitClassifier(o, classes, std::move(net)));
}

cv::Mat BitClassifier::cut(const cv::Mat& bgr, const BitPose& pose, cv::Size patch) {
  const double h = pose.heading_deg * CV_PI / 180;
  const double ux = std::cos(h), uy = -std::sin(h);  // along the bit, image y down
  const double nx = -uy, ny = ux;                    // across it
  const double hw = (patch.width - 1) / 2.0, hh = (patch.height - 1) / 2.0;
  const cv::Matx23d m(ux, nx, pose.center_px.x - ux * hw - nx * hh, uy, ny, pose.center_px.y - uy * hw - ny * hh);
  cv::Mat out;
  cv::warpAffine(bgr, out, m, patch, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
  return out;
}

std::vector<std::vector<float>> BitClassifier::classify(const cv::Mat& bgr, const std::vector<BitPose>& poses) {
  std::vector<std::vector<float>> out;
  if (poses.empty()) return out;
  std::vector<cv::Mat> patches;
  patches.reserve(poses.size());
  for (const auto& p : poses) patches.push_back(cut(bgr, p, options_.patch));
  net_->net.setInput(cv::dnn::blobFromImages(patches, 1 / 255.0));
  const cv::Mat probs = net_->net.forward();
  for (int i = 0; i < probs.size[0]; ++i) {
    const float* r = probs.ptr<float>(i);
    out.emplace_back(r, r + classes_);
  }
  return out;
}

}  // namespace picker::conveyor
