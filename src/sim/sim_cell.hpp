#pragma once
// The simulated cell: parts from meshes in a bin on a table, settled by Bullet, seen by an
// Embree depth camera, picked by a parallel gripper whose grasps succeed or fail for physical
// reasons. Shared by the sim camera, robot and gripper; thread-safe.
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/config.hpp"
#include "core/mesh.hpp"
#include "sim/depth_renderer.hpp"
#include "sim/grasp_world.hpp"
#include "sim/physics.hpp"

namespace picker::sim {

struct SimPart {
  int type = 0;       // index into config parts
  Pose base_T_part = Pose::Identity();
  bool in_bin = true;
  bool held = false;
  double visible_fraction = 0;  // filled by computeVisibility()
};

struct BoardSpec {
  int inner_cols = 9, inner_rows = 6;
  double square_mm = 25;
};

struct SceneReport {
  int placed = 0;
  SettleReport settle;
  double settle_wall_ms = 0;
  int layers = 0;  // the heap's depth in parts: 1 when every part lies on the floor
};

class SimCell final : public GraspWorld, public ContactWorld {
 public:
  // Loads every configured part mesh. Throws std::runtime_error on an unreadable mesh (the config
  // loader has already checked readability, so this is a broken file).
  explicit SimCell(const StationConfig& config);

  // New scene: `count` parts of `type`. Scenario "separated": apart on the floor, room for the
  // fingers between them; "stacked": dropped onto the middle of the floor, a few on others;
  // "pile": a heap over the whole bin, touching each other and the walls, several layers deep.
  SceneReport generate(Scenario scenario, int count, int type, uint64_t seed);
  // Settles the remaining parts if a pick disturbed them.
  SettleReport settleIfNeeded();

  RenderOutput render(bool noisy, uint64_t frame_seed);
  void computeVisibility();  // per part: visible pixels / pixels when alone (for truth files)

  // Gripper physics: the fingers close at base_T_tcp (z: approach, x: closing axis), having
  // descended along z from approach_mm back; a suction gripper's pad seals there instead.
  GraspReport close(const Pose& base_T_tcp, double approach_mm);
  void release();  // the held part is placed (leaves the cell)
  bool holding() const override;
  // The gripper's view: the parts lie still, so when the fingers meet does not matter.
  GraspReport close(const Pose& base_T_tcp, double approach_mm, TimePoint) override { return close(base_T_tcp, approach_mm); }
  void release(const Pose&) override { release(); }
  // The robot's tool (GripperConfig::toolRadiusMm, toolLengthMm) pushed the parts on its way: done
  // in the physics with the next settle, before the next render or grasp.
  void pushed(const std::vector<Pose>& base_T_tcp, double speed_mm_s) override;

  // A chessboard target in the scene (for calibration): inner corners cols x rows, square size,
  // at base_T_board (board frame: origin at the pattern centre, z towards the viewer). Seen in
  // the intensity image; absent when base_T_board is empty.
  void setBoard(const std::optional<Pose>& base_T_board, const BoardSpec& board = BoardSpec{});

  std::vector<SimPart> parts() const;  // ground truth: tests, truth files, benchmarks only
  void setParts(const std::vector<SimPart>& parts);  // a loaded scene (no settling)
  int partsInBin() const;
  int layers() const;  // the heap's depth in parts now (SceneReport::layers)
  const StationConfig& config() const { return config_; }
  const TriangleMesh& mesh(int type) const { return meshes_.at(static_cast<size_t>(type)); }
  // Where a grasp is judged from and the part's body turns about (part frame): the centroid of the
  // solid a closed mesh bounds (a bobbin's mass is its yarn), of the surface where the mesh is open.
  Eigen::Vector3f centreOfMass(int type) const { return part_com_.at(static_cast<size_t>(type)); }
  double maxPenetrationMm() const;

 private:
  void rebuildPhysics();
  // The part's body in the physics, turning about its centre of mass; returns its id.
  int addBody(int type, const Pose& base_T_part);
  // With mutex_ held: the suction pad's close, the mandrel's where the pad finds no surface, and
  // the last step of each (the part held, or pinned).
  GraspReport closeSuction(const Pose& base_T_tcp, double approach_mm);
  GraspReport closeMandrel(const Pose& tcp_T_base);
  GraspReport takeOnAxis(const Pose& tcp_T_base, int best, GraspReport r, const char* tool);
  GraspReport take(int best, GraspReport r);
  // What a scenario places: the bin, its inner length and width, and the part's mesh.
  struct DropInputs {
    const BinConfig& bin;
    double lx, ly;
    const TriangleMesh& mesh;
  };
  DropInputs dropInputs(int type) const;
  // The scenarios: parts apart on the floor; dropped a few at a time onto each other; a heap.
  SettleReport placeSeparated(int count, int type, std::mt19937_64& rng);
  SettleReport dropStacked(int count, int type, std::mt19937_64& rng);
  SettleReport dropPile(int count, int type, std::mt19937_64& rng);
  int layersLocked() const;
  void buildBin();
  std::vector<RenderInstance> instances(int only = -1) const;

  StationConfig config_;
  std::vector<TriangleMesh> meshes_;
  std::vector<SurfaceSample> samples_;
  std::vector<Eigen::Vector3f> part_com_;  // in the part frame
  TriangleMesh bin_mesh_;                  // base frame
  std::vector<Eigen::Vector3f> bin_points_;
  std::vector<BoxShape> bin_boxes_;
  TriangleMesh board_mesh_;
  std::optional<Pose> base_T_board_;
  BoardSpec board_;

  mutable std::mutex mutex_;
  std::vector<SimPart> parts_;
  std::vector<int> body_;  // physics id per part, -1 when not in the bin
  std::unique_ptr<Physics> physics_;
  bool dirty_ = false;
  struct Push {
    std::vector<Pose> base_T_tcp;
    double speed_mm_s;
  };
  std::vector<Push> pushes_;  // not yet done in the physics
  uint64_t version_ = 1, rendered_version_ = 0;  // the renderer's geometry is rebuilt on change
  int held_ = -1;
  DepthRenderer renderer_;
};

}  // namespace picker::sim
