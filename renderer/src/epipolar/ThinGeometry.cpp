#include "epipolar/ThinGeometry.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include <glm/glm.hpp>

namespace epivol {

namespace {
int binOf(double length) {
  const int b = static_cast<int>(std::floor(std::log2(length))) - NeedleHistogram::kLowest;
  return std::clamp(b, 0, NeedleHistogram::kBins - 1);
}
}  // namespace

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
EdgeKey edgeKey(glm::vec3 a, glm::vec3 b) {
  const bool swap = a.x != b.x ? a.x > b.x : a.y != b.y ? a.y > b.y : a.z > b.z;
  return swap ? EdgeKey{b, a} : EdgeKey{a, b};
}
}  // namespace

std::vector<std::uint8_t> thinCapable(const Primitive& p) {
  const size_t n = p.indices.size() / 3;
  std::vector<std::uint8_t> out(n, 0);
  std::vector<Shape> shapes(n);
  std::vector<glm::dvec3> normals(n, glm::dvec3(0));
  // The triangles around each edge of a needle-shaped triangle (only those are asked about).
  std::unordered_map<EdgeKey, std::vector<std::uint32_t>, EdgeHash> around;
  for (size_t t = 0; t < n; ++t) {
    shapes[t] = shapeOf(p, 3 * t);
    const Shape& s = shapes[t];
    if (s.altitude > 0) normals[t] = glm::normalize(glm::cross(s.v[1] - s.v[0], s.v[2] - s.v[0]));
    if (needleShaped(s))
      for (int k = 0; k < 3; ++k) around[edgeKey(glm::vec3(s.v[k]), glm::vec3(s.v[(k + 1) % 3]))];
  }
  if (around.empty()) return out;
  for (size_t t = 0; t < n; ++t) {
    if (!(shapes[t].altitude > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      auto it = around.find(edgeKey(glm::vec3(shapes[t].v[k]), glm::vec3(shapes[t].v[(k + 1) % 3])));
      if (it != around.end()) it->second.push_back(static_cast<std::uint32_t>(t));
    }
  }
  const double crease = std::cos(kCreaseDegrees * 3.14159265358979323846 / 180.0);
  for (size_t t = 0; t < n; ++t) {
    const Shape& s = shapes[t];
    if (!needleShaped(s)) continue;
    int shortest = 0;  // its two long edges are the other two
    double len[3];
    for (int k = 0; k < 3; ++k) {
      len[k] = glm::length(s.v[(k + 1) % 3] - s.v[k]);
      if (len[k] < len[shortest]) shortest = k;
    }
    for (int k = 0; k < 3 && !out[t]; ++k) {
      if (k == shortest) continue;
      // Open when no other triangle has the edge; a crease when every other one turns away by
      // more than kCreaseDegrees (either winding: double-sided geometry may face either way).
      bool smooth = false;
      for (std::uint32_t u : around.at(edgeKey(glm::vec3(s.v[k]), glm::vec3(s.v[(k + 1) % 3]))))
        if (u != t && std::abs(glm::dot(normals[u], normals[t])) >= crease) smooth = true;
      if (!smooth) out[t] = 1;
    }
  }
  return out;
}

NeedleHistogram NeedleHistogram::of(const Primitive& p, const std::vector<std::uint8_t>& capable) {
  NeedleHistogram h;
  for (size_t i = 0; i + 2 < p.indices.size(); i += 3) {
    if (!capable.at(i / 3)) continue;  // capable triangles are needle-shaped
    const Shape shape = shapeOf(p, i);
    const double longest = shape.longest, altitude = shape.altitude;
    ++h.counts_[static_cast<size_t>(binOf(altitude) * kBins + binOf(longest))];
    ++h.needles_;
  }
  return h;
}

std::uint64_t NeedleHistogram::thinWithin(double kLow, double kHigh) const {
  if (!(kHigh > 0) || needles_ == 0) return 0;
  std::uint64_t n = 0;
  for (int a = 0; a < kBins; ++a)
    for (int l = 0; l < kBins; ++l) {
      const std::uint32_t c = counts_[static_cast<size_t>(a * kBins + l)];
      if (c == 0) continue;
      // Within the bins: a >= 2^(a + lowest), L < 2^(l + lowest + 1). Thin at k when
      // 2 / L <= k < 1 / a, for some k in [kLow, kHigh].
      const double aLow = a == 0 ? 0.0 : std::ldexp(1.0, a + kLowest);
      const double lHigh = l == kBins - 1 ? 1e300 : std::ldexp(1.0, l + kLowest + 1);
      const double from = std::max(2.0 / lHigh, kLow);
      const double to = aLow > 0 ? std::min(1.0 / aLow, kHigh) : kHigh;
      if (from <= to) n += c;
    }
  return n;
}

}  // namespace epivol
