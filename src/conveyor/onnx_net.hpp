#pragma once
// Reading an ONNX network for OpenCV's DNN module on the CPU, for the conveyor's detector and
// classifier: errors name the file and what OpenCV said.
#include <opencv2/dnn.hpp>

#include <string>

#include "core/error.hpp"

namespace picker::conveyor {

// `what` names the network in errors ("detector model FILE").
Expected<cv::dnn::Net> readOnnxNet(const std::string& path, const std::string& what);

// One pass over `input`; the output, or an error naming `what` and what did not fit.
Expected<cv::Mat> tryForward(cv::dnn::Net& net, const cv::Mat& blob, const std::string& what, const std::string& input_desc);

// "1 x 1200 x 17"
std::string shapeOf(const cv::Mat& m);

}  // namespace picker::conveyor
