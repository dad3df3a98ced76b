#pragma once
// Small scenes built in code for GL tests: their geometry is known exactly, so a test can
// predict where each piece must land in every view.
#include <algorithm>
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

#include "epivol/CameraRail.h"
#include "epivol/Image.h"
#include "epivol/Scene.h"

namespace epivol::test {

// An axis-aligned quad facing +z (towards a camera on the +z side), centred at `center`,
// as its own primitive and instance (the instance carries the translation, in double).
inline void addQuad(SceneData& s, const glm::dvec3& center, double halfW, double halfH,
                    int material = 0) {
  Primitive p;
  const float w = static_cast<float>(halfW), h = static_cast<float>(halfH);
  p.vertices = {{{-w, -h, 0}, {0, 0, 1}, {0, 0}},
                {{w, -h, 0}, {0, 0, 1}, {1, 0}},
                {{w, h, 0}, {0, 0, 1}, {1, 1}},
                {{-w, h, 0}, {0, 0, 1}, {0, 1}}};
  p.indices = {0, 1, 2, 0, 2, 3};
  p.material = material;
  p.boundsMin = {-w, -h, 0};
  p.boundsMax = {w, h, 0};
  s.primitives.push_back(std::move(p));
  Instance inst;
  inst.primitive = static_cast<int>(s.primitives.size()) - 1;
  inst.world = glm::translate(glm::dmat4(1.0), center);
  s.instances.push_back(inst);
}

// An axis-aligned box (outward normals, CCW from outside).
inline void addBox(SceneData& s, const glm::dvec3& center, const glm::dvec3& half, int material = 0) {
  Primitive p;
  const glm::vec3 h(half);
  const glm::vec3 n[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (const auto& nn : n) {
    const glm::vec3 a = std::abs(nn.y) > 0.5f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
    const glm::vec3 u = glm::cross(a, nn), v = glm::cross(nn, u);
    const auto base = static_cast<std::uint32_t>(p.vertices.size());
    const glm::vec2 uvs[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) p.vertices.push_back({(nn + su[k] * u + sv[k] * v) * h, nn, uvs[k]});
    p.indices.insert(p.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  p.material = material;
  p.boundsMin = -h;
  p.boundsMax = h;
  s.primitives.push_back(std::move(p));
  Instance inst;
  inst.primitive = static_cast<int>(s.primitives.size()) - 1;
  inst.world = glm::translate(glm::dmat4(1.0), center);
  s.instances.push_back(inst);
}

// A rail for a test scene: `views` cameras around `center` looking at `target`.
inline RailParams testRail(const glm::dvec3& center, const glm::dvec3& target, int views,
                           double baseline, double aspect, double nearPlane, double farPlane,
                           std::optional<double> focus = std::nullopt) {
  RailParams p;
  p.center = center;
  p.target = target;
  p.views = views;
  p.baseline = baseline;
  p.aspect = aspect;
  p.nearPlane = nearPlane;
  p.farPlane = farPlane;
  p.focus = focus;
  return p;
}

inline Material flatMaterial(const glm::vec3& colour);

// `views` views of 4:3 on the rail `epivol render` frames scene `s` with (its view hint).
inline CameraRail framedRail(const SceneData& s, int views) {
  return CameraRail(defaultRailFor(s.worldBounds(), views, 4.0 / 3.0, s.viewHint));
}

// The sub-pixel comb of the thin-geometry tests: 40 strips 0.016 wide (a quarter to half a pixel
// at 96x64 from (0, 0, 6)), 0.1 apart at five depths 0 .. 0.8, before a wall at z = -2.
inline SceneData subPixelComb() {
  SceneData s;
  s.name = "comb";
  s.materials.push_back(flatMaterial({0.9f, 0.9f, 0.9f}));
  s.materials.push_back(flatMaterial({0.9f, 0.3f, 0.1f}));
  addQuad(s, {0, 0, -2}, 4, 3, 0);
  for (int i = 0; i < 40; ++i) addQuad(s, {-2.0 + 0.1 * i, 0, 0.2 * (i % 5)}, 0.008, 1.5, 1);
  return s;
}

inline Material flatMaterial(const glm::vec3& colour) {
  Material m;
  m.baseColor = glm::vec4(colour, 1.0f);
  m.doubleSided = true;
  return m;
}

// Compares coverage (alpha > 0.5) against the axis-aligned pixel rectangle (lo, hi) a
// fronto-parallel quad projects to. Pixel centres closer than marginX / marginY to an edge are
// left out (there rasterisation may decide either way).
struct CoverageCheck {
  int inside = 0;  // centres inside the rectangle that were checked
  int wrong = 0;   // checked centres whose coverage disagrees with the rectangle
};
inline CoverageCheck checkCoverage(const ImageF& img, const glm::dvec3& lo, const glm::dvec3& hi,
                                   double marginX, double marginY) {
  CoverageCheck r;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const double cx = x + 0.5, cy = y + 0.5;
      if (std::min(std::abs(cx - lo.x), std::abs(cx - hi.x)) < marginX ||
          std::min(std::abs(cy - lo.y), std::abs(cy - hi.y)) < marginY)
        continue;
      const bool expect = cx > lo.x && cx < hi.x && cy > lo.y && cy < hi.y;
      r.inside += expect;
      r.wrong += expect != (img.pixel(x, y)[3] > 0.5f);
    }
  return r;
}

// Centroid of pixels whose alpha is above 0.5 (coverage), or (-1, -1) when none.
// Rows [y0, y1) only, when given.
inline glm::dvec2 coverageCentroid(const ImageF& img, int y0 = 0, int y1 = -1) {
  if (y1 < 0) y1 = img.height;
  double sx = 0, sy = 0, n = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.pixel(x, y)[3] > 0.5f) {
        sx += x + 0.5;
        sy += y + 0.5;
        n += 1;
      }
  return n > 0 ? glm::dvec2(sx / n, sy / n) : glm::dvec2(-1);
}

}  // namespace epivol::test
