// Coverage extent's automatic choice counts the triangles that may be thin on screen
// (epipolar/ThinGeometry.h): narrower than a pixel and at least two pixels long at some scale
// of the frame. Checked on shapes whose answer is known, without GL.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "epipolar/ThinGeometry.h"

using namespace epivol;

namespace {

// A w x h rectangle in the xy plane as two triangles.
Primitive rectangle(float w, float h) {
  Primitive p;
  p.vertices = {{{0, 0, 0}, {0, 0, 1}, {0, 0}},
                {{w, 0, 0}, {0, 0, 1}, {1, 0}},
                {{w, h, 0}, {0, 0, 1}, {1, 1}},
                {{0, h, 0}, {0, 0, 1}, {0, 1}}};
  p.indices = {0, 1, 2, 0, 2, 3};
  return p;
}

TEST(NeedleHistogram, AStripIsThinOnlyWhereItIsUnderAPixelAndTwoPixelsLong) {
  // 0.01 x 1: its halves' altitude to the diagonal is just under 0.01, the diagonal just over 1.
  const NeedleHistogram h = NeedleHistogram::of(rectangle(0.01f, 1.0f), thinCapable(rectangle(0.01f, 1.0f)));
  EXPECT_EQ(h.needles(), 2u);
  EXPECT_EQ(h.thinWithin(10, 50), 2u);     // 0.1-0.5 px wide, 10-50 px long
  EXPECT_EQ(h.thinWithin(400, 1000), 0u);  // 4-10 px wide
  EXPECT_EQ(h.thinWithin(0.1, 0.5), 0u);   // under a pixel long: a speck
}

TEST(NeedleHistogram, ASquareIsNeverANeedle) {
  const NeedleHistogram h = NeedleHistogram::of(rectangle(1.0f, 1.0f), thinCapable(rectangle(1.0f, 1.0f)));
  EXPECT_EQ(h.needles(), 0u);
  EXPECT_EQ(h.thinWithin(1e-6, 1e6), 0u);
}

TEST(NeedleHistogram, DegenerateTrianglesAreSkipped) {
  Primitive p = rectangle(1.0f, 1.0f);
  p.indices = {0, 0, 0, 0, 1, 1};  // no area, then a segment
  const NeedleHistogram h = NeedleHistogram::of(p, thinCapable(p));
  EXPECT_EQ(h.thinWithin(1e-6, 1e6), h.needles());  // whatever it kept, no crash and consistent
  EXPECT_LE(h.needles(), 1u);
}

// A column of 64 facets 1 tall around a radius of 0.1: every facet is a needle (0.0098 wide),
// but its long edges are shared with the next facets at 5.6 degrees: a surface, not a thin
// object. A box 0.01 x 1 x 1 (a fin): its faces meet at 90 degrees, creases: all capable.
TEST(ThinCapable, AColumnsFacetsAreNotAFinsFacesAre) {
  Primitive column;
  const int n = 64;
  for (int i = 0; i < n; ++i) {
    const float a = 6.2831853f * static_cast<float>(i) / n;
    column.vertices.push_back({{0.1f * std::cos(a), 0, 0.1f * std::sin(a)}, {0, 0, 1}, {0, 0}});
    column.vertices.push_back({{0.1f * std::cos(a), 1, 0.1f * std::sin(a)}, {0, 0, 1}, {0, 1}});
  }
  for (std::uint32_t i = 0; i < static_cast<std::uint32_t>(n); ++i) {
    const std::uint32_t j = (i + 1) % n;
    column.indices.insert(column.indices.end(), {2 * i, 2 * j, 2 * j + 1, 2 * i, 2 * j + 1, 2 * i + 1});
  }
  const auto c = thinCapable(column);
  EXPECT_EQ(std::count(c.begin(), c.end(), 1), 0);
  EXPECT_EQ(NeedleHistogram::of(column, c).thinWithin(1, 1000), 0u);

  Primitive fin;
  const float hx = 0.005f, hy = 0.5f, hz = 0.5f;
  const glm::vec3 corners[8] = {{-hx, -hy, -hz}, {hx, -hy, -hz}, {hx, hy, -hz}, {-hx, hy, -hz},
                                {-hx, -hy, hz},  {hx, -hy, hz},  {hx, hy, hz},  {-hx, hy, hz}};
  for (const auto& v : corners) fin.vertices.push_back({v, {0, 0, 1}, {0, 0}});
  // The two large faces (z = +-hz) and the two thin ones (x = +-hx) facing the camera along x:
  // all of them are needles of this fin seen from the front or the side.
  fin.indices = {4, 5, 6, 4, 6, 7, 0, 2, 1, 0, 3, 2, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3,
                 3, 7, 6, 3, 6, 2, 0, 1, 5, 0, 5, 4};
  const auto f = thinCapable(fin);
  // The x = +-hx faces (0.01 x 1 squares' halves are not needles: 1 x 1), the z faces are
  // 0.01 x 1 needles whose long edges are creases with the x faces.
  EXPECT_EQ(f[0] + f[1] + f[2] + f[3], 4);
}

}  // namespace
