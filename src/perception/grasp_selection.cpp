// Grasps on the parts found: each configured grasp of each part, checked against the scene (the
// fingers or the pad and tool, the bin) and ordered as perception.grasp_order says.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "perception/cloud_stages.hpp"
#include "perception/recognition.hpp"
#include "perception/two_threads.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

// How far (rad) the wrist turns from the tool orientation `from` to a grasp's.
double wristTurn(const Pose& camera_T_grasp, const Eigen::Matrix3d& from) {
  return Eigen::AngleAxisd(from.transpose() * camera_T_grasp.linear()).angle();
}
}  // namespace

GraspResult selectGrasps(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                         const Pose& base_T_camera, const GraspOptions& o) {
  const auto t0 = Clock::now();
  GraspResult r;
  const Eigen::Vector3d down_in_camera = base_T_camera.linear().transpose() * Eigen::Vector3d(0, 0, -1);
  const double s2 = o.stroke_mm / 2, th = o.finger_thickness_mm, w2 = o.finger_width_mm / 2;
  const double zmin = -(o.finger_length_mm + o.approach_mm);

  // Finger boxes (open), swept from the approach pose to the grasp, in the grasp frame.
  const double step = std::max(3.0, o.clearance_mm * 1.5);
  const SupportCells occupied(scene, step * 0.75 + o.clearance_mm);  // around a box sample: scene points
  // A sample of the gripper (camera frame) outside the bin's inner walls, below its floor, or on the scene.
  const auto blocked = [&](const Eigen::Vector3d& c) {
    if (o.camera_T_bin) {
      const Eigen::Vector3d b = o.camera_T_bin->inverse() * c;
      if (std::abs(b.x()) > o.bin_inner_mm.x() / 2 || std::abs(b.y()) > o.bin_inner_mm.y() / 2 || b.z() < 1.0) return true;
    }
    return occupied.anyWithin(c.cast<float>());
  };
  const auto collides = [&](const Pose& camera_T_grasp) {
    // Sample the swept boxes; query the scene around each sample.
    for (double side : {-1.0, 1.0}) {
      for (double z = zmin; z <= 0.0; z += step) {
        for (double y = -w2; y <= w2 + 1e-9; y += step) {
          for (double x = s2; x <= s2 + th + 1e-9; x += step) {
            const Eigen::Vector3d g(side * x, y, z);
            if (blocked(camera_T_grasp * g)) return true;
          }
        }
      }
    }
    return false;
  };

  // Suction: the tool, a cylinder of the pad's width from seal_depth_mm behind the pad back to the
  // approach start, must be clear of the scene, and the pad's disc must meet the seen surface.
  const double pad_r = o.pad_diameter_mm / 2;
  const auto padRing = [&](double r_max, const auto& each) {
    for (double r = 0; r <= r_max + 1e-9; r += step) {
      const int n = r < 1e-9 ? 1 : static_cast<int>(std::ceil(2 * M_PI * r / step));
      for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        if (!each(r * std::cos(a), r * std::sin(a))) return false;
      }
    }
    return true;
  };
  const std::optional<SupportCells> surface =
      o.kind == GripperKind::kSuction ? std::optional<SupportCells>(std::in_place, scene, o.seal_depth_mm) : std::nullopt;
  const auto suctionBlocked = [&](const Pose& camera_T_grasp) {
    const double z_far = -(o.tool_length_mm + o.approach_mm);
    for (double z = z_far; z <= -(o.seal_depth_mm + o.clearance_mm) + 1e-9; z += step) {
      const bool clear =
          padRing(pad_r, [&](double x, double y) { return !blocked(camera_T_grasp * Eigen::Vector3d(x, y, z)); });
      if (!clear) return true;
    }
    size_t on = 0, all = 0;
    padRing(pad_r, [&](double x, double y) {
      ++all;
      on += surface->anyWithin((camera_T_grasp * Eigen::Vector3d(x, y, 0)).cast<float>());
      return true;
    });
    return static_cast<double>(on) < o.min_seal * static_cast<double>(all);
  };

  // Objects are independent: half on each core, merged in object order.
  std::vector<GraspResult> per_object(objects.size());
  onTwoThreads(objects.size(), [&](size_t i) {
    GraspResult& out = per_object[i];
    const PerceivedPart& obj = objects[i];
    if (obj.covered > o.max_covered) {
      ++out.rejected_covered;
      return;
    }
    for (const auto& g : model.grasps) {
      if (g.gripper != o.kind) continue;
      std::vector<Pose> trials;
      const int spins = model.symmetry == Symmetry::kRotationalZ ? o.spins : 1;
      for (int s = 0; s < spins; ++s) {
        const Pose spin(Eigen::AngleAxisd(2 * M_PI * s / spins, Eigen::Vector3d::UnitZ()));
        trials.push_back(obj.camera_T_part * spin * g.part_T_grasp);
      }
      // A parallel gripper's jaws are alike: the grasp turned half a turn about its approach is the
      // same grasp, and the fingers' footprint the same.
      if (o.kind == GripperKind::kParallel && o.camera_R_tool)
        for (Pose& t : trials) {
          const Pose flipped = t * Pose(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()));
          if (wristTurn(flipped, *o.camera_R_tool) < wristTurn(t, *o.camera_R_tool)) t = flipped;
        }
      // Most vertical approach first (to a thousandth of its cosine); of those, the least turn of
      // the wrist from where the tool comes from.
      const auto steepness = [&](const Pose& p) { return std::lround(1000.0 * p.linear().col(2).dot(down_in_camera)); };
      std::stable_sort(trials.begin(), trials.end(), [&](const Pose& a, const Pose& b) {
        const long sa = steepness(a), sb = steepness(b);
        if (sa != sb) return sa > sb;
        return o.camera_R_tool && wristTurn(a, *o.camera_R_tool) < wristTurn(b, *o.camera_R_tool);
      });
      for (const Pose& camera_T_grasp : trials) {
        if (angleBetweenDeg(camera_T_grasp.linear().col(2), down_in_camera) > o.approach_cone_deg) {
          ++out.rejected_cone;
          break;  // sorted: the rest tilt more
        }
        if (o.kind == GripperKind::kSuction ? suctionBlocked(camera_T_grasp) : collides(camera_T_grasp)) {
          ++out.rejected_collision;
          continue;
        }
        GraspCandidate c;
        c.object = static_cast<int>(i);
        c.name = g.name;
        c.camera_T_grasp = camera_T_grasp;
        c.base_T_grasp = base_T_camera * camera_T_grasp;
        c.score = obj.score;
        out.grasps.push_back(c);
        break;  // one grasp per configured grasp and object
      }
    }
  });
  for (const auto& po : per_object) {
    r.grasps.insert(r.grasps.end(), po.grasps.begin(), po.grasps.end());
    r.rejected_cone += po.rejected_cone;
    r.rejected_collision += po.rejected_collision;
    r.rejected_covered += po.rejected_covered;
  }
  if (o.order == GraspOrder::kMostVisible) {
    std::stable_sort(r.grasps.begin(), r.grasps.end(), [&](const GraspCandidate& a, const GraspCandidate& b) {
      return objects[static_cast<size_t>(a.object)].points > objects[static_cast<size_t>(b.object)].points;
    });
  } else {
    std::stable_sort(r.grasps.begin(), r.grasps.end(), [](const GraspCandidate& a, const GraspCandidate& b) {
      return a.base_T_grasp.translation().z() > b.base_T_grasp.translation().z();
    });
  }
  r.elapsed_ms = msSince(t0);
  return r;
}

}  // namespace picker::perception
