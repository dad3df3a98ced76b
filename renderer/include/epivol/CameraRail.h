#pragma once
// The camera rail of thesis 3.1: N cameras with one orientation and one set of intrinsics,
// equally spaced on a segment perpendicular to the view axis. Everything here is double
// precision on the CPU; GPU matrices are made camera-relative (relative to the rail centre) so a
// scene far from the origin keeps its precision.
#include <optional>

#include <glm/glm.hpp>

#include "epivol/Scene.h"

namespace epivol {

struct RailParams {
  glm::dvec3 center{0, 0, 5};  // rail centre
  glm::dvec3 target{0, 0, 0};  // d = normalize(target - center)
  glm::dvec3 up{0, 1, 0};
  int views = 48;
  double baseline = 1.0;       // distance between the leftmost and rightmost camera
  double fovDeg = 40.0;        // vertical field of view
  double aspect = 0.75;        // width / height of one view
  double nearPlane = 0.1;
  double farPlane = 100.0;
  std::optional<double> focus; // zero-parallax distance along d; none = parallel cameras
};

// Throws epivol::Error naming the bad field (views < 1, NaN/Inf, near <= 0, far <= near,
// fov outside (0, 180), baseline < 0, target == center, up parallel to d, focus <= 0).
void validateRail(const RailParams& params);

// Baseline from a view cone (degrees) at the focus distance: B = 2 D tan(cone / 2).
double baselineFromViewCone(double focus, double coneDeg);

// Default rail for a scene: from `hint` when there is one, else centred in front of the bounds
// (+z side) looking at their centre so the bounding sphere fits; baseline defaultBaseline(),
// near/far from bracketDepthRange().
RailParams defaultRailFor(const Bounds& bounds, int views, double aspect,
                          const std::optional<ViewHint>& hint = std::nullopt);

// Near and far that bracket `bounds` along the view direction (the same for every camera on
// the rail): far 5 % beyond the farthest corner, near 10 % before the nearest one but at least
// far / 1000 (a camera inside the bounds). Leaves the rail as it is for empty bounds.
void bracketDepthRange(RailParams& rail, const Bounds& bounds);

// A tenth of the distance from the rail centre to the target.
double defaultBaseline(const RailParams& rail);

class CameraRail {
 public:
  explicit CameraRail(const RailParams& params);  // validates

  const RailParams& params() const { return params_; }
  int views() const { return params_.views; }
  glm::dvec3 direction() const { return d_; }     // view direction d
  glm::dvec3 right() const { return r_; }         // r = normalize(cross(d, up))
  glm::dvec3 cameraUp() const { return u_; }      // cross(r, d)

  // Offset b_i of camera i along r: (i / (N - 1) - 0.5) * B, 0 when N = 1.
  double offset(int view) const;
  glm::dvec3 position(int view) const { return params_.center + offset(view) * r_; }

  // World -> view space of the rail centre camera, with the rail centre at the origin
  // (camera-relative): viewRelative() * (p - center).
  glm::dmat4 viewRelative() const;
  // World -> view space of camera i, absolute (for tests and CPU projection).
  glm::dmat4 view(int view) const;
  // Projection of camera i: symmetric, or off-axis with NDC x shifted by +P00 * b_i / D.
  // depthZeroToOne selects reversed-Z [1 at near, 0 at far] for glClipControl(ZERO_TO_ONE);
  // otherwise the classic OpenGL [-1, 1] mapping.
  glm::dmat4 projection(int view, bool reversedZ = false) const;
  double p00() const;  // f / aspect
  double p11() const;  // f = 1 / tan(fov / 2)
  // NDC x shift of view i (0 for parallel rails).
  double ndcShift(int view) const;

  // Refocus after render: the x shift in pixels (right positive) that moves view i of a frame
  // rendered on this rail, `width` pixels wide, to zero parallax at distance `focus`:
  //   (width / 2) * P00 * b_i * (1 / focus - 1 / D0),
  // D0 the rail's focus (1 / D0 = 0 for a parallel rail). Off-axis and parallel cameras share
  // position and orientation and differ only by the NDC shift P00 b_i / D (ndcShift), so a
  // sheared view equals the view rendered with that focus, up to resampling and its edges.
  double refocusShift(int view, int width, double focus) const;

  // Projects a world point into camera i: pixel coordinates (x right, y down, pixel centres at
  // half integers) and view-space depth (distance along d). For tests and CPU checks.
  glm::dvec3 projectToPixel(const glm::dvec3& world, int view, int width, int height) const;

 private:
  RailParams params_;
  glm::dvec3 d_, r_, u_;
};

}  // namespace epivol
