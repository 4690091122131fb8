#pragma once
// Reports a commissioning engineer reads: text (figures, per-view and per-pose errors, warnings)
// and a PNG (detected corners drawn on one view beside a bar chart of per-view errors).
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "calibration/hand_eye.hpp"
#include "calibration/intrinsics.hpp"

namespace picker::calibration {

std::string intrinsicsReport(const IntrinsicsResult& r);
std::string handEyeReport(const HandEyeResult& r, HandEyeSetup setup);

// A bar per value, labelled, with a dashed line at `limit` (skipped when <= 0).
cv::Mat barChart(const std::vector<double>& values, const std::vector<std::string>& labels, const std::string& title,
                 const std::string& unit, double limit, cv::Size size = {640, 480});
// The first used view with its corners, beside the per-view error chart.
cv::Mat intrinsicsPicture(const IntrinsicsResult& r, const BoardOptions& board);
cv::Mat handEyePicture(const HandEyeResult& r);

}  // namespace picker::calibration
