#pragma once
// Refinement of a found part against the depth image's outline of one flat face (a block's top).
// ICP holds a part sideways only by the points its outline throws past the model's edges, and
// those are unlike at the two edges of a face seen from above: at the edge nearer the camera the
// side face beyond is grazing (no depth) or measured steeply, its depth running on from the
// face's; at the far edge a time-of-flight sensor turns many of the face's edge pixels into mixed
// depths hanging behind it. Both pulled cube blocks about 0.8 mm towards the camera.
// Here the face's outline is moved across its plane and turned about its normal to the most
// likely place: each pixel near it says whether its ray meets the face, blurred by the sensor's
// lateral spread; what cannot tell (an occluder in front, a depth where face and side meet) says
// nothing. The depths measured well inside the sides the camera sees steeply say where those
// sides' planes lie, which turn and move with the face. Fisher scoring, the pixels read again
// after each fit, a few passes.
#include <string>
#include <vector>

#include "core/mesh.hpp"
#include "core/pose.hpp"
#include "perception/cloud_stages.hpp"

namespace picker::perception {

// A flat convex face of a part model, in the part frame: outward unit normal, and its outline,
// counter-clockwise seen from outside.
struct ModelFace {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  std::vector<Eigen::Vector3d> outline;
  double area_mm2 = 0;
};
// The mesh's flat faces (coplanar triangles with one normal) that are convex polygons (their
// area fills their outline's hull) of at least min_area_mm2 and meet their neighbours at a crease
// of 30 deg or more: a block's six sides; not a bobbin's ring-shaped end, nor the facets its
// mesh approximates its flank with.
std::vector<ModelFace> flatConvexFaces(const TriangleMesh& mesh, double min_area_mm2);

struct FaceFitOptions {
  double max_facing_deg = 40.0;    // the face's normal at most this far from the way to the camera
  double plane_tolerance_mm = 4.0;  // a pixel this near the face's plane along its ray is on it
  double ambiguous_mm = 2.5;        // this near both the face and a side along its ray: either
  double edge_sigma_px = 0.85;      // the outline's blur in the image (the sensor's lateral spread)
  int margin_px = 4;                // pixels this far outside the outline are read
  int min_face_pixels = 60;         // fewer on the face: no fit
  // The face's plane refitted to its pixels (tilt and height) before each pass. Off: the plane
  // stays as registration left it (cube blocks, 20 bins: tilt 0.41 deg so, 0.49 refitted).
  bool fit_plane = false;
  int passes = 4;  // reading the pixels and fitting, alternately, at most this often
  // The depths measured on the sides the camera sees steeply weigh in too: where each side's plane
  // lies holds the part towards the camera, and its turn, better than the outline alone.
  bool side_depths = true;
  // A fit that moves the pose farther than this is not kept (a neighbour's face in the same plane
  // beside it, say): the pose stays as registration left it. Registration leaves blocks up to
  // 3 mm and 9 deg off.
  double max_shift_mm = 5.0, max_turn_deg = 12.0;
};

struct FaceFitResult : StageTime {
  bool fitted = false;
  Pose camera_T_part = Pose::Identity();  // the refined pose (the given one when not fitted)
  int face = -1;                          // index into the faces
  int on_face = 0, off_face = 0, no_evidence = 0;  // pixels read
  int side_pixels = 0;                    // of them, depths read on the sides (side_depths)
  double shift_mm = 0, turn_deg = 0;      // how far the fit moved the pose
  // Standard errors the pixels' own information allows (the inverse Fisher information at the
  // fit): across the face's plane along its two axes (mm), and the turn about its normal (deg).
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();
  std::string why_not;                    // when not fitted
  // Not fitted because the fit moved the pose farther than max_shift_mm or max_turn_deg: the
  // image's outline of the face lies elsewhere, and the pose is in doubt.
  bool too_far = false;
};

// organized: the frame's cloud, one point per pixel (NaN: no depth), as cloudFromDepth makes it;
// rays: the same camera's pixel rays.
FaceFitResult fitFace(const Cloud& organized, const PixelRays& rays, const std::vector<ModelFace>& faces,
                      const Pose& camera_T_part, const FaceFitOptions& options);

// A part lying flat on the floor: when its face turned most towards the floor is within
// max_tilt_deg of the floor's plane and every corner of it within contact_mm of the plane, the
// part is turned about the centre of its face towards the camera (the one the camera measures) to
// lie flat. The floor's plane, fitted to thousands of points, holds the tilt far better than the
// part's own few hundred.
struct FloorRestOptions {
  double contact_mm = 2.0;
  double max_tilt_deg = 3.0;
};
struct FloorRest {
  bool rests = false;
  Pose camera_T_part = Pose::Identity();  // turned to lie flat when it rests, else the given one
  double turn_deg = 0;                    // how far it was turned
};
// floor: a x + b y + c z + d = 0 in the camera frame, its normal towards the camera.
FloorRest restOnFloor(const std::vector<ModelFace>& faces, const Pose& camera_T_part, const Eigen::Vector4d& floor,
                      const FloorRestOptions& options);

}  // namespace picker::perception
