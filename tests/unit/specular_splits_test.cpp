// Piecewise specular's split placement (renderer/src/epipolar/SpecularSplits.h, thesis 3.5
// listings 3.15-3.16), without GL: the peak lands where the reflected light ray meets the rail,
// and the split positions keep both ends and the peak.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "epipolar/SpecularSplits.h"

using namespace epivol;
using glm::dvec3;

namespace {

// Phong's R . V for the camera at rail offset b (view space of a source camera at offset bs).
double phong(dvec3 p, dvec3 n, dvec3 l, double bs, double b) {
  const dvec3 r = 2.0 * glm::dot(n, l) * n - l;
  return glm::dot(r, glm::normalize(dvec3(b - bs, 0, 0) - p));
}

}  // namespace

// A mirror-like point whose reflected light ray passes exactly through the camera of view 5 of
// 9: the peak is that view (thesis listing 3.15's intersection).
TEST(SpecularSplits, PeakAtTheViewTheReflectedRayMeets) {
  const double b0 = -0.4, step = 0.1, bs = b0;  // source camera at view 0
  const int views = 9, hit = 5;
  const dvec3 p(0.7, -0.3, -4.0);                      // in the source's view space
  const dvec3 camera(b0 + hit * step - bs, 0.0, 0.0);  // view 5's camera there
  const dvec3 v = glm::normalize(camera - p);
  const dvec3 l = glm::normalize(dvec3(0.3, 0.8, 0.5));
  const dvec3 n = glm::normalize(l + v);  // R = reflect(-l, n) is then v exactly
  const auto b = specular::highlightOffset(p, n, l, bs);
  ASSERT_TRUE(b.has_value());
  EXPECT_NEAR(*b, b0 + hit * step, 1e-9);
  EXPECT_EQ(specular::peakView(*b, b0, step, views), hit);
  // From another source camera the same world point gives the same rail offset.
  const double bs2 = b0 + 8 * step;
  const auto b2 = specular::highlightOffset(p + dvec3(bs - bs2, 0, 0), n, l, bs2);
  ASSERT_TRUE(b2.has_value());
  EXPECT_NEAR(*b2, *b, 1e-9);
}

// Where the ray misses the rail, the offset found is Phong's maximum along it: no view beats it.
TEST(SpecularSplits, PeakIsPhongsMaximumAlongTheRail) {
  const dvec3 l = glm::normalize(dvec3(0.35, 0.9, 0.45));
  int checked = 0;
  for (int i = 0; i < 40; ++i) {
    const double a = 0.37 * i, c = 0.61 * i;
    const dvec3 p(std::sin(a) * 2.0, std::cos(c) * 1.5, -3.0 - (i % 5));
    const dvec3 n = glm::normalize(dvec3(std::sin(1.3 * i), 0.6 + std::cos(0.7 * i), 1.0));
    const auto b = specular::highlightOffset(p, n, l, 0.0);
    if (!b) continue;
    ++checked;
    const double best = phong(p, n, l, 0.0, *b);
    for (double d : {-1.0, -0.1, -1e-3, 1e-3, 0.1, 1.0}) EXPECT_GE(best, phong(p, n, l, 0.0, *b + d) - 1e-12);
  }
  EXPECT_GT(checked, 10);
}

// A ray that heads away from the rail (or a surface facing away from the light) has no peak.
TEST(SpecularSplits, NoPeakWhenTheRayHeadsAway) {
  const dvec3 l(0, 1, 0), p(0, 1, -4);  // above the rail, which runs along x through the origin
  EXPECT_FALSE(specular::highlightOffset(p, dvec3(0, 1, 0), l, 0.0));  // reflects straight up, away
  EXPECT_FALSE(specular::highlightOffset(p, dvec3(0, -1, 0), l, 0.0));  // lit from behind
  EXPECT_TRUE(specular::highlightOffset(p, glm::normalize(dvec3(0, 1, 1)), l, 0.0));
  // Beyond the rail, or on an end view (a split anyway): no peak split.
  EXPECT_EQ(specular::peakView(5.0, 0.0, 0.1, 9), -1);
  EXPECT_EQ(specular::peakView(0.0, 0.0, 0.1, 9), -1);
  EXPECT_EQ(specular::peakView(0.8, 0.0, 0.1, 9), -1);
  EXPECT_EQ(specular::peakView(0.74, 0.0, 0.1, 9), 7);
}

TEST(SpecularSplits, PositionsKeepBothEndsAndThePeak) {
  for (int splits : {1, 2, 3, 8, 32}) {
    for (int peak : {-1, 1, 2, 15, 30}) {
      const auto t = specular::splitPositions(peak, 32, splits);
      ASSERT_EQ(t.size(), static_cast<std::size_t>(splits) + 2);
      EXPECT_EQ(t.front(), 0.0);
      EXPECT_EQ(t.back(), 1.0);
      for (std::size_t k = 1; k < t.size(); ++k) EXPECT_LT(t[k - 1], t[k]) << splits << " " << peak;
      if (peak >= 0) {
        const double tp = peak / 31.0;
        EXPECT_NE(std::find(t.begin(), t.end(), tp), t.end()) << splits << " " << peak;
      }
    }
  }
  // No peak: even; a peak at a quarter with 3 splits: one split left of it, two right.
  EXPECT_DOUBLE_EQ(specular::splitPositions(-1, 9, 3)[1], 0.25);
  const auto t = specular::splitPositions(2, 9, 3);
  EXPECT_DOUBLE_EQ(t[1], 0.25);
  EXPECT_DOUBLE_EQ(t[2], 0.5);
  EXPECT_DOUBLE_EQ(t[3], 0.75);
  const auto near = specular::splitPositions(1, 33, 3);  // the peak at 1/32: index kept at 1
  EXPECT_DOUBLE_EQ(near[1], 1.0 / 32);
  EXPECT_EQ(near[0], 0.0);
}
