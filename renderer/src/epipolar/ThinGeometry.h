#pragma once
// Coverage extent's triangles (--coverage; docs/PIPELINES.md "Coverage extent"), CPU only and
// tested without GL (tests/unit/thin_geometry_test.cpp): the sweep takes those that may be a
// thin object's (thinCapable), those with an open edge and those with a neighbour across an
// edge, where it tells a contour (meshEdges).
//
// Shape alone does not make a thin object: the facets of a dense column are as narrow as a
// comb's strips, but each one's neighbours cover what it does not. thinCapable() keeps the
// needle-shaped triangles (longest edge L over three times the altitude on it) one of whose two
// long edges is open (no other triangle shares it) or a crease (the faces turn by more than
// kCreaseDegrees): an edge where the object can end on screen. A strip's halves (the shared
// diagonal is coplanar, the sides open), a needle, a thin box's faces qualify; a smooth mesh's
// slivers do not. shaders/coverage.geom.glsl sweeps only these as thin, and only when
// sweptOnScreen() holds for them in the source camera (the others with an open edge get bands
// along those edges only); --coverage auto counts them with the same test on the CPU
// (ResidentScene::thinTriangles) to decide whether a frame is worth the sweep.
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "epivol/Scene.h"

namespace epivol {

inline constexpr double kCreaseDegrees = 45.0;

// Per triangle of `primitive` (indices / 3 of them): 1 where it may be a thin object's, else 0.
std::vector<std::uint8_t> thinCapable(const Primitive& primitive);

// Per triangle of `primitive`: bit k set where its edge from corner k to corner k + 1 is open
// (no other triangle of the primitive has it, by position): where a surface ends, so where its
// silhouette is exact only if a sample records where within its pixel the edge passes. Coverage
// extent sweeps these edges of every triangle (coverage.geom.glsl), wide or thin: a wall's edge,
// a card's, a strip's sides. Degenerate triangles have none.
std::vector<std::uint8_t> openEdges(const Primitive& primitive);
// openEdges and, per triangle and edge (3 t + k), the vertex of the one other triangle that
// shares the edge which is not on it (kNoNeighbour when the edge is open or shared by more): the
// sweep's adjacency (sweep_select.comp.glsl), by which it tells where a folded card or a solid turns
// away from the camera, a contour, where the surface ends on screen as at an open edge.
inline constexpr std::uint32_t kNoNeighbour = 0xffffffffu;
// crease: bit k where the edge from corner k is shared by one other triangle that turns by more
// than kCreaseDegrees (either winding): a box's edge, a slat's, where two faces of one solid
// meet. The surface goes on across it but not as itself: a sample's extent ends there
// (source_sample.glsl), so that a lone side does not paint one face over the other.
struct MeshEdges {
  std::vector<std::uint8_t> open;
  std::vector<std::uint32_t> opposite;
  std::vector<std::uint8_t> crease;
};
MeshEdges meshEdges(const Primitive& primitive);

// The strips thin triangles belong to (coverage extent): a thin object is often cut into
// several triangles across its width as well as along it (a slat's 1 cm face, a wire in two
// columns), and a triangle's own chord, even completed across its diagonal, is then a part of
// the strip's. Per triangle of `primitive`, two lines that bound its strip on either side, near
// it: each a boundary edge of its strip (the coplanar thin triangles it reaches across shared
// edges that are neither open nor creases), the nearest on that side that runs beside it, as
// its two ends in the triangle's own plane coordinates (a, b: v0 + a (v1 - v0) + b (v2 - v0)),
// so the sweep can project them with the triangle's own clip positions. All zero where the
// triangle may not be thin, or no such pair is found (then its chord is completed as before).
struct StripLines {
  glm::vec4 a{0.0f}, b{0.0f};  // (a0, b0, a1, b1) of each line
};
std::vector<StripLines> thinStrips(const Primitive& primitive, const std::vector<std::uint8_t>& capable);

// The sweep's test (coverage.geom.glsl, which this mirrors): a triangle with window positions
// w[3] (pixels) and view-space corners v[3] is swept when its widest horizontal chord is under
// a pixel, it is at least kThinLength pixels tall and its normal is within acos(kFacing) of
// the line of sight.
inline constexpr double kThinChord = 1.0, kThinLength = 2.0, kFacing = 0.3;
bool sweptOnScreen(const glm::dvec2 w[3], const glm::dvec3 v[3]);

}  // namespace epivol
