// Grasps on the parts found: each configured grasp of each part, checked against the scene (the
// fingers or the pad and tool, the bin) and ordered as perception.grasp_order says, those on a part
// whose outline the image disputes last.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "perception/cloud_stages.hpp"
#include "perception/recognition.hpp"
#include "perception/two_threads.hpp"

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

// Where the tool may go, in the bin's frame: inside its inner walls by `margin`, and above its floor
// by the tolerance of a floor pixel's depth (a tool just over the floor is not refused).
constexpr double kAboveFloorMm = 1.0;
bool insideBin(const Eigen::Vector3d& bin_point, const Eigen::Vector2d& inner_mm, double margin) {
  return std::abs(bin_point.x()) + margin <= inner_mm.x() / 2 && std::abs(bin_point.y()) + margin <= inner_mm.y() / 2 &&
         bin_point.z() >= kAboveFloorMm;
}

// How far (rad) the wrist turns from the tool orientation `from` to a grasp's.
double wristTurn(const Pose& camera_T_grasp, const Eigen::Matrix3d& from) {
  return Eigen::AngleAxisd(from.transpose() * camera_T_grasp.linear()).angle();
}

// Grasps or pushes on a part whose pose the image's outline disputes go after all others, in the
// order they had: picking the others first often leaves it alone, where the next scan finds it
// whole, and its pose (so where the tool meets it) is the least certain. object(item) is an
// index into objects.
template <typename Item, typename ObjectOf>
void disputedLast(std::vector<Item>& items, const std::vector<PerceivedPart>& objects, const ObjectOf& object) {
  std::stable_partition(items.begin(), items.end(),
                        [&](const Item& i) { return !objects[static_cast<size_t>(object(i))].outline_disagrees; });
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
      if (!insideBin(o.camera_T_bin->inverse() * c, o.bin_inner_mm, 0)) return true;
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
  // approach start, must be clear of the scene, and the pad's disc must meet the seen surface
  // (`seal`; a mandrel grasp's pad lies over a bore).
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
  const auto suctionBlocked = [&](const Pose& camera_T_grasp, bool seal) {
    const double z_far = -(o.tool_length_mm + o.approach_mm);
    for (double z = z_far; z <= -(o.seal_depth_mm + o.clearance_mm) + 1e-9; z += step) {
      const bool clear =
          padRing(pad_r, [&](double x, double y) { return !blocked(camera_T_grasp * Eigen::Vector3d(x, y, z)); });
      if (!clear) return true;
    }
    if (!seal) return false;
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
      const bool by_mandrel = g.gripper == GripperKind::kMandrel;
      if (g.gripper != o.kind && !(by_mandrel && o.mandrel && o.kind == GripperKind::kSuction)) continue;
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
        if (o.kind == GripperKind::kSuction ? suctionBlocked(camera_T_grasp, !by_mandrel) : collides(camera_T_grasp)) {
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
  disputedLast(r.grasps, objects, [](const GraspCandidate& g) { return g.object; });
  r.elapsed_ms = msSince(t0);
  return r;
}

std::vector<PushCandidate> planPushes(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                                      const Pose& base_T_camera, const PushOptions& o) {
  std::vector<PushCandidate> out;
  const Cloud::Ptr& samples = model.sparse && !model.sparse->empty() ? model.sparse : model.points;
  // Without the bin's walls a push has nothing to keep it, or the part, inside the bin.
  if (!samples || samples->empty() || scene.empty() || !o.camera_T_bin) return out;
  const Pose camera_T_base = base_T_camera.inverse();
  const Pose base_T_bin = base_T_camera * *o.camera_T_bin;
  const Pose bin_T_base = base_T_bin.inverse();
  // The tool is sampled `step` apart, each sample looking `reach` around it: together they cover
  // the tool and the clearance around it with no gap between samples.
  constexpr double step = 3.0;
  const double reach = step * 0.75 + o.clearance_mm;
  const SupportCells occupied(scene, reach);
  const auto inBin = [&](const Eigen::Vector3d& base_point, double margin) {
    return insideBin(bin_T_base * base_point, o.bin_inner_mm, margin);
  };
  // The tool's disc at `centre` outside the bin, or, with `scene`, near what the camera sees: on
  // rings `step` apart out to the tool's own radius.
  const double r_tool = o.tool_radius_mm;
  const auto discBlocked = [&](const Eigen::Vector3d& centre, bool scene) {
    if (!inBin(centre, r_tool)) return true;
    if (!scene) return false;
    const int rings = static_cast<int>(std::ceil(r_tool / step));
    for (int i = 0; i <= rings; ++i) {
      const double r = r_tool * i / std::max(rings, 1);
      const int n = i == 0 ? 1 : static_cast<int>(std::ceil(2 * M_PI * r / step));
      for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        if (occupied.anyWithin((camera_T_base * (centre + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0))).cast<float>()))
          return true;
      }
    }
    return false;
  };
  const Eigen::Vector2d bin_middle = base_T_bin.translation().head<2>();
  // An axis leaning less than this from upright gives no way to fall: such a part is pushed
  // towards the bin's middle, where it has room.
  const double upright = std::sin(10.0 * M_PI / 180.0);

  struct Planned {
    double top;
    PushCandidate push;
  };
  std::vector<Planned> planned;
  for (size_t i = 0; i < objects.size(); ++i) {
    const PerceivedPart& obj = objects[i];
    if (obj.covered > o.max_covered) continue;
    const Pose base_T_part = base_T_camera * obj.camera_T_part;
    std::vector<Eigen::Vector3d> pts;
    pts.reserve(samples->size());
    for (const auto& q : samples->points) pts.push_back(base_T_part * q.getVector3fMap().cast<double>());
    double top = -1e18, bottom = 1e18;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& p : pts) {
      top = std::max(top, p.z());
      bottom = std::min(bottom, p.z());
      centre += p.head<2>();
    }
    centre /= static_cast<double>(pts.size());
    const double tip_z = top - std::min(o.below_top_mm, (top - bottom) / 2);
    // A rotational part falls most easily the way its axis leans from upright.
    Eigen::Vector2d first = bin_middle - centre;
    if (model.symmetry == Symmetry::kRotationalZ) {
      Eigen::Vector3d axis = base_T_part.linear().col(2);
      if (axis.z() < 0) axis = -axis;
      if (axis.head<2>().norm() >= upright) first = axis.head<2>();
    }
    first = first.norm() > 1e-9 ? first.normalized() : Eigen::Vector2d::UnitX();
    for (int k = 0; k < o.directions; ++k) {
      // The likeliest way first, then alternately either side of it, further each time.
      const int turn = (k + 1) / 2 * (k % 2 ? 1 : -1);
      const double a = 2 * M_PI * turn / o.directions;
      const Eigen::Vector2d d = Eigen::Rotation2Dd(a) * first;
      // Where the tool meets the part: its hindmost point at or above the tip.
      double back = 1e18;
      for (const auto& p : pts)
        if (p.z() >= tip_z - o.clearance_mm) back = std::min(back, (p.head<2>() - centre).dot(d));
      // The tool's edge starts far enough from the part that its samples' reach stays clear of
      // it, with the clearance again for the pose's error.
      const Eigen::Vector2d start = centre + d * (back - r_tool - reach - o.clearance_mm);
      const Eigen::Vector2d end = centre + d * (back - r_tool + o.distance_mm);
      const Eigen::Vector3d start3(start.x(), start.y(), tip_z), end3(end.x(), end.y(), tip_z);
      // Room in the bin for the part to fall the way it is pushed: as far beyond its middle as it
      // is tall, or it is squeezed between the tool and a wall.
      const Eigen::Vector2d fallen = centre + d * (top - bottom);
      if (!inBin(Eigen::Vector3d(fallen.x(), fallen.y(), tip_z), 0)) continue;
      // Where the tool comes down, nothing; where it ends, inside the walls (it goes through the part).
      bool clear = !discBlocked(end3, false);
      for (double z = 0; clear && z <= o.tool_length_mm + o.approach_mm + 1e-9; z += step)
        clear = !discBlocked(start3 + Eigen::Vector3d(0, 0, z), true);
      if (!clear) continue;
      PushCandidate c;
      c.object = static_cast<int>(i);
      c.base_T_start.linear() = c.base_T_end.linear() = o.base_R_tool;
      c.base_T_start.translation() = start3;
      c.base_T_end.translation() = end3;
      planned.push_back({top, c});
      break;
    }
  }
  std::stable_sort(planned.begin(), planned.end(), [](const Planned& a, const Planned& b) { return a.top > b.top; });
  disputedLast(planned, objects, [](const Planned& p) { return p.push.object; });
  for (const auto& p : planned) out.push_back(p.push);
  return out;
}

}  // namespace picker::perception
