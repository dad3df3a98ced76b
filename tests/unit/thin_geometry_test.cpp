// Which triangles coverage extent sweeps (epipolar/ThinGeometry.h): those with an open edge, and
// needle-shaped ones with an open or creased long edge, and of those the ones narrower than a
// pixel, at least two pixels tall and facing the camera as thin ones. Checked on shapes whose answer is known, without GL.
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

TEST(ThinCapable, AStripsHalvesAreASquaresAreNot) {
  const auto strip = thinCapable(rectangle(0.01f, 1.0f));
  EXPECT_EQ(strip, (std::vector<std::uint8_t>{1, 1}));  // open long sides, the diagonal shared
  const auto square = thinCapable(rectangle(1.0f, 1.0f));
  EXPECT_EQ(square, (std::vector<std::uint8_t>{0, 0}));  // no needle (L = 2a)
}

TEST(ThinCapable, DegenerateTrianglesAreSkipped) {
  Primitive p = rectangle(1.0f, 1.0f);
  p.indices = {0, 0, 0, 0, 1, 1};  // no area, then a segment
  EXPECT_EQ(thinCapable(p), (std::vector<std::uint8_t>{0, 0}));
}

// The on-screen test: a triangle facing the camera, 0.5 px across and 10 px tall, is swept;
// 2 px across, 1.5 px tall, or seen edge-on (its normal at 80 degrees to the line of sight), not.
TEST(SweptOnScreen, NarrowTallAndFacing) {
  const glm::dvec3 facing[3] = {{0, 0, -5}, {0.01, 0, -5}, {0, 0.2, -5}};
  const glm::dvec2 thin[3] = {{10, 10}, {10.5, 10}, {10, 20}};
  EXPECT_TRUE(sweptOnScreen(thin, facing));
  const glm::dvec2 wide[3] = {{10, 10}, {12, 10}, {10, 20}};
  EXPECT_FALSE(sweptOnScreen(wide, facing));
  const glm::dvec2 short_[3] = {{10, 10}, {10.5, 10}, {10, 11.5}};
  EXPECT_FALSE(sweptOnScreen(short_, facing));
  const double a = 80.0 * 3.14159265358979 / 180.0;
  const glm::dvec3 edgeOn[3] = {{0, 0, -5}, {0.01 * std::cos(a), 0, -5 - 0.01 * std::sin(a)}, {0, 0.2, -5}};
  EXPECT_FALSE(sweptOnScreen(thin, edgeOn));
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

// Open edges: a rectangle's four sides are open and its diagonal is not (bit k: corner k to
// k + 1; triangle 0 is 0 1 2, triangle 1 is 0 2 3). Repeated vertices at one position (a mesh
// split for UVs) still share their edges; a closed box has none; degenerate triangles none.
TEST(OpenEdges, ARectanglesSidesNotItsDiagonal) {
  EXPECT_EQ(openEdges(rectangle(1.0f, 1.0f)), (std::vector<std::uint8_t>{0b011, 0b110}));
  Primitive split = rectangle(1.0f, 1.0f);
  split.vertices.push_back(split.vertices[0]);
  split.vertices.push_back(split.vertices[2]);
  split.indices = {0, 1, 2, 4, 5, 3};  // the second triangle from copies of corners 0 and 2
  EXPECT_EQ(openEdges(split), (std::vector<std::uint8_t>{0b011, 0b110}));
  Primitive degenerate = rectangle(1.0f, 1.0f);
  degenerate.indices = {0, 1, 1, 0, 2, 3};
  EXPECT_EQ(openEdges(degenerate), (std::vector<std::uint8_t>{0, 0b111}));
}

// The sweep's adjacency: across a rectangle's diagonal each triangle's neighbour is the other,
// and its far corner the one the first does not have (triangle 0 is 0 1 2, its edge 2 -> 0 the
// diagonal: 3; triangle 1 is 0 2 3, its edge 0 -> 2: 1), also when the second triangle uses
// copies of the shared corners; the open sides have none, and neither has an edge that three
// triangles share (a fin on a plate: no one neighbour to tell a contour by).
TEST(MeshEdges, NeighboursFarCornersAcrossSharedEdges) {
  const MeshEdges e = meshEdges(rectangle(1.0f, 1.0f));
  EXPECT_EQ(e.open, (std::vector<std::uint8_t>{0b011, 0b110}));
  EXPECT_EQ(e.opposite, (std::vector<std::uint32_t>{kNoNeighbour, kNoNeighbour, 3, 1, kNoNeighbour, kNoNeighbour}));
  Primitive split = rectangle(1.0f, 1.0f);
  split.vertices.push_back(split.vertices[0]);
  split.vertices.push_back(split.vertices[2]);
  split.indices = {0, 1, 2, 4, 5, 3};
  EXPECT_EQ(meshEdges(split).opposite,
            (std::vector<std::uint32_t>{kNoNeighbour, kNoNeighbour, 3, 1, kNoNeighbour, kNoNeighbour}));
  Primitive fin = rectangle(1.0f, 1.0f);
  fin.vertices.push_back({{0.5f, 0.5f, 1.0f}, {1, 0, 0}, {0, 0}});
  fin.indices.insert(fin.indices.end(), {0, 2, 4});  // a third triangle on the diagonal
  const MeshEdges f = meshEdges(fin);
  EXPECT_EQ(f.opposite[2], kNoNeighbour);
  EXPECT_EQ(f.opposite[3], kNoNeighbour);
  EXPECT_EQ(f.open, (std::vector<std::uint8_t>{0b011, 0b110, 0b110}));
}

// A closed unit cube, its corners shared by its faces' triangles.
Primitive unitCube() {
  Primitive box;
  const glm::vec3 corners[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  for (const auto& v : corners) box.vertices.push_back({v, {0, 0, 1}, {0, 0}});
  box.indices = {4, 5, 6, 4, 6, 7, 0, 2, 1, 0, 3, 2, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3,
                 3, 7, 6, 3, 6, 2, 0, 1, 5, 0, 5, 4};
  return box;
}

TEST(OpenEdges, AClosedBoxHasNone) {
  Primitive box = unitCube();
  const auto open = openEdges(box);
  EXPECT_EQ(std::count(open.begin(), open.end(), 0), 12);
  const auto far = meshEdges(box).opposite;  // closed: every edge has its one neighbour
  EXPECT_EQ(std::count(far.begin(), far.end(), kNoNeighbour), 0);
  box.indices.resize(30);  // one face missing: the four triangles around the hole gain an edge
  const auto holed = openEdges(box);
  int edges = 0;
  for (auto b : holed) edges += (b & 1) + ((b >> 1) & 1) + ((b >> 2) & 1);
  EXPECT_EQ(edges, 4);
}

// Creases: every edge of a closed box (its faces meet at 90 degrees) but no face's diagonal; a
// rectangle's diagonal is none; a card folded by 30 degrees has none, by 90 degrees its fold
// is one, in either winding (double-sided geometry may face either way); open edges never are.
TEST(MeshEdges, CreasesWhereFacesTurnByMoreThan45Degrees) {
  const MeshEdges b = meshEdges(unitCube());
  int creases = 0;
  for (auto bits : b.crease) creases += (bits & 1) + ((bits >> 1) & 1) + ((bits >> 2) & 1);
  EXPECT_EQ(creases, 2 * 12);  // the box's 12 edges, each seen from its two triangles
  EXPECT_EQ(meshEdges(rectangle(1.0f, 1.0f)).crease, (std::vector<std::uint8_t>{0, 0}));
  // Two unit squares sharing the edge x = 0 (triangles 0 1 2, 0 2 3 and 0 3 4, 0 4 5), the
  // second turned by `degrees` about it.
  const auto fold = [](double degrees, bool flip) {
    const float c = static_cast<float>(std::cos(degrees * 3.14159265358979323846 / 180.0));
    const float s = static_cast<float>(std::sin(degrees * 3.14159265358979323846 / 180.0));
    Primitive p;
    p.vertices = {{{0, 0, 0}, {0, 0, 1}, {0, 0}}, {{1, 0, 0}, {0, 0, 1}, {0, 0}},
                  {{1, 1, 0}, {0, 0, 1}, {0, 0}}, {{0, 1, 0}, {0, 0, 1}, {0, 0}},
                  {{-c, 1, s}, {0, 0, 1}, {0, 0}}, {{-c, 0, s}, {0, 0, 1}, {0, 0}}};
    p.indices = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5};
    if (flip) p.indices = {0, 1, 2, 0, 2, 3, 0, 4, 3, 0, 5, 4};
    return meshEdges(p).crease;
  };
  for (bool flip : {false, true}) {
    EXPECT_EQ(fold(30.0, flip), (std::vector<std::uint8_t>{0, 0, 0, 0})) << flip;
    const auto folded = fold(90.0, flip);
    EXPECT_EQ(folded[0], 0) << flip;
    EXPECT_EQ(folded[1], 0b100) << flip;  // 0 2 3's edge 3 -> 0 (its third) ...
    // ... is 0 3 4's edge 0 -> 3 (its first), or 0 4 3's edge 3 -> 0 (its third)
    EXPECT_EQ(folded[2], flip ? 0b100 : 0b001) << flip;
    EXPECT_EQ(folded[3], 0) << flip;
  }
}

// A strip 1 cm wide and 1 m long cut into `columns` across and `rows` along, as the procedural
// scenes cut their faces (two triangles a cell).
Primitive cutStrip(int columns, int rows) {
  Primitive p;
  for (int j = 0; j <= rows; ++j)
    for (int i = 0; i <= columns; ++i)
      p.vertices.push_back({{0.01f * static_cast<float>(i) / static_cast<float>(columns),
                             static_cast<float>(j) / static_cast<float>(rows), 0.0f},
                            {0, 0, 1}, {0, 0}});
  const auto at = [&](int i, int j) { return static_cast<std::uint32_t>(j * (columns + 1) + i); };
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < columns; ++i)
      p.indices.insert(p.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i, j + 1)});
  return p;
}

// Every triangle of a strip cut into columns is bounded by the strip's two sides (x = 0 and x =
// 1 cm), whichever column it lies in: its lines' ends, mapped back from plane coordinates, lie on
// them. A strip of one column gets its sides too; a square (not thin) gets none.
TEST(ThinStrips, EveryColumnIsBoundedByTheStripsSides) {
  for (int columns : {1, 2, 3}) {
    const Primitive p = cutStrip(columns, 4);
    const auto capable = thinCapable(p);
    const auto strips = thinStrips(p, capable);
    for (size_t t = 0; t < strips.size(); ++t) {
      ASSERT_NE(strips[t].a, strips[t].b) << columns << " columns, triangle " << t;
      const glm::vec3 v0 = p.vertices[p.indices[3 * t]].position, v1 = p.vertices[p.indices[3 * t + 1]].position,
                      v2 = p.vertices[p.indices[3 * t + 2]].position;
      const auto point = [&](float a, float b) { return v0 + a * (v1 - v0) + b * (v2 - v0); };
      std::vector<float> xs;
      for (const glm::vec4& l : {strips[t].a, strips[t].b}) {
        const glm::vec3 e0 = point(l.x, l.y), e1 = point(l.z, l.w);
        EXPECT_NEAR(e0.x, e1.x, 1e-6) << "a line along the strip";
        xs.push_back(e0.x);
      }
      std::sort(xs.begin(), xs.end());
      EXPECT_NEAR(xs[0], 0.0f, 1e-6) << columns << " columns, triangle " << t;
      EXPECT_NEAR(xs[1], 0.01f, 1e-6) << columns << " columns, triangle " << t;
    }
  }
  const Primitive square = cutStrip(1, 1);
  Primitive wide = square;
  for (auto& v : wide.vertices) v.position.x *= 100.0f;
  const auto strips = thinStrips(wide, thinCapable(wide));
  for (const auto& s : strips) EXPECT_EQ(s.a, s.b);
}

}  // namespace
