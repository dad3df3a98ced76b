// CameraRail without a GL context: the camera positions, the frame, the projections and the
// epipolar property the interpolators rely on (a point moves along its image row, by a disparity
// linear in the camera offset and in 1/z).
#include <gtest/gtest.h>

#include <cmath>

#include "epivol/CameraRail.h"

namespace epivol {
namespace {

RailParams rail(int views, double baseline, std::optional<double> focus = std::nullopt) {
  RailParams p;
  p.center = {1.0, 2.0, 8.0};
  p.target = {1.0, 2.0, 0.0};
  p.views = views;
  p.baseline = baseline;
  p.fovDeg = 30.0;
  p.aspect = 4.0 / 3.0;
  p.nearPlane = 0.5;
  p.farPlane = 50.0;
  p.focus = focus;
  return p;
}

TEST(CameraRail, ViewsAreEquallySpacedAndCentred) {
  const CameraRail r(rail(9, 2.0));
  EXPECT_NEAR(r.offset(0), -1.0, 1e-12);
  EXPECT_NEAR(r.offset(8), 1.0, 1e-12);
  EXPECT_NEAR(r.offset(4), 0.0, 1e-12);
  for (int i = 1; i < 9; ++i) EXPECT_NEAR(r.offset(i) - r.offset(i - 1), 0.25, 1e-12) << i;
  // Positions lie on the rail's right axis through the centre, perpendicular to the view axis.
  for (int i = 0; i < 9; ++i) {
    const glm::dvec3 d = r.position(i) - glm::dvec3(1.0, 2.0, 8.0);
    EXPECT_NEAR(glm::dot(d, r.direction()), 0.0, 1e-12) << i;
    EXPECT_NEAR(glm::length(d), std::abs(r.offset(i)), 1e-12) << i;
  }
}

TEST(CameraRail, FrameIsOrthonormalAndRightHanded) {
  const CameraRail r(rail(4, 1.0));
  EXPECT_NEAR(glm::length(r.direction()), 1.0, 1e-12);
  EXPECT_NEAR(glm::length(r.right()), 1.0, 1e-12);
  EXPECT_NEAR(glm::dot(r.direction(), r.right()), 0.0, 1e-12);
  EXPECT_NEAR(glm::dot(r.direction(), r.cameraUp()), 0.0, 1e-12);
  const glm::dvec3 c = glm::cross(r.right(), r.direction());
  EXPECT_NEAR(glm::length(c - r.cameraUp()), 0.0, 1e-12);
  EXPECT_NEAR(r.direction().z, -1.0, 1e-12);  // looking from z = 8 towards z = 0
}

// A point stays on its row in every view, and its column moves by (W/2) P00 (b_0 - b_i) / z:
// linear in the offset and in 1/z, what a 1-D span per view assumes.
TEST(CameraRail, PointsMoveAlongTheirRowLinearlyInOffsetAndInverseDepth) {
  const int w = 640, h = 480;
  const CameraRail r(rail(5, 1.2));
  const glm::dvec3 pts[] = {{1.3, 2.4, 0.0}, {0.2, 1.1, -6.0}, {2.5, 3.0, 5.0}};
  for (const glm::dvec3& world : pts) {
    const glm::dvec3 p0 = r.projectToPixel(world, 0, w, h);
    for (int i = 1; i < 5; ++i) {
      const glm::dvec3 pi = r.projectToPixel(world, i, w, h);
      EXPECT_NEAR(pi.y, p0.y, 1e-9) << "row of view " << i;
      EXPECT_NEAR(pi.z, p0.z, 1e-9) << "depth of view " << i;
      const double expected = 0.5 * w * r.p00() * (r.offset(0) - r.offset(i)) / p0.z;
      EXPECT_NEAR(pi.x - p0.x, expected, 1e-7) << "disparity of view " << i;
    }
  }
}

// Off-axis: a point at the focus distance projects to the same pixel in every view.
TEST(CameraRail, FocusPlaneHasZeroParallax) {
  const int w = 320, h = 240;
  const CameraRail r(rail(7, 1.0, 6.0));
  const glm::dvec3 onFocus = glm::dvec3(1.0, 2.0, 8.0) + 6.0 * r.direction() + 0.4 * r.right();
  const glm::dvec3 p0 = r.projectToPixel(onFocus, 0, w, h);
  for (int i = 1; i < 7; ++i) {
    const glm::dvec3 pi = r.projectToPixel(onFocus, i, w, h);
    EXPECT_NEAR(pi.x, p0.x, 1e-7) << i;
    EXPECT_NEAR(pi.y, p0.y, 1e-7) << i;
  }
  const glm::dvec3 nearer = glm::dvec3(1.0, 2.0, 8.0) + 3.0 * r.direction();
  EXPECT_GT(std::abs(r.projectToPixel(nearer, 6, w, h).x - r.projectToPixel(nearer, 0, w, h).x), 1.0);
}

TEST(CameraRail, OneViewSitsAtTheCentre) {
  const CameraRail r(rail(1, 3.0));
  EXPECT_EQ(r.views(), 1);
  EXPECT_NEAR(r.offset(0), 0.0, 1e-12);
  EXPECT_NEAR(r.ndcShift(0), 0.0, 1e-12);
}

}  // namespace
}  // namespace epivol
