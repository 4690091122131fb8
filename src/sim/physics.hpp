#pragma once
// Rigid-body settling with Bullet: parts are dropped into the bin and simulated until at rest.
// Bullet runs in metres and seconds; this interface speaks millimetres.
#include <memory>
#include <vector>

#include "core/mesh.hpp"
#include "core/pose.hpp"

namespace picker::sim {

struct BoxShape {
  Pose base_T_box;
  Eigen::Vector3d half_extents_mm;
};

struct SettleReport {
  double simulated_s = 0;
  bool at_rest = false;
  double max_penetration_mm = 0;  // deepest contact after settling (positive = overlap)
};

class Physics {
 public:
  Physics();
  ~Physics();
  Physics(const Physics&) = delete;
  Physics& operator=(const Physics&) = delete;

  void addStaticBox(const BoxShape& box);
  // Returns a body id. The convex hull of the mesh collides (a hollow core counts as filled); the
  // body turns about centre_of_mass_mm (part frame), where its weight acts. pose() is the mesh's.
  int addPart(const TriangleMesh& mesh, const Pose& base_T_part, double mass_kg,
              const Eigen::Vector3d& centre_of_mass_mm = Eigen::Vector3d::Zero());
  void removePart(int id);
  Pose pose(int id) const;
  bool exists(int id) const;
  SettleReport settle(double max_s = 5.0);
  // A tool, a cylinder of radius_mm reaching length_mm back along -z from the TCP, moved without
  // regard to what it meets (a robot) through base_T_tcp in order at speed_mm_s, pushing the parts
  // on its way; the parts are left moving (settle() next).
  void sweepTool(double radius_mm, double length_mm, const std::vector<Pose>& base_T_tcp, double speed_mm_s);
  // Parts touching part `id` whose centres of mass lie higher: the heap's layers.
  std::vector<int> partsOnTopOf(int id) const { return touchingAbove(id, false); }
  // Parts resting on part `id` (touching it, with a contact within 45 deg of vertical, the other
  // body on the upper side and its centre of mass higher): `id` is pinned under them. A neighbour
  // against its flank is not, nor one a fraction of a millimetre away or level with it.
  std::vector<int> partsPinning(int id) const { return touchingAbove(id, true); }
  double maxPenetrationMm() const;

 private:
  std::vector<int> touchingAbove(int id, bool resting_only) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker::sim
