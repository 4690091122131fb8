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

// Whether the gripper at a grasp pose (camera frame) is free: sampled `step` apart, each sample
// looking for scene points its reach around it, and staying inside the bin.
class GraspChecks {
 public:
  GraspChecks(const Cloud& scene, const GraspOptions& o)
      : o_(o), step_(std::max(3.0, o.clearance_mm * 1.5)), occupied_(scene, step_ * 0.75 + o.clearance_mm) {
    if (o.kind == GripperKind::kSuction) surface_.emplace(scene, o.seal_depth_mm);
  }

  // The fingers, or the suction tool and, with `seal`, the pad's seal (a mandrel grasp's pad lies
  // over a bore).
  bool blocked(const Pose& camera_T_grasp, bool seal) const {
    return o_.kind == GripperKind::kSuction ? toolBlocked(camera_T_grasp, seal) : fingersCollide(camera_T_grasp);
  }

 private:
  // A sample of the gripper outside the bin's inner walls, below its floor, or on the scene.
  bool sampleBlocked(const Eigen::Vector3d& c) const {
    if (o_.camera_T_bin && !insideBin(o_.camera_T_bin->inverse() * c, o_.bin_inner_mm, 0)) return true;
    return occupied_.anyWithin(c.cast<float>());
  }

  // The finger boxes (open), swept from the approach pose to the grasp, in the grasp frame.
  bool fingersCollide(const Pose& camera_T_grasp) const {
    const double s2 = o_.stroke_mm / 2, th = o_.finger_thickness_mm, w2 = o_.finger_width_mm / 2;
    const double zmin = -(o_.finger_length_mm + o_.approach_mm);
    for (double side : {-1.0, 1.0})
      for (double z = zmin; z <= 0.0; z += step_)
        for (double y = -w2; y <= w2 + 1e-9; y += step_)
          for (double x = s2; x <= s2 + th + 1e-9; x += step_)
            if (sampleBlocked(camera_T_grasp * Eigen::Vector3d(side * x, y, z))) return true;
    return false;
  }

  // Points on rings `step` apart about the pad's axis out to r_max; stops when `each` says false.
  template <typename Each>
  bool padRing(double r_max, const Each& each) const {
    for (double r = 0; r <= r_max + 1e-9; r += step_) {
      const int n = r < 1e-9 ? 1 : static_cast<int>(std::ceil(2 * M_PI * r / step_));
      for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        if (!each(r * std::cos(a), r * std::sin(a))) return false;
      }
    }
    return true;
  }

  // The suction tool, a cylinder of the pad's width from seal_depth_mm behind the pad back to the
  // approach start, must be clear of the scene, and the pad's disc must meet the seen surface.
  bool toolBlocked(const Pose& camera_T_grasp, bool seal) const {
    const double pad_r = o_.pad_diameter_mm / 2;
    const double z_far = -(o_.tool_length_mm + o_.approach_mm);
    for (double z = z_far; z <= -(o_.seal_depth_mm + o_.clearance_mm) + 1e-9; z += step_) {
      const bool clear =
          padRing(pad_r, [&](double x, double y) { return !sampleBlocked(camera_T_grasp * Eigen::Vector3d(x, y, z)); });
      if (!clear) return true;
    }
    if (!seal) return false;
    size_t on = 0, all = 0;
    padRing(pad_r, [&](double x, double y) {
      ++all;
      on += surface_->anyWithin((camera_T_grasp * Eigen::Vector3d(x, y, 0)).cast<float>());
      return true;
    });
    return static_cast<double>(on) < o_.min_seal * static_cast<double>(all);
  }

  const GraspOptions& o_;
  double step_;
  SupportCells occupied_;               // around a sample: scene points
  std::optional<SupportCells> surface_;  // kind suction: under the pad's disc, the seen surface
};

// The poses a configured grasp may take on a part, the first to try first: spun about a symmetric
// part's axis, the most vertical approach first (to a thousandth of its cosine) and, of those, the
// least turn of the wrist from where the tool comes from.
std::vector<Pose> graspTrials(const PerceivedPart& obj, const GraspConfig& g, const PartModel& model,
                              const Eigen::Vector3d& down_in_camera, const GraspOptions& o) {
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
  const auto steepness = [&](const Pose& p) { return std::lround(1000.0 * p.linear().col(2).dot(down_in_camera)); };
  std::stable_sort(trials.begin(), trials.end(), [&](const Pose& a, const Pose& b) {
    const long sa = steepness(a), sb = steepness(b);
    if (sa != sb) return sa > sb;
    return o.camera_R_tool && wristTurn(a, *o.camera_R_tool) < wristTurn(b, *o.camera_R_tool);
  });
  return trials;
}

// One grasp per configured grasp the gripper makes on object i, the first trial that is inside
// the approach cone and free.
void graspsOn(size_t i, const PerceivedPart& obj, const PartModel& model, const GraspChecks& checks,
              const Pose& base_T_camera, const Eigen::Vector3d& down_in_camera, const GraspOptions& o, GraspResult& out) {
  if (obj.covered > o.max_covered) {
    ++out.rejected_covered;
    return;
  }
  for (const auto& g : model.grasps) {
    const bool by_mandrel = g.gripper == GripperKind::kMandrel;
    if (g.gripper != o.kind && !(by_mandrel && o.mandrel && o.kind == GripperKind::kSuction)) continue;
    for (const Pose& camera_T_grasp : graspTrials(obj, g, model, down_in_camera, o)) {
      if (angleBetweenDeg(camera_T_grasp.linear().col(2), down_in_camera) > o.approach_cone_deg) {
        ++out.rejected_cone;
        break;  // sorted: the rest tilt more
      }
      if (checks.blocked(camera_T_grasp, !by_mandrel)) {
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
      break;
    }
  }
}
}  // namespace

GraspResult selectGrasps(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                         const Pose& base_T_camera, const GraspOptions& o) {
  const auto t0 = Clock::now();
  GraspResult r;
  const Eigen::Vector3d down_in_camera = base_T_camera.linear().transpose() * Eigen::Vector3d(0, 0, -1);
  const GraspChecks checks(scene, o);
  // Objects are independent: half on each core, merged in object order.
  std::vector<GraspResult> per_object(objects.size());
  onTwoThreads(objects.size(), [&](size_t i) {
    graspsOn(i, objects[i], model, checks, base_T_camera, down_in_camera, o, per_object[i]);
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

namespace {
// Pushes in the base frame: the tool, a disc of its radius pointing down, sampled `step` apart, each
// sample looking `reach` around it: together they cover the tool and the clearance around it
// with no gap between samples.
class PushPlanner {
 public:
  PushPlanner(const Cloud& scene, const Pose& base_T_camera, const PushOptions& o)
      : o_(o),
        camera_T_base_(base_T_camera.inverse()),
        bin_T_base_((base_T_camera * *o.camera_T_bin).inverse()),
        bin_middle_((base_T_camera * *o.camera_T_bin).translation().head<2>()),
        reach_(kStep * 0.75 + o.clearance_mm),
        occupied_(scene, reach_) {}

  // The push on a part whose model samples, in the base frame, are `pts`: the first of o.directions
  // about it that has room for the part to fall and for the tool to come down.
  std::optional<PushCandidate> planFor(const std::vector<Eigen::Vector3d>& pts, const Pose& base_T_part,
                                       Symmetry symmetry) const {
    double top = -1e18, bottom = 1e18;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& p : pts) {
      top = std::max(top, p.z());
      bottom = std::min(bottom, p.z());
      centre += p.head<2>();
    }
    centre /= static_cast<double>(pts.size());
    const double tip_z = top - std::min(o_.below_top_mm, (top - bottom) / 2);
    const Eigen::Vector2d first = likeliestWay(centre, base_T_part, symmetry);
    for (int k = 0; k < o_.directions; ++k) {
      // The likeliest way first, then alternately either side of it, further each time.
      const int turn = (k + 1) / 2 * (k % 2 ? 1 : -1);
      const Eigen::Vector2d d = Eigen::Rotation2Dd(2 * M_PI * turn / o_.directions) * first;
      // Where the tool meets the part: its hindmost point at or above the tip.
      double back = 1e18;
      for (const auto& p : pts)
        if (p.z() >= tip_z - o_.clearance_mm) back = std::min(back, (p.head<2>() - centre).dot(d));
      // The tool's edge starts far enough from the part that its samples' reach stays clear of
      // it, with the clearance again for the pose's error.
      const double r_tool = o_.tool_radius_mm;
      const Eigen::Vector2d start = centre + d * (back - r_tool - reach_ - o_.clearance_mm);
      const Eigen::Vector2d end = centre + d * (back - r_tool + o_.distance_mm);
      const Eigen::Vector3d start3(start.x(), start.y(), tip_z), end3(end.x(), end.y(), tip_z);
      // Room in the bin for the part to fall the way it is pushed: as far beyond its middle as it
      // is tall, or it is squeezed between the tool and a wall.
      const Eigen::Vector2d fallen = centre + d * (top - bottom);
      if (!inBin(Eigen::Vector3d(fallen.x(), fallen.y(), tip_z), 0)) continue;
      // Where the tool comes down, nothing; where it ends, inside the walls (it goes through the part).
      bool clear = !discBlocked(end3, false);
      for (double z = 0; clear && z <= o_.tool_length_mm + o_.approach_mm + 1e-9; z += kStep)
        clear = !discBlocked(start3 + Eigen::Vector3d(0, 0, z), true);
      if (!clear) continue;
      PushCandidate c;
      c.base_T_start.linear() = c.base_T_end.linear() = o_.base_R_tool;
      c.base_T_start.translation() = start3;
      c.base_T_end.translation() = end3;
      return c;
    }
    return std::nullopt;
  }

 private:
  static constexpr double kStep = 3.0;

  bool inBin(const Eigen::Vector3d& base_point, double margin) const {
    return insideBin(bin_T_base_ * base_point, o_.bin_inner_mm, margin);
  }

  // A rotational part falls most easily the way its axis leans from upright; an axis leaning less
  // than 10 deg gives no way to fall, and such a part, or one of no symmetry, is pushed towards the
  // bin's middle, where it has room.
  Eigen::Vector2d likeliestWay(const Eigen::Vector2d& centre, const Pose& base_T_part, Symmetry symmetry) const {
    const double upright = std::sin(10.0 * M_PI / 180.0);
    Eigen::Vector2d first = bin_middle_ - centre;
    if (symmetry == Symmetry::kRotationalZ) {
      Eigen::Vector3d axis = base_T_part.linear().col(2);
      if (axis.z() < 0) axis = -axis;
      if (axis.head<2>().norm() >= upright) first = axis.head<2>();
    }
    return first.norm() > 1e-9 ? first.normalized() : Eigen::Vector2d::UnitX();
  }

  // The tool's disc at `centre` outside the bin, or, with `scene`, near what the camera sees: on
  // rings `step` apart out to the tool's own radius.
  bool discBlocked(const Eigen::Vector3d& centre, bool scene) const {
    const double r_tool = o_.tool_radius_mm;
    if (!inBin(centre, r_tool)) return true;
    if (!scene) return false;
    const int rings = static_cast<int>(std::ceil(r_tool / kStep));
    for (int i = 0; i <= rings; ++i) {
      const double r = r_tool * i / std::max(rings, 1);
      const int n = i == 0 ? 1 : static_cast<int>(std::ceil(2 * M_PI * r / kStep));
      for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        if (occupied_.anyWithin((camera_T_base_ * (centre + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0))).cast<float>()))
          return true;
      }
    }
    return false;
  }

  const PushOptions& o_;
  Pose camera_T_base_, bin_T_base_;
  Eigen::Vector2d bin_middle_;
  double reach_;
  SupportCells occupied_;
};
}  // namespace

std::vector<PushCandidate> planPushes(const std::vector<PerceivedPart>& objects, const PartModel& model, const Cloud& scene,
                                      const Pose& base_T_camera, const PushOptions& o) {
  std::vector<PushCandidate> out;
  const Cloud::Ptr& samples = model.sparse && !model.sparse->empty() ? model.sparse : model.points;
  // Without the bin's walls a push has nothing to keep it, or the part, inside the bin.
  if (!samples || samples->empty() || scene.empty() || !o.camera_T_bin) return out;
  const PushPlanner planner(scene, base_T_camera, o);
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
    double top = -1e18;
    for (const auto& q : samples->points) {
      pts.push_back(base_T_part * q.getVector3fMap().cast<double>());
      top = std::max(top, pts.back().z());
    }
    auto push = planner.planFor(pts, base_T_part, model.symmetry);
    if (!push) continue;
    push->object = static_cast<int>(i);
    planned.push_back({top, *push});
  }
  std::stable_sort(planned.begin(), planned.end(), [](const Planned& a, const Planned& b) { return a.top > b.top; });
  disputedLast(planned, objects, [](const Planned& p) { return p.push.object; });
  for (const auto& p : planned) out.push_back(p.push);
  return out;
}

}  // namespace picker::perception
