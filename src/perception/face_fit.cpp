#include "perception/face_fit.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

namespace picker::perception {
namespace {
using Clock = std::chrono::steady_clock;

// Two unit vectors across a normal, e1 x e2 = n.
std::pair<Eigen::Vector3d, Eigen::Vector3d> basisAcross(const Eigen::Vector3d& n) {
  const Eigen::Vector3d e1 = n.unitOrthogonal();
  return {e1, n.cross(e1)};
}

// Signed distance of q to a convex counter-clockwise polygon, positive inside: the nearest edge
// line's (outside a corner this is the larger of the two lines' distances, a little under the
// corner's); and that edge's inward unit normal.
std::pair<double, Eigen::Vector2d> signedDistanceAndNormal(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& q) {
  double s = 1e9;
  Eigen::Vector2d normal = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d d = (poly[(i + 1) % poly.size()] - a).normalized();
    const double si = d.x() * (q.y() - a.y()) - d.y() * (q.x() - a.x());  // left of the edge: inside
    if (si < s) s = si, normal = Eigen::Vector2d(-d.y(), d.x());
  }
  return {s, normal};
}
double signedDistance(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& q) {
  return signedDistanceAndNormal(poly, q).first;
}

// Neighbouring flat faces turned less than this from each other approximate a curved surface.
constexpr double kMinCreaseDeg = 30.0;

// A pixel's chance of either side is kept off 0 and 1: a few pixels the model cannot explain (a
// neighbour's face in the same plane) weigh no more than this.
constexpr double kMinProbability = 0.01;

// One face of the part as the camera sees it at a pose.
struct FaceView {
  Eigen::Vector3d normal, centre, e1, e2;
  std::vector<Eigen::Vector2d> outline;  // about the centre, in (e1, e2)
};
FaceView viewOf(const ModelFace& f, const Pose& camera_T_part) {
  FaceView v;
  v.normal = camera_T_part.linear() * f.normal;
  v.centre = Eigen::Vector3d::Zero();
  for (const auto& p : f.outline) v.centre += camera_T_part * p;
  v.centre /= static_cast<double>(f.outline.size());
  std::tie(v.e1, v.e2) = basisAcross(v.normal);
  for (const auto& p : f.outline) {
    const Eigen::Vector3d d = camera_T_part * p - v.centre;
    v.outline.emplace_back(d.dot(v.e1), d.dot(v.e2));
  }
  return v;
}

// A pixel read about a face: where its ray meets the face's plane (about the centre, in the face's
// axes), the pixel's footprint there, and the measured point.
struct PixelOnPlane {
  Eigen::Vector2d q;
  double footprint_mm;
  Eigen::Vector3d measured;
  // The chance that the pixel's depth comes near the face's plane when it sees the side its ray
  // meets outside the face: a side seen steeply spreads over many millimetres of depth a pixel.
  double side_looks_on = 0;
  bool mixed = false;  // a mixed pixel taken as the face's: its depth is not the face's
};
// A pixel well inside a side face towards the camera: its depth says where that side's plane
// lies, and with it how the part is turned (the side's plane turns with it).
struct SideDepth {
  Eigen::Vector3d ray;  // (x, y, 1): its depth is its z
  double z, sigma;      // the measured depth and its spread along the ray
  size_t side;          // into the sides
};
struct Evidence {
  std::vector<PixelOnPlane> on, off;
  std::vector<SideDepth> side;
  int none = 0;
};

// sides: the model's other faces that face the camera at the same pose. Each pixel within the
// margin of the outline says that its ray meets the face (its depth on the face's plane), that it
// does not (no depth, since the face is measured wherever it is seen; a depth on a side it meets;
// a surface of its own behind the plane), or nothing (something in front; a depth near both the
// face and a side, where they meet; a mixed depth on no surface away from the face).
Evidence readPixels(const Cloud& cloud, const PixelRays& rays, const FaceView& v, const std::vector<FaceView>& sides,
                    const FaceFitOptions& o) {
  const auto& k = rays.intrinsics;
  double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
  for (const auto& p : v.outline) {
    const Eigen::Vector3d c = v.centre + p.x() * v.e1 + p.y() * v.e2;
    if (c.z() <= 0) return {};
    const double u = k.fx * c.x() / c.z() + k.cx, w = k.fy * c.y() / c.z() + k.cy;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, w), v1 = std::max(v1, w);
  }
  const int m = o.margin_px + 1;
  const int ua = std::max(1, static_cast<int>(std::floor(u0)) - m), ub = std::min(k.width - 2, static_cast<int>(std::ceil(u1)) + m);
  const int va = std::max(1, static_cast<int>(std::floor(v0)) - m), vb = std::min(k.height - 2, static_cast<int>(std::ceil(v1)) + m);
  const double plane_d = v.normal.dot(v.centre);
  const double tol = o.plane_tolerance_mm;
  const auto depthAt = [&](int u, int w) {
    const float z = cloud.at(u, w).z;
    return std::isfinite(z) ? static_cast<double>(z) : 0.0;
  };
  // The first side the ray meets within its outline (widened by the tolerance): the depth there
  // and how fast that depth changes from pixel to pixel. The sensor's error runs along the ray, so
  // a pixel's depth against this one, not its distance across the side, says which it saw.
  struct SideHit {
    double depth = 0, per_px = 0;
    bool inside = false;  // within the outline itself
    size_t index = 0;
  };
  const auto sideHit = [&](const Eigen::Vector3d& ray) -> std::optional<SideHit> {
    std::optional<SideHit> best;
    for (size_t i = 0; i < sides.size(); ++i) {
      const FaceView& f = sides[i];
      const double denom = f.normal.dot(ray);
      if (std::abs(denom) < 1e-6) continue;
      const double ts = f.normal.dot(f.centre) / denom;
      const Eigen::Vector3d d = ts * ray - f.centre;
      const double inside = signedDistance(f.outline, {d.dot(f.e1), d.dot(f.e2)});
      if (ts <= 0 || inside < -tol || (best && best->depth <= ts)) continue;
      // d(ts)/d(pixel): the ray's x/z and y/z change by 1/fx and 1/fy a pixel.
      const double per_px = std::hypot(ts * f.normal.x() / (k.fx * denom), ts * f.normal.y() / (k.fy * denom));
      best = SideHit{ts, per_px, inside >= 0, i};
    }
    return best;
  };
  const double axial_sigma = tol / 3;
  Evidence e;
  for (int w = va; w <= vb; ++w)
    for (int u = ua; u <= ub; ++u) {
      const Eigen::Vector2f& xy = rays.xy[static_cast<size_t>(w) * static_cast<size_t>(k.width) + static_cast<size_t>(u)];
      const Eigen::Vector3d ray(xy.x(), xy.y(), 1.0);
      const double denom = v.normal.dot(ray);
      if (std::abs(denom) < 1e-6) continue;
      const double t = plane_d / denom;  // the plane's depth along this pixel's ray
      if (t <= 0) continue;
      const Eigen::Vector3d on_plane = t * ray - v.centre;
      PixelOnPlane p{{on_plane.dot(v.e1), on_plane.dot(v.e2)}, t / k.fx, Eigen::Vector3d::Zero()};
      if (signedDistance(v.outline, p.q) < -o.margin_px * p.footprint_mm) continue;
      const double z = depthAt(u, w);
      if (z <= 0) {  // the face itself is measured wherever it is seen: no depth is off it
        e.off.push_back(p);
        continue;
      }
      if (z < t - tol) {  // something in front: no evidence
        ++e.none;
        continue;
      }
      p.measured = z * ray;
      const auto hit = sideHit(ray);
      if (hit && hit->inside) {
        // The spread of the side's depth a pixel: the sensor's along the ray, and its lateral
        // spread times how fast the side's depth changes.
        const double sigma = std::hypot(axial_sigma, o.edge_sigma_px * hit->per_px);
        const double spread = sigma * std::sqrt(2.0);
        p.side_looks_on = 0.5 * (std::erfc((hit->depth - t - tol) / spread) - std::erfc((hit->depth - t + tol) / spread));
        // Its depth, when the sensor's spread keeps it on the same side: the pixels around it
        // meet that side too, and it lies within that spread of the side's depth.
        const auto sameSide = [&](int du, int dw) {  // the pixels read lie a pixel inside the image
          const Eigen::Vector2f& n = rays.xy[static_cast<size_t>(w + dw) * static_cast<size_t>(k.width) + static_cast<size_t>(u + du)];
          const auto h = sideHit({n.x(), n.y(), 1.0});
          return h && h->inside && h->index == hit->index;
        };
        if (o.side_depths && std::abs(z - hit->depth) < 3 * sigma && sameSide(-1, 0) && sameSide(1, 0) && sameSide(0, -1) &&
            sameSide(0, 1))
          e.side.push_back({ray, z, sigma, hit->index});
      }
      // Where the face meets a side, a depth near both could be either: no evidence (a band as
      // wide on each side of the edge, so that dropping it pulls the outline neither way).
      const double to_face = std::abs(z - t), to_side = hit ? std::abs(z - hit->depth) : 1e9;
      if (to_face <= o.ambiguous_mm && to_side <= o.ambiguous_mm) {
        ++e.none;
        continue;
      }
      if (to_face <= tol && to_face <= to_side) {
        e.on.push_back(p);
        continue;
      }
      if (to_side <= tol) {
        e.off.push_back(p);
        continue;
      }
      // Behind the plane: another surface when two neighbours, also behind it, agree with its
      // depth. A mixed pixel hangs alone between the face and what lies behind; the sensor mixes
      // a pixel that sees the nearer surface at its edge (as cloudFromDepth's repair takes it), so
      // one beside the face (two neighbours on its plane), where no side is seen, is the face's.
      // Keeping those on the face stops its far edges being eaten away.
      int agree = 0, beside = 0;
      for (int dw = -1; dw <= 1; ++dw)
        for (int du = -1; du <= 1; ++du) {
          if (du == 0 && dw == 0) continue;
          const double zn = depthAt(u + du, w + dw);
          agree += zn > t + tol && std::abs(zn - z) <= tol;
          beside += zn > 0 && std::abs(zn - t) <= tol;
        }
      if (z > t + tol && agree >= 2) {
        e.off.push_back(p);
      } else if (z > t + tol && beside >= 2 && !(hit && hit->inside)) {
        p.mixed = true;
        e.on.push_back(p);
      } else {
        ++e.none;
      }
    }
  return e;
}

// The model's faces other than `face` that face the camera at a pose.
std::vector<FaceView> sidesOf(const std::vector<ModelFace>& faces, size_t face, const Pose& camera_T_part) {
  std::vector<FaceView> sides;
  for (size_t i = 0; i < faces.size(); ++i) {
    if (i == face) continue;
    FaceView v = viewOf(faces[i], camera_T_part);
    if (v.normal.dot(-v.centre) > 0) sides.push_back(std::move(v));
  }
  return sides;
}

// The pose moved by (a, b) along the face's axes and turned by phi about its normal at its centre.
Pose moved(const Pose& camera_T_part, const FaceView& v, double a, double b, double phi_rad) {
  Pose m = Pose::Identity();
  m.linear() = Eigen::AngleAxisd(phi_rad, v.normal).toRotationMatrix();
  m.translation() = v.centre + a * v.e1 + b * v.e2 - m.linear() * v.centre;
  return m * camera_T_part;
}
}  // namespace

std::vector<ModelFace> flatConvexFaces(const TriangleMesh& mesh, double min_area_mm2) {
  struct Group {
    Eigen::Vector3d normal;
    double offset, area = 0;
    std::vector<Eigen::Vector3d> points;
  };
  std::vector<Group> groups;
  const double same_normal = std::cos(1.0 * M_PI / 180.0);
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[tri[0]].cast<double>(), b = mesh.vertices[tri[1]].cast<double>(),
                          c = mesh.vertices[tri[2]].cast<double>();
    const Eigen::Vector3d cross = (b - a).cross(c - a);
    if (cross.norm() < 1e-9) continue;
    const Eigen::Vector3d n = cross.normalized();
    auto g = std::find_if(groups.begin(), groups.end(), [&](const Group& g) {
      return g.normal.dot(n) > same_normal && std::abs(n.dot(a) - g.offset) < 0.5;
    });
    if (g == groups.end()) g = groups.insert(groups.end(), Group{n, n.dot(a), 0.0, {}});
    g->area += cross.norm() / 2;
    g->points.insert(g->points.end(), {a, b, c});
  }
  // Which groups each corner (to a micrometre) belongs to: a facet of a curved surface (a
  // cylinder's flank as the mesh approximates it) shares an edge with a neighbour turned only a
  // little, where a block's side meets its neighbours at a crease.
  using Corner = std::array<long, 3>;
  const auto corner = [](const Eigen::Vector3d& p) {
    return Corner{std::lround(p.x() * 1000), std::lround(p.y() * 1000), std::lround(p.z() * 1000)};
  };
  std::map<Corner, std::vector<size_t>> groups_at;
  for (size_t i = 0; i < groups.size(); ++i)
    for (const auto& p : groups[i].points) {
      auto& at = groups_at[corner(p)];
      if (at.empty() || at.back() != i) at.push_back(i);
    }
  const double shallow = std::cos(kMinCreaseDeg * M_PI / 180.0);
  const auto onACurve = [&](size_t i) {
    std::map<size_t, std::set<Corner>> shared;
    for (const auto& p : groups[i].points)
      for (const size_t j : groups_at[corner(p)])
        if (j != i && groups[j].normal.dot(groups[i].normal) > shallow) shared[j].insert(corner(p));
    return std::any_of(shared.begin(), shared.end(), [](const auto& s) { return s.second.size() >= 2; });
  };
  std::vector<ModelFace> faces;
  for (size_t i = 0; i < groups.size(); ++i) {
    const Group& g = groups[i];
    if (g.area < min_area_mm2 || onACurve(i)) continue;
    const auto [e1, e2] = basisAcross(g.normal);
    std::vector<cv::Point2f> flat, hull;
    for (const auto& p : g.points) flat.emplace_back(static_cast<float>(p.dot(e1)), static_cast<float>(p.dot(e2)));
    cv::convexHull(flat, hull);
    // A ring or a notched face has less area than its hull: not convex.
    if (cv::contourArea(hull) > 1.02 * g.area) continue;
    ModelFace f;
    f.normal = g.normal;
    f.area_mm2 = g.area;
    for (const auto& h : hull) f.outline.push_back(h.x * e1 + h.y * e2 + g.offset * g.normal);
    // Counter-clockwise about the normal: a positive oriented area in (e1, e2).
    if (cv::contourArea(hull, true) < 0) std::reverse(f.outline.begin(), f.outline.end());
    faces.push_back(std::move(f));
  }
  return faces;
}

FaceFitResult fitFace(const Cloud& cloud, const PixelRays& rays, const std::vector<ModelFace>& faces,
                      const Pose& camera_T_part, const FaceFitOptions& o) {
  const auto t0 = Clock::now();
  FaceFitResult r;
  r.camera_T_part = camera_T_part;
  const auto done = [&](const std::string& why) {
    r.why_not = why;
    r.elapsed_ms = msSince(t0);
    return r;
  };
  const auto& k = rays.intrinsics;
  if (!cloud.isOrganized() || static_cast<int>(cloud.width) != k.width || static_cast<int>(cloud.height) != k.height ||
      k.width < 3 || k.height < 3)
    return done("the cloud is not the camera's image");
  double best_cos = std::cos(o.max_facing_deg * M_PI / 180.0);
  for (size_t i = 0; i < faces.size(); ++i) {
    const FaceView v = viewOf(faces[i], camera_T_part);
    const double c = v.normal.dot(-v.centre.normalized());
    if (c > best_cos) best_cos = c, r.face = static_cast<int>(i);
  }
  if (r.face < 0) return done("no flat face towards the camera");
  const ModelFace& face = faces[static_cast<size_t>(r.face)];

  // Which pixels lie on the face and which off it depends on where the part is: reading them
  // and fitting alternate until the outline stays put.
  const auto face_index = static_cast<size_t>(r.face);
  const double inv_sigma = 1.0 / (o.edge_sigma_px * std::sqrt(2.0));
  Pose pose = camera_T_part;
  for (int pass = 0; pass < o.passes; ++pass) {
    FaceView view = viewOf(face, pose);
    std::vector<FaceView> sides = sidesOf(faces, face_index, pose);
    Evidence e = readPixels(cloud, rays, view, sides, o);
    if (o.fit_plane) {
      // The plane through the measured points a pixel inside the outline: its tilt and height.
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      std::vector<Eigen::Vector3d> inner;
      for (const auto& p : e.on)
        if (!p.mixed && signedDistance(view.outline, p.q) > p.footprint_mm) inner.push_back(p.measured), mean += p.measured;
      if (static_cast<int>(inner.size()) < o.min_face_pixels) return done("too few pixels on the face");
      mean /= static_cast<double>(inner.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (const auto& p : inner) cov += (p - mean) * (p - mean).transpose();
      Eigen::Vector3d n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
      if (n.dot(view.normal) < 0) n = -n;
      const Eigen::Vector3d centre = view.centre + (n.dot(mean) - n.dot(view.centre)) * n;
      Pose m = Pose::Identity();
      m.linear() = Eigen::Quaterniond::FromTwoVectors(view.normal, n).toRotationMatrix();
      m.translation() = centre - m.linear() * view.centre;
      pose = m * pose;
      view = viewOf(face, pose);
      sides = sidesOf(faces, face_index, pose);
      e = readPixels(cloud, rays, view, sides, o);
    }
    r.on_face = static_cast<int>(e.on.size());
    r.off_face = static_cast<int>(e.off.size());
    r.no_evidence = e.none;
    r.side_pixels = static_cast<int>(e.side.size());
    if (r.on_face < o.min_face_pixels) return done("too few pixels on the face");

    // The outline across the face's plane and about its normal: the likelihood that each pixel on
    // the face samples inside it and each pixel off it outside, the outline blurred by the sensor.
    // Fisher scoring over x = (a, b, phi): the shift along the face's axes and the turn (radians).
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    const auto evaluate = [&](const Eigen::Vector3d& y, Eigen::Vector3d* grad, Eigen::Matrix3d* info) {
      const double c = std::cos(y.z()), s = std::sin(y.z());
      double l = 0;
      const auto add = [&](const PixelOnPlane& p, bool on) {
        const Eigen::Vector2d d = p.q - y.head<2>();
        const Eigen::Vector2d local(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
        const auto [dist, inward] = signedDistanceAndNormal(view.outline, local);
        const double scale = inv_sigma / p.footprint_mm, u = dist * scale;
        // Looking on the face: seeing it, or seeing a side at a depth near the face's.
        const double in = 0.5 * std::erfc(-u), b = p.side_looks_on;
        const double looks_on = b + (1 - b) * in;
        const double pr = std::clamp(on ? looks_on : 1 - looks_on, kMinProbability, 1 - kMinProbability);
        l -= std::log(pr);
        if (!grad || looks_on < kMinProbability || looks_on > 1 - kMinProbability) return;
        // d(dist)/dy: the local point moves by -R^T along the shift, by (local.y, -local.x) with the turn.
        const Eigen::Vector3d ds(-(inward.x() * c - inward.y() * s), -(inward.x() * s + inward.y() * c),
                                 inward.x() * local.y() - inward.y() * local.x());
        const double density = (1 - b) * scale * std::exp(-u * u) / std::sqrt(M_PI);  // d(looks_on)/d(dist)
        *grad += (on ? -density / looks_on : density / (1 - looks_on)) * ds;
        *info += density * density / (looks_on * (1 - looks_on)) * ds * ds.transpose();
      };
      for (const auto& p : e.on) add(p, true);
      for (const auto& p : e.off) add(p, false);
      // The sides' depths: each side's plane moved with the face gives the depth along each
      // pixel's ray, against the measured one; Huber's loss past two spreads (a depth from a
      // neighbouring surface).
      const auto sideDepth = [&](const SideDepth& p, const Eigen::Vector3d& at) {
        const Eigen::Matrix3d turn = Eigen::AngleAxisd(at.z(), view.normal).toRotationMatrix();
        const FaceView& f = sides[p.side];
        const Eigen::Vector3d n = turn * f.normal;
        const Eigen::Vector3d centre = view.centre + turn * (f.centre - view.centre) + at.x() * view.e1 + at.y() * view.e2;
        return n.dot(centre) / n.dot(p.ray);
      };
      for (const auto& p : e.side) {
        const double t = sideDepth(p, y), r = (p.z - t) / p.sigma, ar = std::abs(r);
        l += ar <= 2 ? 0.5 * r * r : 2 * ar - 2;
        if (!grad) continue;
        Eigen::Vector3d jac;  // d(t)/dy by differences, in spreads
        for (int i = 0; i < 3; ++i) {
          Eigen::Vector3d step = Eigen::Vector3d::Zero();
          step[i] = i < 2 ? 1e-3 : 1e-5;
          jac[i] = (sideDepth(p, y + step) - t) / (step[i] * p.sigma);
        }
        *grad -= (ar <= 2 ? r : 2 * r / ar) * jac;
        *info += (ar <= 2 ? 1.0 : 2 / ar) * jac * jac.transpose();
      }
      return l;
    };
    for (int step = 0; step < 20; ++step) {
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      const double l0 = evaluate(x, &g, &h);
      Eigen::Vector3d dx = -(h + 1e-6 * Eigen::Matrix3d::Identity()).ldlt().solve(g);
      // At most a millimetre and a degree a step, and halved until the loss falls.
      dx *= std::min(1.0, std::min(1.0 / std::max(1e-9, dx.head<2>().norm()), (M_PI / 180) / std::max(1e-12, std::abs(dx.z()))));
      int halve = 0;
      while (halve < 8 && evaluate(x + dx, nullptr, nullptr) >= l0) dx /= 2, ++halve;
      if (halve == 8) break;
      x += dx;
      if (dx.head<2>().norm() < 0.005 && std::abs(dx.z()) < 1e-4) break;
    }
    {
      // The outline's own information at the fit: how well these pixels can place it at all.
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      evaluate(x, &g, &h);
      const Eigen::Vector3d var = (h + 1e-9 * Eigen::Matrix3d::Identity()).inverse().diagonal();
      r.sigma = var.cwiseMax(0).cwiseSqrt();
      r.sigma.z() *= 180.0 / M_PI;
    }
    pose = moved(pose, view, x.x(), x.y(), x.z());
    if (x.head<2>().norm() < 0.05 && std::abs(x.z()) < 1e-3) break;
  }

  r.shift_mm = (pose.translation() - camera_T_part.translation()).norm();
  r.turn_deg = Eigen::AngleAxisd(pose.linear() * camera_T_part.linear().transpose()).angle() * 180.0 / M_PI;
  r.too_far = r.shift_mm > o.max_shift_mm || r.turn_deg > o.max_turn_deg;
  if (r.too_far)
    return done("the fit moved the pose too far (" + std::to_string(r.shift_mm) + " mm, " + std::to_string(r.turn_deg) + " deg)");
  r.fitted = true;
  r.camera_T_part = pose;
  r.elapsed_ms = msSince(t0);
  return r;
}

FloorRest restOnFloor(const std::vector<ModelFace>& faces, const Pose& camera_T_part, const Eigen::Vector4d& floor,
                      const FloorRestOptions& o) {
  FloorRest r;
  r.camera_T_part = camera_T_part;
  const double norm = floor.head<3>().norm();
  if (faces.empty() || norm <= 0) return r;
  const Eigen::Vector3d up = floor.head<3>() / norm;
  const double offset = floor.w() / norm;
  // The face most towards the floor, and the one most towards the camera (up, since the floor
  // faces the camera).
  size_t bottom = 0, top = 0;
  double lowest = 2, highest = -2;
  for (size_t i = 0; i < faces.size(); ++i) {
    const double c = (camera_T_part.linear() * faces[i].normal).dot(up);
    if (c < lowest) lowest = c, bottom = i;
    if (c > highest) highest = c, top = i;
  }
  if (-lowest < std::cos(o.max_tilt_deg * M_PI / 180.0)) return r;
  for (const auto& corner : faces[bottom].outline)
    if (std::abs(up.dot(camera_T_part * corner) + offset) > o.contact_mm) return r;
  const Eigen::Vector3d pivot = viewOf(faces[top], camera_T_part).centre;
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::Quaterniond::FromTwoVectors(camera_T_part.linear() * faces[bottom].normal, -up).toRotationMatrix();
  turn.translation() = pivot - turn.linear() * pivot;
  r.rests = true;
  r.camera_T_part = turn * camera_T_part;
  r.turn_deg = Eigen::AngleAxisd(turn.linear()).angle() * 180.0 / M_PI;
  return r;
}

}  // namespace picker::perception
