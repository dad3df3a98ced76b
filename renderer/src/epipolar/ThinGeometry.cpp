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

bool sweptOnScreen(const glm::dvec2 w[3], const glm::dvec3 v[3]) {
  const double area2 = (w[1].x - w[0].x) * (w[2].y - w[0].y) - (w[2].x - w[0].x) * (w[1].y - w[0].y);
  const double height = std::max({w[0].y, w[1].y, w[2].y}) - std::min({w[0].y, w[1].y, w[2].y});
  const glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]), toward = v[0] + v[1] + v[2];
  const bool facing = std::abs(glm::dot(n, toward)) >= kFacing * glm::length(n) * glm::length(toward);
  return facing && height >= kThinLength && std::abs(area2) < kThinChord * height;
}

}  // namespace epivol
