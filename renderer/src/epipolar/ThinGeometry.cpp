#include "epipolar/ThinGeometry.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>
#include <utility>

#include <glm/glm.hpp>

namespace epivol {

namespace {
// A triangle's corners, its longest edge L and its altitude over it (0 when degenerate).
struct Shape {
  glm::dvec3 v[3];
  double longest = 0, altitude = 0;
};
Shape shapeOf(const Primitive& p, size_t i) {
  Shape s;
  for (int k = 0; k < 3; ++k) s.v[k] = glm::dvec3(p.vertices.at(p.indices[i + k]).position);
  for (int k = 0; k < 3; ++k) s.longest = std::max(s.longest, glm::length(s.v[(k + 1) % 3] - s.v[k]));
  const double area2 = glm::length(glm::cross(s.v[1] - s.v[0], s.v[2] - s.v[0]));
  s.altitude = s.longest > 0 && std::isfinite(area2) ? area2 / s.longest : 0;
  return s;
}
// Needle-shaped: L > 3a, a margin over the 2a below which a triangle is never thin on screen.
bool needleShaped(const Shape& s) { return s.longest > 0 && s.altitude > 0 && s.longest > 3.0 * s.altitude; }

// An edge by its two corners' positions (meshes repeat vertices for normals and UVs), in order.
struct EdgeKey {
  glm::vec3 a, b;
  bool operator==(const EdgeKey& o) const { return a == o.a && b == o.b; }
};
struct EdgeHash {
  size_t operator()(const EdgeKey& e) const {
    std::uint32_t w[6];
    std::memcpy(w, &e.a, sizeof(e.a));
    std::memcpy(w + 3, &e.b, sizeof(e.b));
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint32_t x : w) h = (h ^ x) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};
constexpr double kStripColumns = 4.0;
// Two triangles of one strip: their normals within about 1.8 degrees (either winding).
constexpr double kCoplanar = 0.9995;
double creaseCosine() { return std::cos(kCreaseDegrees * 3.14159265358979323846 / 180.0); }
EdgeKey edgeKey(glm::vec3 a, glm::vec3 b) {
  const bool swap = a.x != b.x ? a.x > b.x : a.y != b.y ? a.y > b.y : a.z > b.z;
  return swap ? EdgeKey{b, a} : EdgeKey{a, b};
}
}  // namespace

std::vector<std::uint8_t> thinCapable(const Primitive& p) {
  const size_t n = p.indices.size() / 3;
  std::vector<std::uint8_t> out(n, 0);
  // The faces around each edge of a needle-shaped triangle, by triangle and unit normal. Only
  // those edges are kept, and shapes are recomputed rather than stored: a million-triangle mesh
  // has few needles, and per-triangle arrays would cost a hundred megabytes at load.
  struct Face {
    std::uint32_t triangle;
    glm::vec3 normal;
  };
  std::unordered_map<EdgeKey, std::vector<Face>, EdgeHash> around;
  const auto edgeOf = [](const Shape& s, int k) { return edgeKey(glm::vec3(s.v[k]), glm::vec3(s.v[(k + 1) % 3])); };
  const auto normalOf = [](const Shape& s) { return glm::normalize(glm::cross(s.v[1] - s.v[0], s.v[2] - s.v[0])); };
  for (size_t t = 0; t < n; ++t) {
    const Shape s = shapeOf(p, 3 * t);
    if (needleShaped(s))
      for (int k = 0; k < 3; ++k) around[edgeOf(s, k)];
  }
  if (around.empty()) return out;
  for (size_t t = 0; t < n; ++t) {
    const Shape s = shapeOf(p, 3 * t);
    if (!(s.altitude > 0)) continue;
    for (int k = 0; k < 3; ++k)
      if (auto it = around.find(edgeOf(s, k)); it != around.end())
        it->second.push_back({static_cast<std::uint32_t>(t), glm::vec3(normalOf(s))});
  }
  const double crease = creaseCosine();
  for (size_t t = 0; t < n; ++t) {
    const Shape s = shapeOf(p, 3 * t);
    if (!needleShaped(s)) continue;
    const glm::dvec3 normal = normalOf(s);
    int shortest = 0;  // its two long edges are the other two
    for (int k = 1; k < 3; ++k)
      if (glm::length(s.v[(k + 1) % 3] - s.v[k]) < glm::length(s.v[(shortest + 1) % 3] - s.v[shortest])) shortest = k;
    for (int k = 0; k < 3 && !out[t]; ++k) {
      if (k == shortest) continue;
      // Open when no other triangle has the edge; a crease when every other one turns away by
      // more than kCreaseDegrees (either winding: double-sided geometry may face either way).
      bool smooth = false;
      for (const Face& f : around.at(edgeOf(s, k)))
        if (f.triangle != t && std::abs(glm::dot(glm::dvec3(f.normal), normal)) >= crease) smooth = true;
      if (!smooth) out[t] = 1;
    }
  }
  // A strip cut into columns across its width has needles with no open or creased long edge
  // (the middle columns'): they are the strip's as much as its sides are. So the mark spreads
  // across shared edges to coplanar needles (a curved surface's facets are not coplanar), as
  // long as what it reaches stays a strip: at most kStripColumns of the marked needles' width
  // across (a flat panel cut into slivers is no thin object, and each sliver's neighbours cover
  // what it does not).
  const std::vector<std::uint8_t> marked = out;
  std::vector<std::uint8_t> seen(n, 0);
  std::vector<std::uint32_t> members;
  for (size_t seed = 0; seed < n; ++seed) {
    if (!marked[seed] || seen[seed]) continue;
    members.assign(1, static_cast<std::uint32_t>(seed));
    seen[seed] = 1;
    const Shape first = shapeOf(p, 3 * seed);
    const glm::dvec3 normal = normalOf(first);
    double altitude = 0;
    for (size_t i = 0; i < members.size(); ++i) {
      const std::uint32_t t = members[i];
      const Shape s = shapeOf(p, 3 * t);
      if (marked[t]) altitude = std::max(altitude, s.altitude);
      for (int k = 0; k < 3; ++k) {
        const auto& faces = around.at(edgeOf(s, k));
        if (faces.size() != 2) continue;
        const Face& f = faces[0].triangle == t ? faces[1] : faces[0];
        if (seen[f.triangle] || std::abs(glm::dot(glm::dvec3(f.normal), normal)) < kCoplanar) continue;
        if (!needleShaped(shapeOf(p, 3 * f.triangle))) continue;
        seen[f.triangle] = 1;
        members.push_back(f.triangle);
      }
    }
    if (members.size() < 2) continue;
    // Across: perpendicular, in the plane, to the first needle's side: its longest edge that is
    // open or a crease (its diagonal would lean across a long strip).
    glm::dvec3 along(0.0);
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 d = first.v[(k + 1) % 3] - first.v[k];
      const auto& faces = around.at(edgeOf(first, k));
      bool side = faces.size() == 1;
      for (const Face& f : faces)
        if (f.triangle != seed && std::abs(glm::dot(glm::dvec3(f.normal), normal)) < crease) side = true;
      if (side && glm::length(d) > glm::length(along)) along = d;
    }
    if (!(glm::length(along) > 0)) continue;
    const glm::dvec3 across = glm::normalize(glm::cross(normal, along));
    double lo = 1e300, hi = -1e300;
    for (std::uint32_t t : members) {
      const Shape s = shapeOf(p, 3 * t);
      for (const glm::dvec3& v : s.v) {
        lo = std::min(lo, glm::dot(v, across));
        hi = std::max(hi, glm::dot(v, across));
      }
    }
    if (hi - lo > kStripColumns * altitude * 1.01) continue;
    for (std::uint32_t t : members) out[t] = 1;
  }
  return out;
}

MeshEdges meshEdges(const Primitive& p) {
  const size_t n = p.indices.size() / 3;
  MeshEdges out;
  out.open.assign(n, 0);
  out.opposite.assign(3 * n, kNoNeighbour);
  out.crease.assign(n, 0);
  if (n == 0) return out;
  // Corners by position (meshes repeat vertices for normals and UVs): each vertex gets the
  // smallest index among those at its position, from a sort rather than a map (a million-
  // triangle mesh: a few megabytes, not a hundred).
  const auto& v = p.vertices;
  std::vector<std::uint32_t> order(v.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
  const auto less = [&](std::uint32_t a, std::uint32_t b) {
    const glm::vec3 &x = v[a].position, &y = v[b].position;
    return x.x != y.x ? x.x < y.x : x.y != y.y ? x.y < y.y : x.z != y.z ? x.z < y.z : a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<std::uint32_t> corner(v.size());
  for (size_t i = 0; i < order.size(); ++i)
    corner[order[i]] = i > 0 && v[order[i]].position == v[order[i - 1]].position ? corner[order[i - 1]] : order[i];
  // Every edge of a triangle with area, as the pair of its corners beside where it is (3 t + k);
  // an edge is open when it appears once, and has a neighbour when it appears twice.
  const auto keyOf = [&](size_t t, int k) {
    std::uint64_t a = corner[p.indices[3 * t + k]], b = corner[p.indices[3 * t + (k + 1) % 3]];
    return a < b ? (a << 32) | b : (b << 32) | a;
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> edges;
  edges.reserve(3 * n);
  for (size_t t = 0; t < n; ++t) {
    const Shape s = shapeOf(p, 3 * t);
    if (!(s.altitude > 0)) continue;
    for (int k = 0; k < 3; ++k) edges.emplace_back(keyOf(t, k), static_cast<std::uint32_t>(3 * t + k));
  }
  std::sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i + 1;
    while (j < edges.size() && edges[j].first == edges[i].first) ++j;
    const std::uint32_t a = edges[i].second;
    if (j - i == 1) out.open[a / 3] |= static_cast<std::uint8_t>(1u << (a % 3));
    if (j - i == 2) {
      const std::uint32_t b = edges[i + 1].second;
      // The corner of each triangle that is not on the edge.
      out.opposite[a] = p.indices[3 * (b / 3) + (b % 3 + 2) % 3];
      out.opposite[b] = p.indices[3 * (a / 3) + (a % 3 + 2) % 3];
      const Shape sa = shapeOf(p, 3 * (a / 3)), sb = shapeOf(p, 3 * (b / 3));
      const glm::dvec3 na = glm::cross(sa.v[1] - sa.v[0], sa.v[2] - sa.v[0]);
      const glm::dvec3 nb = glm::cross(sb.v[1] - sb.v[0], sb.v[2] - sb.v[0]);
      if (std::abs(glm::dot(na, nb)) < creaseCosine() * glm::length(na) * glm::length(nb)) {
        out.crease[a / 3] |= static_cast<std::uint8_t>(1u << (a % 3));
        out.crease[b / 3] |= static_cast<std::uint8_t>(1u << (b % 3));
      }
    }
    i = j;
  }
  return out;
}

std::vector<std::uint8_t> openEdges(const Primitive& p) { return meshEdges(p).open; }

std::vector<StripLines> thinStrips(const Primitive& p, const std::vector<std::uint8_t>& capable) {
  const size_t n = p.indices.size() / 3;
  std::vector<StripLines> out(n);
  // Thin triangles by their edges' positions, to find the one across each shared edge.
  std::unordered_map<EdgeKey, std::vector<std::uint32_t>, EdgeHash> around;
  const auto position = [&](size_t t, int k) { return p.vertices[p.indices[3 * t + static_cast<size_t>(k)]].position; };
  const auto keyOf = [&](size_t t, int k) { return edgeKey(position(t, k), position(t, (k + 1) % 3)); };
  std::vector<glm::dvec3> normal(n, glm::dvec3(0.0));
  for (size_t t = 0; t < n; ++t) {
    if (!capable[t]) continue;
    const glm::dvec3 v0(position(t, 0)), v1(position(t, 1)), v2(position(t, 2));
    const glm::dvec3 c = glm::cross(v1 - v0, v2 - v0);
    if (!(glm::length(c) > 0)) continue;
    normal[t] = glm::normalize(c);
    for (int k = 0; k < 3; ++k) around[keyOf(t, k)].push_back(static_cast<std::uint32_t>(t));
  }
  // Across edge k of t into the same strip: one other thin triangle, coplanar (so neither an
  // open edge nor a crease).
  const auto across = [&](size_t t, int k) -> std::int64_t {
    const auto it = around.find(keyOf(t, k));
    if (it == around.end() || it->second.size() != 2) return -1;
    const std::uint32_t u = it->second[0] == t ? it->second[1] : it->second[0];
    if (std::abs(glm::dot(normal[t], normal[u])) < kCoplanar) return -1;
    return u;
  };
  constexpr size_t kMaxStrip = 1024;  // a larger coplanar thin patch keeps the old completion
  std::vector<std::int64_t> component(n, -1);
  std::vector<std::uint32_t> members;
  for (size_t seed = 0; seed < n; ++seed) {
    if (!capable[seed] || component[seed] >= 0 || !(glm::length(normal[seed]) > 0)) continue;
    members.assign(1, static_cast<std::uint32_t>(seed));
    component[seed] = static_cast<std::int64_t>(seed);
    for (size_t i = 0; i < members.size() && members.size() <= kMaxStrip; ++i)
      for (int k = 0; k < 3; ++k) {
        const std::int64_t u = across(members[i], k);
        if (u >= 0 && component[static_cast<size_t>(u)] < 0) {
          component[static_cast<size_t>(u)] = static_cast<std::int64_t>(seed);
          members.push_back(static_cast<std::uint32_t>(u));
        }
      }
    if (members.size() > kMaxStrip) continue;
    // The strip's boundary: its members' edges that lead nowhere in it.
    std::vector<std::pair<glm::dvec3, glm::dvec3>> boundary;
    for (std::uint32_t t : members)
      for (int k = 0; k < 3; ++k)
        if (across(t, k) < 0) boundary.emplace_back(glm::dvec3(position(t, k)), glm::dvec3(position(t, (k + 1) % 3)));
    for (std::uint32_t t : members) {
      const glm::dvec3 v0(position(t, 0)), v1(position(t, 1)), v2(position(t, 2));
      const glm::dvec3 centre = (v0 + v1 + v2) / 3.0;
      // Across the triangle: perpendicular to its longest edge, in its plane.
      glm::dvec3 longest = v1 - v0;
      for (const glm::dvec3 d : {v2 - v1, v0 - v2})
        if (glm::length(d) > glm::length(longest)) longest = d;
      const glm::dvec3 side = glm::normalize(glm::cross(normal[t], longest));
      double best[2] = {1e300, 1e300};
      int chosen[2] = {-1, -1};
      for (size_t e = 0; e < boundary.size(); ++e) {
        const glm::dvec3 a = boundary[e].first, d = boundary[e].second - a;
        const double length2 = glm::dot(d, d);
        if (!(length2 > 0)) continue;
        const double along = glm::dot(centre - a, d) / length2;
        if (along < -0.05 || along > 1.05) continue;  // not beside the triangle
        // Only edges that run along the strip (within about 25 degrees of its longest edge).
        if (std::abs(glm::dot(glm::normalize(d), glm::normalize(longest))) < 0.9) continue;
        const glm::dvec3 off = centre - a - d * along;
        const double s = glm::dot(off, side);
        const int which = s < 0 ? 0 : 1;
        if (std::abs(s) < best[which]) {
          best[which] = std::abs(s);
          chosen[which] = static_cast<int>(e);
        }
      }
      if (chosen[0] < 0 || chosen[1] < 0) continue;
      // Plane coordinates of a point in the triangle's plane.
      const glm::dvec3 e1 = v1 - v0, e2 = v2 - v0;
      const double g11 = glm::dot(e1, e1), g12 = glm::dot(e1, e2), g22 = glm::dot(e2, e2);
      const double det = g11 * g22 - g12 * g12;
      if (!(std::abs(det) > 0)) continue;
      const auto planar = [&](glm::dvec3 q) {
        const double r1 = glm::dot(q - v0, e1), r2 = glm::dot(q - v0, e2);
        return glm::dvec2((g22 * r1 - g12 * r2) / det, (g11 * r2 - g12 * r1) / det);
      };
      const auto line = [&](int e) {
        const glm::dvec2 s0 = planar(boundary[static_cast<size_t>(e)].first);
        const glm::dvec2 s1 = planar(boundary[static_cast<size_t>(e)].second);
        return glm::vec4(glm::dvec4(s0, s1));
      };
      out[t].a = line(chosen[0]);
      out[t].b = line(chosen[1]);
    }
  }
  return out;
}

bool sweptOnScreen(const glm::dvec2 w[3], const glm::dvec3 v[3]) {
  const double area2 = (w[1].x - w[0].x) * (w[2].y - w[0].y) - (w[2].x - w[0].x) * (w[1].y - w[0].y);
  const double height = std::max({w[0].y, w[1].y, w[2].y}) - std::min({w[0].y, w[1].y, w[2].y});
  const glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]), toward = v[0] + v[1] + v[2];
  const bool facing = std::abs(glm::dot(n, toward)) >= kFacing * glm::length(n) * glm::length(toward);
  return facing && height >= kThinLength && std::abs(area2) < kThinChord * height;
}

}  // namespace epivol
