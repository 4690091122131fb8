#include "conveyor/onnx_net.hpp"

namespace picker::conveyor {

Expected<cv::dnn::Net> readOnnxNet(const std::string& path, const std::string& what) {
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNetFromONNX(path);
  } catch (const cv::Exception& e) {
    return Error{what + ": OpenCV cannot read it as an ONNX network: " + e.msg};
  }
  if (net.empty()) return Error{what + ": OpenCV read no network from it"};
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return net;
}

Expected<cv::Mat> tryForward(cv::dnn::Net& net, const cv::Mat& blob, const std::string& what, const std::string& input_desc) {
  try {
    net.setInput(blob);
    return net.forward();
  } catch (const cv::Exception& e) {
    return Error{what + ": it does not run on " + input_desc + ": " + e.msg};
  }
}

std::string shapeOf(const cv::Mat& m) {
  std::string shape;
  for (int i = 0; i < m.dims; ++i) shape += (i ? " x " : "") + std::to_string(m.size[i]);
  return shape;
}

}  // namespace picker::conveyor
