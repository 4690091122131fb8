#pragma once
// Robot and board pose files for hand-eye calibration.
//   YAML: poses: [{position_mm: [x, y, z], rpy_deg: [rx, ry, rz]} | {matrix: [16 numbers, row-major]}, ...]
//   CSV:  one pose per line, "x,y,z,rx,ry,rz" (mm, degrees, fixed-axis XYZ as the register map) or
//         16 numbers (a 4x4, row-major); blank lines, '#' comments and a header line are skipped.
//   Pairs (OpenCV YAML, as handeye_calib_camodocal writes): frameCount, T1_i (base_T_flange),
//         T2_i (camera_T_board), 4x4 each.
// `unit_mm` scales translations to millimetres (1000 for files in metres).
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker::calibration {

// One line of a numeric CSV: '#' comments dropped, numbers between ',', ';', tabs or spaces.
// nullopt when a word is not a number; an empty list for a blank line.
std::optional<std::vector<double>> numbersOnLine(std::string line);

Expected<std::vector<Pose>> readPoseFile(const std::string& path, double unit_mm = 1.0);
Status writePoseFile(const std::string& path, const std::vector<Pose>& poses);

struct PosePairs {
  std::vector<Pose> base_T_flange, camera_T_board;
};
Expected<PosePairs> readPairsFile(const std::string& path, double unit_mm);

}  // namespace picker::calibration
