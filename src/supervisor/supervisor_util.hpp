#pragma once
// Small helpers the supervisor's translation units share.
#include <chrono>
#include <future>
#include <sstream>
#include <string>

#include "core/pose.hpp"

namespace picker::detail {

inline std::string poseText(const Pose& p) {
  const Eigen::Vector3d t = p.translation();
  const Eigen::Vector3d r = rpyDegFromRotation(p.linear());
  std::ostringstream s;
  s.precision(1);
  s << std::fixed << "(" << t.x() << ", " << t.y() << ", " << t.z() << ") mm, rpy (" << r.x()
    << ", " << r.y() << ", " << r.z() << ") deg";
  return s.str();
}

template <typename T>
bool ready(const std::future<T>& f) {
  return f.valid() && f.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
}


}  // namespace picker::detail
