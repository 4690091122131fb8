#include "sim/sim_cell.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace picker::sim {

const char* name(GraspOutcome o) {
  switch (o) {
    case GraspOutcome::kHolding: return "holding";
    case GraspOutcome::kNoPart: return "no part between the fingers";
    case GraspOutcome::kCollision: return "finger collision on approach";
    case GraspOutcome::kPinned: return "part pinned under another";
    case GraspOutcome::kOffCentre: return "part off centre";
    case GraspOutcome::kTwoParts: return "two parts between the fingers";
  }
  return "?";
}

namespace {

void addBox(TriangleMesh& m, const Pose& base_T_box, const Eigen::Vector3d& h) {
  const auto base = static_cast<uint32_t>(m.vertices.size());
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
    m.vertices.push_back((base_T_box * c).cast<float>());
  }
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.triangles.push_back({base + f[0], base + f[1], base + f[2]});
    m.triangles.push_back({base + f[0], base + f[2], base + f[3]});
  }
}

struct Rect2 {  // oriented rectangle in the bin's xy plane
  Eigen::Vector2d c, ax, ay;
  double hx, hy;
};

bool overlaps(const Rect2& a, const Rect2& b, double gap) {
  const Eigen::Vector2d d = b.c - a.c;
  const Eigen::Vector2d axes[4] = {a.ax, a.ay, b.ax, b.ay};
  for (const auto& n : axes) {
    const double ra = (a.hx + gap / 2) * std::abs(a.ax.dot(n)) + (a.hy + gap / 2) * std::abs(a.ay.dot(n));
    const double rb = (b.hx + gap / 2) * std::abs(b.ax.dot(n)) + (b.hy + gap / 2) * std::abs(b.ay.dot(n));
    if (std::abs(d.dot(n)) > ra + rb) return false;
  }
  return true;
}

// The centroid of the solid a closed, consistently wound mesh bounds (the tetrahedra from the
// origin to each triangle, signed); where the mesh bounds no volume (open, or flat), the surface's.
Eigen::Vector3f solidOrSurfaceCentroid(const TriangleMesh& mesh, const SurfaceSample& surface) {
  double volume = 0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>(), b = mesh.vertices[t[1]].cast<double>(),
                          c = mesh.vertices[t[2]].cast<double>();
    const double v = a.dot(b.cross(c)) / 6;
    volume += v;
    moment += v * (a + b + c) / 4;
  }
  const Eigen::Vector3d extent = (mesh.maxCorner() - mesh.minCorner()).cast<double>();
  if (std::abs(volume) > 1e-3 * extent.prod()) return (moment / volume).cast<float>();
  Eigen::Vector3f com = Eigen::Vector3f::Zero();
  for (const auto& s : surface.points) com += s;
  return surface.points.empty() ? com : Eigen::Vector3f(com / static_cast<float>(surface.points.size()));
}

Eigen::Matrix3d randomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

}  // namespace

SimCell::SimCell(const StationConfig& config) : config_(config) {
  for (const auto& p : config_.parts) {
    auto mesh = loadMesh(p.mesh_path);
    if (!mesh) throw std::runtime_error(mesh.error().message);
    samples_.push_back(sampleSurface(mesh.value(), 4.0));
    part_com_.push_back(solidOrSurfaceCentroid(mesh.value(), samples_.back()));
    meshes_.push_back(std::move(mesh.value()));
  }
  buildBin();
  physics_ = std::make_unique<Physics>();
  for (const auto& b : bin_boxes_) physics_->addStaticBox(b);
}

void SimCell::buildBin() {
  const auto& b = config_.bin;
  const double lx = b.inner_size_mm[0], ly = b.inner_size_mm[1], h = b.wall_height_mm, t = b.wall_thickness_mm;
  const auto box = [&](const Eigen::Vector3d& centre_in_bin, const Eigen::Vector3d& half) {
    Pose p = b.base_T_bin;
    p.translation() = b.base_T_bin * centre_in_bin;
    bin_boxes_.push_back({p, half});
    addBox(bin_mesh_, p, half);
  };
  box({0, 0, -t / 2}, {lx / 2 + t, ly / 2 + t, t / 2});                 // floor
  box({lx / 2 + t / 2, 0, h / 2}, {t / 2, ly / 2 + t, h / 2});         // +x wall
  box({-lx / 2 - t / 2, 0, h / 2}, {t / 2, ly / 2 + t, h / 2});        // -x wall
  box({0, ly / 2 + t / 2, h / 2}, {lx / 2, t / 2, h / 2});             // +y wall
  box({0, -ly / 2 - t / 2, h / 2}, {lx / 2, t / 2, h / 2});            // -y wall
  // The table under the bin (render only; the bin floor carries the parts).
  Pose table = b.base_T_bin;
  table.translation() = b.base_T_bin * Eigen::Vector3d(0, 0, -t - 10);
  addBox(bin_mesh_, table, {1500, 1500, 10});
  for (const auto& p : sampleSurface(bin_mesh_, 5.0).points) bin_points_.push_back(p);
}

void SimCell::setBoard(const std::optional<Pose>& base_T_board, const BoardSpec& board) {
  std::lock_guard<std::mutex> lock(mutex_);
  base_T_board_ = base_T_board;
  board_ = board;
  board_mesh_ = TriangleMesh{};
  // A 4 mm plate one square larger than the pattern on every side; its top face is z = 0.
  const double hx = (board.inner_cols + 3) * board.square_mm / 2, hy = (board.inner_rows + 3) * board.square_mm / 2;
  addBox(board_mesh_, poseFromXyzRpyDeg({0, 0, -2}, {0, 0, 0}), {hx, hy, 2});
  ++version_;
}

std::vector<RenderInstance> SimCell::instances(int only) const {
  std::vector<RenderInstance> out;
  out.push_back({&bin_mesh_, Pose::Identity(), -1, 0.5f});
  if (base_T_board_ && only < 0) {
    RenderInstance b{&board_mesh_, *base_T_board_, -1, 0.95f};
    b.checker_mm = board_.square_mm;
    b.checker_cols = board_.inner_cols + 1;
    b.checker_rows = board_.inner_rows + 1;
    out.push_back(b);
  }
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) continue;
    if (only >= 0 && static_cast<int>(i) != only) continue;
    out.push_back({&meshes_[static_cast<size_t>(parts_[i].type)], parts_[i].base_T_part, static_cast<int>(i), 0.9f});
  }
  return out;
}

void SimCell::rebuildPhysics() {
  pushes_.clear();
  physics_ = std::make_unique<Physics>();
  for (const auto& b : bin_boxes_) physics_->addStaticBox(b);
  body_.assign(parts_.size(), -1);
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) continue;
    body_[i] = addBody(parts_[i].type, parts_[i].base_T_part);
  }
}

SceneReport SimCell::generate(Scenario scenario, int count, int type, uint64_t seed) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (type < 0 || static_cast<size_t>(type) >= meshes_.size())  // before the scene is touched
    throw std::out_of_range("sim: part type " + std::to_string(type) + " of " + std::to_string(meshes_.size()));
  std::mt19937_64 rng(seed * 2654435761ULL + 12345);
  const auto& bin = config_.bin;
  const double lx = bin.inner_size_mm[0], ly = bin.inner_size_mm[1];
  parts_.clear();
  pushes_.clear();
  held_ = -1;
  SceneReport report;
  const auto t0 = std::chrono::steady_clock::now();
  physics_ = std::make_unique<Physics>();
  for (const auto& b : bin_boxes_) physics_->addStaticBox(b);
  body_.clear();
  switch (scenario) {
    case Scenario::kSeparated: report.settle = placeSeparated(count, type, rng); break;
    case Scenario::kStacked: report.settle = dropStacked(count, type, rng); break;
    case Scenario::kPile: report.settle = dropPile(count, type, rng); break;
  }
  for (size_t i = 0; i < parts_.size(); ++i) parts_[i].base_T_part = physics_->pose(body_[i]);
  // Parts that bounced out of the bin are not in it.
  for (auto& p : parts_) {
    const Eigen::Vector3d in_bin = bin.base_T_bin.inverse() * p.base_T_part.translation();
    if (std::abs(in_bin.x()) > lx / 2 || std::abs(in_bin.y()) > ly / 2 || in_bin.z() < -5) p.in_bin = false;
  }
  report.placed = static_cast<int>(parts_.size());
  report.layers = layersLocked();
  ++version_;
  report.settle_wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  dirty_ = false;
  return report;
}

int SimCell::addBody(int type, const Pose& base_T_part) {
  const auto t = static_cast<size_t>(type);
  return physics_->addPart(meshes_.at(t), base_T_part, config_.parts.at(t).mass_kg, part_com_.at(t).cast<double>());
}

SimCell::DropInputs SimCell::dropInputs(int type) const {
  const auto& bin = config_.bin;
  return {bin, bin.inner_size_mm[0], bin.inner_size_mm[1], meshes_.at(static_cast<size_t>(type))};
}

SettleReport SimCell::placeSeparated(int count, int type, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const auto [bin, lx, ly, mesh] = dropInputs(type);
  // Lying or standing, no contact, room for the fingers between parts.
  constexpr double kGap = 45.0, kWallGap = 30.0;
  std::vector<Rect2> rects;
  for (int i = 0; i < count; ++i) {
    for (int attempt = 0; attempt < 20000; ++attempt) {
      Eigen::Matrix3d R;
      const double yaw = uni(rng) * 2 * M_PI;
      if (uni(rng) < 0.7)  // lying: part z horizontal
        R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX());
      else
        R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
            Eigen::AngleAxisd(uni(rng) < 0.5 ? 0.0 : M_PI, Eigen::Vector3d::UnitX());
      double lowest = 1e9;  // rests on the floor: lift by the lowest vertex
      for (const auto& v : mesh.vertices) lowest = std::min(lowest, (R * v.cast<double>()).z());
      // Footprint in the bin frame, axes from the part's horizontal extent.
      Rect2 r;
      Eigen::Vector3d axis_x = R.col(2);
      axis_x.z() = 0;
      if (axis_x.norm() < 0.5) {  // standing: any horizontal axis
        axis_x = R.col(0);
        axis_x.z() = 0;
      }
      axis_x.normalize();
      r.ax = axis_x.head<2>();
      r.ay = Eigen::Vector2d(-r.ax.y(), r.ax.x());
      r.hx = r.hy = 0;
      for (const auto& v : mesh.vertices) {
        const Eigen::Vector3d p = R * v.cast<double>();
        r.hx = std::max(r.hx, std::abs(p.head<2>().dot(r.ax)));
        r.hy = std::max(r.hy, std::abs(p.head<2>().dot(r.ay)));
      }
      const double ex = std::abs(r.ax.x()) * r.hx + std::abs(r.ay.x()) * r.hy;
      const double ey = std::abs(r.ax.y()) * r.hx + std::abs(r.ay.y()) * r.hy;
      const double free_x = lx / 2 - ex - kWallGap, free_y = ly / 2 - ey - kWallGap;
      if (free_x <= 0 || free_y <= 0) continue;
      r.c = Eigen::Vector2d((uni(rng) * 2 - 1) * free_x, (uni(rng) * 2 - 1) * free_y);
      bool clash = false;
      for (const auto& o : rects) clash = clash || overlaps(r, o, kGap);
      if (clash) continue;
      rects.push_back(r);
      SimPart p;
      p.type = type;
      Pose bin_T_part = Pose::Identity();
      bin_T_part.linear() = R;
      bin_T_part.translation() = Eigen::Vector3d(r.c.x(), r.c.y(), -lowest + 0.6);
      p.base_T_part = bin.base_T_bin * bin_T_part;
      parts_.push_back(p);
      body_.push_back(addBody(type, p.base_T_part));
      break;
    }
  }
  return physics_->settle(2.0);
}

SettleReport SimCell::dropStacked(int count, int type, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const auto [bin, lx, ly, mesh] = dropInputs(type);
  // A disordered pile: dropped one by one from above the pile, random orientations.
  const double radius = mesh.maxCorner().cast<double>().norm();
  double top = 0;
  for (int i = 0; i < count; ++i) {
    SimPart p;
    p.type = type;
    Pose bin_T_part = Pose::Identity();
    bin_T_part.linear() = randomRotation(rng);
    const double mx = std::max(0.0, lx / 2 - radius - 10), my = std::max(0.0, ly / 2 - radius - 10);
    bin_T_part.translation() = Eigen::Vector3d((uni(rng) * 2 - 1) * mx * 0.6, (uni(rng) * 2 - 1) * my * 0.6,
                                               top + radius + 20);
    p.base_T_part = bin.base_T_bin * bin_T_part;
    parts_.push_back(p);
    body_.push_back(addBody(type, p.base_T_part));
    if (i % 3 == 2 || i == count - 1) {
      physics_->settle(3.0);
      top = 0;
      for (size_t k = 0; k < parts_.size(); ++k)
        top = std::max(top, (bin.base_T_bin.inverse() * physics_->pose(body_[k])).translation().z());
    }
  }
  return physics_->settle(5.0);
}

SettleReport SimCell::dropPile(int count, int type, std::mt19937_64& rng) {
  // A heap as a hopper leaves it: parts fall from random poses over the whole bin, most of them
  // near its middle, a few at a time so that each batch lands on the heap already there. Those
  // that bounce over a wall are dropped again over the middle.
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> spread(0.0, 0.35);
  const auto& bin = config_.bin;
  const TriangleMesh& mesh = meshes_.at(static_cast<size_t>(type));
  const double radius = mesh.maxCorner().cast<double>().norm();
  const double free_x = std::max(0.0, bin.inner_size_mm[0] / 2 - radius - 5);
  const double free_y = std::max(0.0, bin.inner_size_mm[1] / 2 - radius - 5);
  constexpr int kBatch = 3;
  constexpr double kDropClearanceMm = 30.0;
  const auto heapTop = [&] {
    double top = 0;
    for (size_t k = 0; k < parts_.size(); ++k)
      top = std::max(top, (bin.base_T_bin.inverse() * physics_->pose(body_[k])).translation().z() + radius);
    return top;
  };
  const auto dropAt = [&](double top, bool middle) {
    Pose bin_T_part = Pose::Identity();
    bin_T_part.linear() = randomRotation(rng);
    const double fx = middle ? 0.2 * (uni(rng) * 2 - 1) : std::clamp(spread(rng), -1.0, 1.0);
    const double fy = middle ? 0.2 * (uni(rng) * 2 - 1) : std::clamp(spread(rng), -1.0, 1.0);
    bin_T_part.translation() = Eigen::Vector3d(fx * free_x, fy * free_y, top + radius + kDropClearanceMm);
    return bin.base_T_bin * bin_T_part;
  };
  SettleReport settle;
  double top = 0;
  for (int i = 0; i < count; ++i) {
    SimPart p;
    p.type = type;
    p.base_T_part = dropAt(top + 2 * radius * (i % kBatch), false);
    parts_.push_back(p);
    body_.push_back(addBody(type, p.base_T_part));
    if (i % kBatch == kBatch - 1 || i == count - 1) {
      physics_->settle(3.0);
      top = heapTop();
    }
  }
  settle = physics_->settle(5.0);
  for (int round = 0; round < 3; ++round) {
    bool redropped = false;
    for (size_t k = 0; k < parts_.size(); ++k) {
      const Eigen::Vector3d in_bin = bin.base_T_bin.inverse() * physics_->pose(body_[k]).translation();
      if (std::abs(in_bin.x()) <= bin.inner_size_mm[0] / 2 && std::abs(in_bin.y()) <= bin.inner_size_mm[1] / 2 &&
          in_bin.z() >= -5)
        continue;
      const Pose again = dropAt(heapTop(), true);  // while every body is still there
      physics_->removePart(body_[k]);
      body_[k] = addBody(type, again);
      redropped = true;
    }
    if (!redropped) break;
    settle = physics_->settle(5.0);
  }
  return settle;
}

int SimCell::layersLocked() const {
  // A part on the floor is layer 1; one resting on others is one above the highest of them.
  std::vector<size_t> order;
  for (size_t i = 0; i < parts_.size(); ++i)
    if (parts_[i].in_bin && body_.size() > i && body_[i] >= 0) order.push_back(i);
  // Lowest first by the centre of mass, the point the physics calls a part's centre when it says
  // which parts lie higher.
  const auto comHeight = [&](size_t i) {
    return (parts_[i].base_T_part * centreOfMass(parts_[i].type).cast<double>()).z();
  };
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return comHeight(a) < comHeight(b); });
  std::vector<int> layer(parts_.size(), 1);
  int deepest = 0;
  for (const size_t i : order) {
    for (const int above : physics_->partsOnTopOf(body_[i])) {
      const auto j = static_cast<size_t>(std::find(body_.begin(), body_.end(), above) - body_.begin());
      if (j < layer.size()) layer[j] = std::max(layer[j], layer[i] + 1);
    }
    deepest = std::max(deepest, layer[i]);
  }
  return deepest;
}

int SimCell::layers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return layersLocked();
}

void SimCell::pushed(const std::vector<Pose>& base_T_tcp, double speed_mm_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  pushes_.push_back({base_T_tcp, speed_mm_s});
  dirty_ = true;
}

SettleReport SimCell::settleIfNeeded() {
  std::lock_guard<std::mutex> lock(mutex_);
  SettleReport r;
  if (!dirty_) return r;
  for (const Push& p : pushes_)
    physics_->sweepTool(config_.gripper.toolRadiusMm(), config_.gripper.toolLengthMm(), p.base_T_tcp, p.speed_mm_s);
  pushes_.clear();
  r = physics_->settle(3.0);
  for (size_t i = 0; i < parts_.size(); ++i)
    if (body_[i] >= 0) parts_[i].base_T_part = physics_->pose(body_[i]);
  dirty_ = false;
  ++version_;
  return r;
}

RenderOutput SimCell::render(bool noisy, uint64_t frame_seed) {
  settleIfNeeded();
  std::lock_guard<std::mutex> lock(mutex_);
  if (rendered_version_ != version_) {
    renderer_.setScene(instances(), config_.camera.mount_base_T_camera);
    rendered_version_ = version_;
  }
  return renderer_.render(config_.camera.intrinsics, config_.camera.min_range_mm, config_.camera.max_range_mm,
                          config_.camera.noise, noisy, frame_seed);
}

void SimCell::computeVisibility() {
  std::lock_guard<std::mutex> lock(mutex_);
  DepthNoiseConfig none;
  renderer_.setScene(instances(), config_.camera.mount_base_T_camera);
  const auto& k = config_.camera.intrinsics;
  const RenderOutput all = renderer_.render(k, config_.camera.min_range_mm, config_.camera.max_range_mm, none, false, 0);
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) {
      parts_[i].visible_fraction = 0;
      continue;
    }
    renderer_.setScene(instances(static_cast<int>(i)), config_.camera.mount_base_T_camera);
    const RenderOutput alone = renderer_.render(k, config_.camera.min_range_mm, config_.camera.max_range_mm, none, false, 0);
    size_t seen = 0, total = 0;
    for (size_t p = 0; p < all.label.size(); ++p) {
      seen += all.label[p] == static_cast<int>(i);
      total += alone.label[p] == static_cast<int>(i);
    }
    parts_[i].visible_fraction = total ? static_cast<double>(seen) / static_cast<double>(total) : 0.0;
  }
  rendered_version_ = 0;  // the renderer holds a single-part scene now
}

GraspReport SimCell::close(const Pose& base_T_tcp, double approach_mm) {
  settleIfNeeded();
  std::lock_guard<std::mutex> lock(mutex_);
  const auto& g = config_.gripper;
  if (g.kind == GripperKind::kSuction) return closeSuction(base_T_tcp, approach_mm);
  const Pose tcp_T_base = base_T_tcp.inverse();
  const double s2 = g.stroke_mm / 2, th = g.finger_thickness_mm, w2 = g.finger_width_mm / 2;
  const double zmin = -(g.finger_length_mm + approach_mm);
  const auto inFinger = [&](const Eigen::Vector3d& p) {
    const double ax = std::abs(p.x());
    return ax >= s2 && ax <= s2 + th && std::abs(p.y()) <= w2 && p.z() >= zmin && p.z() <= 0.0;
  };
  GraspReport r;
  for (const auto& bp : bin_points_) {
    if (inFinger(tcp_T_base * bp.cast<double>())) {
      r.outcome = GraspOutcome::kCollision;
      r.detail = "finger hits the bin or the floor";
      return r;
    }
  }
  std::vector<int> between(parts_.size(), 0);
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) continue;
    const Pose tcp_T_part = tcp_T_base * parts_[i].base_T_part;
    for (const auto& sp : samples_[static_cast<size_t>(parts_[i].type)].points) {
      const Eigen::Vector3d p = tcp_T_part * sp.cast<double>();
      if (inFinger(p)) {
        r.outcome = GraspOutcome::kCollision;
        r.part = static_cast<int>(i);
        r.detail = "finger hits part " + std::to_string(i);
        return r;
      }
      if (std::abs(p.x()) < s2 && std::abs(p.y()) <= w2 && p.z() >= -g.finger_length_mm && p.z() <= 0) ++between[i];
    }
  }
  int best = -1, second = -1;
  for (size_t i = 0; i < between.size(); ++i) {
    if (between[i] == 0) continue;
    if (best < 0 || between[i] > between[static_cast<size_t>(best)]) {
      second = best;
      best = static_cast<int>(i);
    } else if (second < 0 || between[i] > between[static_cast<size_t>(second)]) {
      second = static_cast<int>(i);
    }
  }
  if (best < 0 || between[static_cast<size_t>(best)] < 5) {
    r.outcome = GraspOutcome::kNoPart;
    return r;
  }
  r.part = best;
  if (second >= 0 && between[static_cast<size_t>(second)] >= 5) {
    r.outcome = GraspOutcome::kTwoParts;
    r.detail = "parts " + std::to_string(best) + " and " + std::to_string(second);
    return r;
  }
  const SimPart& part = parts_[static_cast<size_t>(best)];
  const Eigen::Vector3d com = tcp_T_base * (part.base_T_part * part_com_[static_cast<size_t>(part.type)].cast<double>());
  if (std::abs(com.y()) > g.tolerance_mm || com.z() > g.tolerance_mm || com.z() < -g.finger_length_mm) {
    r.outcome = GraspOutcome::kOffCentre;
    r.detail = "centre of mass at (" + std::to_string(com.x()) + ", " + std::to_string(com.y()) + ", " +
               std::to_string(com.z()) + ") mm from the grasp point";
    return r;
  }
  return take(best, r);
}

// The gripper holds part `best` unless another rests on it: it leaves the bin and the physics.
GraspReport SimCell::take(int best, GraspReport r) {
  const auto k = static_cast<size_t>(best);
  if (!physics_->partsPinning(body_[k]).empty()) {
    r.outcome = GraspOutcome::kPinned;
    return r;
  }
  r.outcome = GraspOutcome::kHolding;
  parts_[k].in_bin = false;
  parts_[k].held = true;
  physics_->removePart(body_[k]);
  body_[k] = -1;
  held_ = best;
  dirty_ = true;
  ++version_;
  return r;
}

// A suction pad (or needle pad) at base_T_tcp, z into the part: the tool above it must not hit
// the bin or a part on the way in, and the pad holds the part whose surface lies under most of its
// disc within the bellows' give, if that is most of the disc.
GraspReport SimCell::closeSuction(const Pose& base_T_tcp, double approach_mm) {
  const auto& g = config_.gripper;
  const Pose tcp_T_base = base_T_tcp.inverse();
  const double pad_r = g.pad_diameter_mm / 2, seal = g.seal_depth_mm;
  const double z_far = -(g.tool_length_mm + approach_mm);
  const auto inTool = [&](const Eigen::Vector3d& p) {
    return p.head<2>().norm() <= pad_r && p.z() >= z_far && p.z() < -seal;
  };
  GraspReport r;
  for (const auto& bp : bin_points_) {
    if (inTool(tcp_T_base * bp.cast<double>())) {
      r.outcome = GraspOutcome::kCollision;
      r.detail = "the suction tool hits the bin or the floor";
      return r;
    }
  }
  // The pad's disc on a grid; a point of it seals on a part with a surface sample within
  // kSealReachMm of it across and the bellows' give along the approach.
  constexpr double kGridMm = 3.0, kSealReachMm = 4.0;
  std::vector<Eigen::Vector2d> disc;
  for (double x = -pad_r; x <= pad_r; x += kGridMm)
    for (double y = -pad_r; y <= pad_r; y += kGridMm)
      if (std::hypot(x, y) <= pad_r) disc.emplace_back(x, y);
  int best = -1;
  size_t best_sealed = 0;
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) continue;
    const Pose tcp_T_part = tcp_T_base * parts_[i].base_T_part;
    std::vector<Eigen::Vector2d> near;
    for (const auto& sp : samples_[static_cast<size_t>(parts_[i].type)].points) {
      const Eigen::Vector3d p = tcp_T_part * sp.cast<double>();
      if (inTool(p)) {
        r.outcome = GraspOutcome::kCollision;
        r.part = static_cast<int>(i);
        r.detail = "the suction tool hits part " + std::to_string(i);
        return r;
      }
      if (std::abs(p.z()) <= seal && p.head<2>().norm() <= pad_r + kSealReachMm) near.push_back(p.head<2>());
    }
    size_t sealed = 0;
    for (const auto& d : disc)
      sealed += std::any_of(near.begin(), near.end(), [&](const Eigen::Vector2d& q) { return (q - d).norm() <= kSealReachMm; });
    if (sealed > best_sealed) best_sealed = sealed, best = static_cast<int>(i);
  }
  constexpr double kMinSeal = 0.8;  // of the disc: less leaks
  if (best < 0 || static_cast<double>(best_sealed) < kMinSeal * static_cast<double>(disc.size())) {
    if (g.mandrel_diameter_mm > 0) return closeMandrel(tcp_T_base);
    r.outcome = GraspOutcome::kNoPart;
    r.part = best;
    r.detail = "the pad does not seal (" + std::to_string(best_sealed) + " of " + std::to_string(disc.size()) +
               " points of its disc on a part)";
    return r;
  }
  return takeOnAxis(tcp_T_base, best, r, "pad");
}

// The mandrel on the pad's axis, where the pad found no surface: it reaches from the bellows'
// give behind the pad to mandrel_length_mm beyond it, and springs back (holds nothing) where it
// meets the bin or a part there. It holds the part whose bore surrounds it and is, across every
// direction (kSectors sectors about the axis, opposite pairs), no wider than the mandrel open:
// opening, it would push the bore onto its axis, so it holds a few millimetres off the bore's
// axis too. The part is not moved; its centre of mass is checked where it lies.
GraspReport SimCell::closeMandrel(const Pose& tcp_T_base) {
  const auto& g = config_.gripper;
  const double r_in = g.mandrel_diameter_mm / 2, open = g.mandrel_diameter_mm + g.mandrel_expand_mm;
  const double z_near = -g.seal_depth_mm, z_far = g.mandrel_length_mm;
  GraspReport r;
  for (const auto& bp : bin_points_) {
    const Eigen::Vector3d p = tcp_T_base * bp.cast<double>();
    if (p.z() >= z_near && p.z() <= z_far && p.head<2>().norm() < r_in) {
      r.outcome = GraspOutcome::kNoPart;
      r.detail = "the pad does not seal and the mandrel meets the bin or the floor";
      return r;
    }
  }
  constexpr int kSectors = 8;
  int best = -1;
  double best_width = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < parts_.size(); ++i) {
    if (!parts_[i].in_bin) continue;
    const Pose tcp_T_part = tcp_T_base * parts_[i].base_T_part;
    std::array<double, kSectors> wall;  // the nearest surface about the mandrel, per sector
    wall.fill(std::numeric_limits<double>::infinity());
    for (const auto& sp : samples_[static_cast<size_t>(parts_[i].type)].points) {
      const Eigen::Vector3d p = tcp_T_part * sp.cast<double>();
      if (p.z() < z_near || p.z() > z_far) continue;
      const double radius = p.head<2>().norm();
      if (radius < r_in) {
        r.outcome = GraspOutcome::kNoPart;
        r.part = static_cast<int>(i);
        r.detail = "the pad does not seal and the mandrel meets part " + std::to_string(i);
        return r;
      }
      if (p.z() < 0) continue;
      const double a = std::atan2(p.y(), p.x()) + M_PI;
      auto& w = wall[static_cast<size_t>(std::min(kSectors - 1, static_cast<int>(a / (2 * M_PI) * kSectors)))];
      w = std::min(w, radius);
    }
    double width = 0;
    for (int k = 0; k < kSectors / 2; ++k) width = std::max(width, wall[static_cast<size_t>(k)] + wall[static_cast<size_t>(k + kSectors / 2)]);
    if (width < best_width) best_width = width, best = static_cast<int>(i);
  }
  if (best < 0 || best_width > open) {
    r.outcome = GraspOutcome::kNoPart;
    r.part = best;
    r.detail = "neither the pad seals nor the mandrel holds a bore (" +
               (std::isfinite(best_width) ? std::to_string(std::lround(best_width)) + " mm across" : std::string("none about it")) +
               ", the mandrel opens to " + std::to_string(std::lround(open)) + " mm)";
    return r;
  }
  return takeOnAxis(tcp_T_base, best, r, "mandrel");
}

// The part a pad or the mandrel holds, unless its centre of mass lies farther off the tool's axis
// (the TCP's z) than the tolerance: then the part turns off it.
GraspReport SimCell::takeOnAxis(const Pose& tcp_T_base, int best, GraspReport r, const char* tool) {
  r.part = best;
  const SimPart& part = parts_[static_cast<size_t>(best)];
  const Eigen::Vector3d com = tcp_T_base * (part.base_T_part * part_com_[static_cast<size_t>(part.type)].cast<double>());
  if (com.head<2>().norm() > config_.gripper.tolerance_mm) {
    r.outcome = GraspOutcome::kOffCentre;
    r.detail = "centre of mass " + std::to_string(com.head<2>().norm()) + " mm off the " + tool + "'s axis";
    return r;
  }
  return take(best, r);
}

void SimCell::release() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (held_ >= 0) parts_[static_cast<size_t>(held_)].held = false;
  held_ = -1;
}

bool SimCell::holding() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return held_ >= 0;
}

std::vector<SimPart> SimCell::parts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return parts_;
}

void SimCell::setParts(const std::vector<SimPart>& parts) {
  std::lock_guard<std::mutex> lock(mutex_);
  parts_ = parts;
  held_ = -1;
  rebuildPhysics();
  // A short settle establishes the contacts (pinning) and absorbs rounding in saved poses.
  physics_->settle(0.25);
  for (size_t i = 0; i < parts_.size(); ++i)
    if (body_[i] >= 0) parts_[i].base_T_part = physics_->pose(body_[i]);
  dirty_ = false;
  ++version_;
}

int SimCell::partsInBin() const {
  std::lock_guard<std::mutex> lock(mutex_);
  int n = 0;
  for (const auto& p : parts_) n += p.in_bin;
  return n;
}

double SimCell::maxPenetrationMm() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return physics_->maxPenetrationMm();
}

}  // namespace picker::sim
