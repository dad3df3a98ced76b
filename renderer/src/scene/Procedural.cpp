// Procedural scenes that need no files. Every surface is a parametric patch whose grid is split
// 2^detail times in each direction, so one detail level multiplies the triangle count by exactly
// 4, the way the thesis scaled Sponza by subdivision. Nothing here is random: textures and
// geometry come from integer hashes and fixed numbers, so a scene is the same on every run.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "epivol/Error.h"
#include "epivol/Scene.h"

namespace epivol {
namespace {

constexpr int kMaxDetail = 4;
constexpr float kPi = std::numbers::pi_v<float>;

// --- textures ---------------------------------------------------------------------------------

std::uint32_t hash(std::uint32_t x, std::uint32_t y, std::uint32_t seed) {
  std::uint32_t h = x * 0x9E3779B1u ^ y * 0x85EBCA77u ^ seed * 0xC2B2AE3Du;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  h *= 0x297A2D39u;
  h ^= h >> 15;
  return h;
}

float hash01(std::uint32_t x, std::uint32_t y, std::uint32_t seed) {
  return float(hash(x, y, seed) >> 8) * (1.0f / 16777216.0f);
}

// Value noise on a lattice that repeats every `period` cells, so textures tile seamlessly.
float noise(float x, float y, int period, std::uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int ix = int(fx), iy = int(fy);
  auto lattice = [&](int i, int j) {
    return hash01(std::uint32_t((i % period + period) % period),
                  std::uint32_t((j % period + period) % period), seed);
  };
  auto smooth = [](float t) { return t * t * (3.0f - 2.0f * t); };
  const float tx = smooth(x - fx), ty = smooth(y - fy);
  const float a = lattice(ix, iy) + (lattice(ix + 1, iy) - lattice(ix, iy)) * tx;
  const float b = lattice(ix, iy + 1) + (lattice(ix + 1, iy + 1) - lattice(ix, iy + 1)) * tx;
  return a + (b - a) * ty;
}

// Three octaves of noise in [0, 1] over a texture of `size` pixels with `cells` base cells.
float fbm(int px, int py, int size, int cells, std::uint32_t seed) {
  float sum = 0.0f, weight = 0.5f;
  for (int octave = 0; octave < 3; ++octave, cells *= 2, weight *= 0.5f) {
    sum += weight * noise(float(px) * cells / size, float(py) * cells / size, cells, seed + octave);
  }
  return sum / 0.875f;
}

// Colours are chosen directly in sRGB, which is what textures store.
template <class Shade>
Texture makeTexture(const char* name, int size, Shade shade) {
  Texture t;
  t.name = name;
  t.width = t.height = size;
  t.rgba.resize(std::size_t(size) * size * 4);
  std::uint8_t* out = t.rgba.data();
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const glm::vec3 c = glm::clamp(shade(x, y), 0.0f, 1.0f);
      for (int i = 0; i < 3; ++i) *out++ = std::uint8_t(std::lround(c[i] * 255.0f));
      *out++ = 255;
    }
  }
  return t;
}

// 2 x 2 checker of cream and terracotta marble tiles with grout lines.
Texture floorTiles() {
  constexpr int kSize = 256, kTile = 128, kGrout = 3;
  return makeTexture("tiles", kSize, [](int x, int y) {
    if (x % kTile < kGrout || y % kTile < kGrout) return glm::vec3(0.45f, 0.43f, 0.40f);
    const bool dark = (x / kTile + y / kTile) % 2 == 1;
    const glm::vec3 base = dark ? glm::vec3(0.55f, 0.26f, 0.19f) : glm::vec3(0.87f, 0.83f, 0.75f);
    const float veins = std::abs(std::sin((x * 0.02f + fbm(x, y, kSize, 4, 11) * 6.0f) * kPi));
    return base * (0.86f + 0.14f * veins);
  });
}

// Running-bond bricks, each with its own shade, in mortar.
Texture bricks() {
  constexpr int kSize = 256, kW = 64, kH = 32, kMortar = 3;
  return makeTexture("bricks", kSize, [](int x, int y) {
    const int row = y / kH;
    const int bx = x + (row % 2) * (kW / 2);
    if (y % kH < kMortar || bx % kW < kMortar) {
      return glm::vec3(0.62f, 0.60f, 0.55f) * (0.9f + 0.1f * fbm(x, y, kSize, 16, 21));
    }
    const int brick = (bx / kW) % (kSize / kW);
    const float tone = 0.8f + 0.35f * hash01(std::uint32_t(brick), std::uint32_t(row), 23);
    return glm::vec3(0.60f, 0.32f, 0.23f) * tone * (0.88f + 0.12f * fbm(x, y, kSize, 32, 27));
  });
}

// Grey stripes that a curtain material's base colour tints, with a faint weave.
Texture stripes() {
  constexpr int kSize = 256, kBand = 32;
  return makeTexture("stripes", kSize, [](int x, int y) {
    const int inBand = x % kBand;
    float level = (x / kBand) % 2 ? 0.62f : 0.95f;
    if (inBand < 2 || inBand >= kBand - 2) level = 1.0f;
    const float weave = ((x + y) % 2) * 0.03f + 0.04f * fbm(x, y, kSize, 64, 31);
    return glm::vec3(level - weave);
  });
}

// Planks along v with wavy grain and dark gaps.
Texture wood() {
  constexpr int kSize = 256, kPlank = 64;
  return makeTexture("wood", kSize, [](int x, int y) {
    if (x % kPlank < 2) return glm::vec3(0.18f, 0.11f, 0.06f);
    const int plank = x / kPlank;
    const float grain =
        0.5f +
        0.5f * std::sin((x * 0.15f + fbm(x, y, kSize, 4, 41 + plank) * 9.0f + plank * 1.7f) * kPi);
    return glm::mix(glm::vec3(0.42f, 0.26f, 0.14f), glm::vec3(0.64f, 0.44f, 0.25f), grain);
  });
}

// --- geometry ---------------------------------------------------------------------------------

// One primitive per material; every primitive is placed once, at the identity.
class Builder {
 public:
  explicit Builder(std::string name, int detail) : split_(1 << detail) {
    scene_.name = std::move(name);
  }

  int material(Material m) {
    scene_.materials.push_back(std::move(m));
    scene_.primitives.emplace_back().material = int(scene_.materials.size()) - 1;
    return scene_.primitives.back().material;
  }

  int texture(Texture t) {
    scene_.textures.push_back(std::move(t));
    return int(scene_.textures.size()) - 1;
  }

  // Runs `shapes` (which calls patch()) twice: first only counting what each patch emits, then
  // emitting into storage reserved from those counts, so hundreds of megabytes of vertices are
  // written once instead of being copied as vectors grow.
  template <class Shapes>
  SceneData build(Shapes&& shapes) {
    counts_.assign(scene_.primitives.size(), {});
    counting_ = true;
    shapes();
    counting_ = false;
    for (std::size_t i = 0; i < counts_.size(); ++i) {
      scene_.primitives[i].vertices.reserve(counts_[i].vertices);
      scene_.primitives[i].indices.reserve(counts_[i].indices);
    }
    shapes();
    for (std::size_t i = 0; i < scene_.primitives.size(); ++i) {
      Primitive& p = scene_.primitives[i];
      if (p.vertices.empty()) continue;  // a material no shape used
      p.boundsMin = p.boundsMax = p.vertices.front().position;
      for (const Vertex& v : p.vertices) {
        p.boundsMin = glm::min(p.boundsMin, v.position);
        p.boundsMax = glm::max(p.boundsMax, v.position);
      }
      scene_.instances.push_back({int(i), glm::dmat4(1.0)});
    }
    return std::move(scene_);
  }

  // A grid of (nu x nv) x 4^detail quads from surface(u, v) -> Vertex over [0, 1]^2. The
  // winding is taken from the normals the surface gives (whichever way it is parametrized), so
  // every triangle is counter-clockwise seen from its front and back-face culling is right.
  template <class Surface>
  void patch(int mat, int nu, int nv, Surface&& surface) {
    nu *= split_;
    nv *= split_;
    if (counting_) {
      counts_[mat].vertices += std::size_t(nu + 1) * (nv + 1);
      counts_[mat].indices += std::size_t(nu) * nv * 6;
      return;
    }
    Primitive& prim = scene_.primitives[mat];
    const auto base = std::uint32_t(prim.vertices.size());
    for (int j = 0; j <= nv; ++j) {
      for (int i = 0; i <= nu; ++i) prim.vertices.push_back(surface(float(i) / nu, float(j) / nv));
    }
    const auto id = [&](int i, int j) { return base + std::uint32_t(j * (nu + 1) + i); };
    const auto pos = [&](int i, int j) { return prim.vertices[id(i, j)].position; };
    double facing = 0.0;
    for (int j = 0; j < nv; ++j) {
      for (int i = 0; i < nu; ++i) {
        const glm::vec3 n = glm::cross(pos(i + 1, j) - pos(i, j), pos(i, j + 1) - pos(i, j));
        facing +=
            glm::dot(n, prim.vertices[id(i, j)].normal + prim.vertices[id(i + 1, j + 1)].normal);
      }
    }
    const bool flip = facing < 0.0;
    const std::size_t first = prim.indices.size();
    prim.indices.resize(first + std::size_t(nu) * nv * 6);
    std::uint32_t* out = prim.indices.data() + first;
    for (int j = 0; j < nv; ++j) {
      for (int i = 0; i < nu; ++i) {
        const std::uint32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
        const std::array<std::uint32_t, 6> quad =
            flip ? std::array{a, c, b, a, d, c} : std::array{a, b, c, a, c, d};
        out = std::copy(quad.begin(), quad.end(), out);
      }
    }
  }

 private:
  struct Counts {
    std::size_t vertices = 0, indices = 0;
  };
  int split_;
  SceneData scene_;
  bool counting_ = false;
  std::vector<Counts> counts_;
};

float cubed(float x) { return x * x * x; }

int segments(float length, float perMetre) {
  return std::max(1, int(std::lround(length * perMetre)));
}

// A parallelogram from `corner` along edges eu and ev, facing `normal`. Texture coordinates are
// the position projected on the edge directions, in units of `tile`, so neighbouring faces of a
// material continue the same texture; v runs down because image rows do.
void quad(Builder& b, int mat, glm::vec3 corner, glm::vec3 eu, glm::vec3 ev, glm::vec3 normal,
          float perMetre, float tile) {
  const glm::vec3 du = glm::normalize(eu), dv = glm::normalize(ev);
  b.patch(mat, segments(glm::length(eu), perMetre), segments(glm::length(ev), perMetre),
          [&](float u, float v) {
            const glm::vec3 p = corner + eu * u + ev * v;
            return Vertex{p, normal, glm::vec2(glm::dot(p, du), -glm::dot(p, dv)) / tile};
          });
}

void box(Builder& b, int mat, glm::vec3 lo, glm::vec3 hi, float perMetre, float tile) {
  const glm::vec3 s = hi - lo;
  const glm::vec3 x(s.x, 0, 0), y(0, s.y, 0), z(0, 0, s.z);
  quad(b, mat, lo, y, z, {-1, 0, 0}, perMetre, tile);
  quad(b, mat, lo + x, y, z, {1, 0, 0}, perMetre, tile);
  quad(b, mat, lo, x, z, {0, -1, 0}, perMetre, tile);
  quad(b, mat, lo + y, x, z, {0, 1, 0}, perMetre, tile);
  quad(b, mat, lo, x, y, {0, 0, -1}, perMetre, tile);
  quad(b, mat, lo + z, x, y, {0, 0, 1}, perMetre, tile);
}

// A surface of revolution about the vertical axis through `centre`. profile(t) gives (radius,
// height) for t in [0, 1] and must run counter-clockwise around the solid's cross-section in the
// (radius, height) half-plane (outward along the bottom, up the side, inward along the top):
// then (h' cos phi, -r', h' sin phi) is the outward normal.
template <class Profile>
void lathe(Builder& b, int mat, glm::vec3 centre, int around, int along, Profile profile,
           glm::vec2 uvRepeat = {1, 1}) {
  constexpr float kH = 1e-3f;
  b.patch(mat, around, along, [&](float u, float v) {
    const float phi = 2.0f * kPi * u;
    // sin(pi) is not exactly 0 in float: a slightly negative radius would turn the slivers at
    // a pole inside out, so the radius is clamped there.
    glm::vec2 p = profile(v);
    p.x = std::max(p.x, 0.0f);
    const float t0 = std::max(v - kH, 0.0f), t1 = std::min(v + kH, 1.0f);
    const glm::vec2 d = profile(t1) - profile(t0);
    const glm::vec3 radial(std::cos(phi), 0.0f, std::sin(phi));
    const glm::vec3 n = glm::normalize(glm::vec3(d.y * radial.x, -d.x, d.y * radial.z));
    return Vertex{centre + glm::vec3(p.x * radial.x, p.y, p.x * radial.z), n,
                  glm::vec2(u, 1.0f - v) * uvRepeat};
  });
}

void sphere(Builder& b, int mat, glm::vec3 centre, float r) {
  lathe(b, mat, centre, 24, 12,
        [r](float t) { return glm::vec2(r * std::sin(kPi * t), -r * std::cos(kPi * t)); });
}

void torus(Builder& b, int mat, glm::vec3 centre, float ringRadius, float tubeRadius) {
  lathe(b, mat, centre, 24, 12, [=](float t) {
    const float a = 2.0f * kPi * t - 0.5f * kPi;
    return glm::vec2(ringRadius + tubeRadius * std::cos(a), tubeRadius * std::sin(a));
  });
}

// An urn: a flat foot, a round belly and a closed lip, standing on `base`.
void vase(Builder& b, int mat, glm::vec3 base, float height) {
  const float foot = 0.18f * height, lip = 0.10f * height;
  auto radius = [=](float t) {  // t along the height
    return foot + (lip - foot) * t +
           0.14f * height * std::pow(std::max(std::sin(kPi * t), 0.0f), 1.5f);
  };
  lathe(b, mat, base, 24, 2, [=](float t) { return glm::vec2(foot * t, 0.0f); });
  lathe(b, mat, base, 24, 12, [=](float t) { return glm::vec2(radius(t), height * t); });
  lathe(b, mat, base, 24, 2, [=](float t) { return glm::vec2(lip * (1.0f - t), height); });
}

// A horizontal frame for a row of columns: `along` the row, `across` towards the atrium's
// interior, y up.
struct Frame {
  glm::vec3 origin, along, across;
  glm::vec3 at(float s, float y, float t) const {
    return origin + along * s + glm::vec3(0, y, 0) + across * t;
  }
  glm::vec3 dir(float s, float y, float t) const {
    return along * s + glm::vec3(0, y, 0) + across * t;
  }
};

struct Storey {
  float floor;   // column base
  float spring;  // top of the abacus, where the arches spring
  float top;     // top of the arcade beam
};

constexpr float kAbacus = 0.8f;     // capital and plinth width
constexpr float kShaft = 0.28f;     // column shaft radius at the foot
constexpr float kStoneTile = 2.0f;  // metres per texture repeat

// Plinth, moulded base, slightly tapering shaft, flaring capital and square abacus.
void column(Builder& b, int mat, glm::vec3 foot, float height) {
  const float h = kAbacus / 2;
  box(b, mat, foot + glm::vec3(-h, 0, -h), foot + glm::vec3(h, 0.25f, h), 1.0f, kStoneTile);
  lathe(b, mat, foot + glm::vec3(0, 0.25f, 0), 12, 3, [](float t) {
    return glm::vec2(kShaft + 0.08f * (1 - t) + 0.04f * std::sin(kPi * t), 0.2f * t);
  });
  const float shaftTop = height - 0.55f, topRadius = kShaft * 0.9f;
  lathe(b, mat, foot + glm::vec3(0, 0.45f, 0), 12, 2, [=](float t) {
    return glm::vec2(kShaft + (topRadius - kShaft) * t, (shaftTop - 0.45f) * t);
  });
  lathe(b, mat, foot + glm::vec3(0, shaftTop, 0), 12, 3,
        [=](float t) { return glm::vec2(topRadius + (0.38f - topRadius) * t * t, 0.4f * t); });
  box(b, mat, foot + glm::vec3(-h, height - 0.15f, -h), foot + glm::vec3(h, height, h), 1.0f,
      kStoneTile);
}

// The beam over a row of columns (centres at s = 0, pitch, ..., bays * pitch) with a round arch
// through each bay. Its underside over each column is not built: it rests on the abacus.
void arcade(Builder& b, int mat, const Frame& f, int bays, float pitch, const Storey& st) {
  const float r = (pitch - kAbacus) / 2, half = pitch / 2, w = kAbacus / 2;
  const float height = st.top - st.spring;
  const float corner = std::atan2(height, half);
  const float length = bays * pitch;
  // Each bay face runs from the arch's semicircle out to the bay's rectangle along rays from the
  // arch centre, in three pieces so the rectangle's top corners are vertices.
  const std::array<std::array<float, 2>, 3> pieces{
      {{0, corner}, {corner, kPi - corner}, {kPi - corner, kPi}}};
  const std::array<int, 3> pieceSegments{3, 6, 3};
  for (int bay = 0; bay < bays; ++bay) {
    const float cs = (bay + 0.5f) * pitch;
    for (float side : {-1.0f, 1.0f}) {
      for (int k = 0; k < 3; ++k) {
        b.patch(mat, pieceSegments[k], 2, [&](float u, float v) {
          const float a = pieces[k][0] + (pieces[k][1] - pieces[k][0]) * u;
          const glm::vec2 d(std::cos(a), std::sin(a));
          const float reach = std::min(std::abs(d.x) > 1e-6f ? half / std::abs(d.x) : 1e9f,
                                       d.y > 1e-6f ? height / d.y : 1e9f);
          const glm::vec2 p = d * (r + (reach - r) * v);
          return Vertex{f.at(cs + p.x, st.spring + p.y, side * w), f.dir(0, 0, side),
                        glm::vec2(cs + p.x, -(st.spring + p.y)) / kStoneTile};
        });
      }
    }
    b.patch(mat, 12, 1, [&](float u, float v) {  // intrados: faces the arch's axis
      const float a = kPi * u;
      const glm::vec2 d(std::cos(a), std::sin(a));
      return Vertex{f.at(cs + r * d.x, st.spring + r * d.y, w * (2 * v - 1)), f.dir(-d.x, -d.y, 0),
                    glm::vec2(a * r, v * kAbacus) / kStoneTile};
    });
  }
  const glm::vec3 up(0, height, 0);
  for (float side : {-1.0f, 1.0f}) {
    const glm::vec3 n = f.dir(0, 0, side);
    quad(b, mat, f.at(-w, st.spring, side * w), f.dir(w, 0, 0), up, n, 1.0f, kStoneTile);
    quad(b, mat, f.at(length, st.spring, side * w), f.dir(w, 0, 0), up, n, 1.0f, kStoneTile);
    quad(b, mat, f.at(side < 0 ? -w : length + w, st.spring, -w), f.dir(0, 0, kAbacus), up,
         f.dir(side, 0, 0), 1.0f, kStoneTile);
  }
  quad(b, mat, f.at(-w, st.top, -w), f.dir(length + kAbacus, 0, 0), f.dir(0, 0, kAbacus), {0, 1, 0},
       1.0f, kStoneTile);
}

// Rails and turned balusters between two columns, standing on the gallery floor.
void balustrade(Builder& b, int mat, const Frame& f, float s0, float s1, float floorY) {
  const float depth = 0.15f;
  for (float y : {floorY, floorY + 0.85f}) {
    const glm::vec3 p0 = f.at(s0, y, -depth), p1 = f.at(s1, y + 0.12f, depth);
    box(b, mat, glm::min(p0, p1), glm::max(p0, p1), 2.0f, kStoneTile);
  }
  constexpr int kBalusters = 5;
  for (int i = 0; i < kBalusters; ++i) {
    const float s = s0 + (s1 - s0) * (i + 0.5f) / kBalusters;
    lathe(b, mat, f.at(s, floorY + 0.12f, 0), 8, 4, [](float t) {
      return glm::vec2(0.04f + 0.045f * cubed(std::sin(kPi * (0.15f + 0.7f * t))), 0.73f * t);
    });
  }
}

// A sheet hanging in the arcade plane between two columns, rippling more towards its hem.
void curtain(Builder& b, int mat, const Frame& f, float s0, float s1, float y0, float y1,
             float phase) {
  const float width = s1 - s0, height = y1 - y0;
  b.patch(mat, 16, 16, [&](float u, float v) {
    const float s = s0 + width * u, y = y1 - height * v;
    const float amplitude = 0.05f + 0.08f * v;  // v = (y1 - y) / height
    const float k = 2.0f * kPi * 2.0f / width;  // two folds across
    const float arg = k * (s - s0) + phase + 0.6f * v;
    const float wave = std::sin(arg);
    const float dWaveDs = amplitude * k * std::cos(arg);
    const float dWaveDy = -(0.08f * wave + amplitude * 0.6f * std::cos(arg)) / height;
    const glm::vec3 n = glm::normalize(f.dir(-dWaveDs, -dWaveDy, 1.0f));
    return Vertex{f.at(s, y, amplitude * wave), n, glm::vec2(u * 2.0f, v)};
  });
}

Material makeMaterial(const char* name, glm::vec3 color, glm::vec3 specular, float exponent,
                      int texture = -1) {
  Material m;
  m.name = name;
  m.baseColor = glm::vec4(color, 1.0f);
  m.baseColorTexture = texture;
  m.specularColor = specular;
  m.specularExponent = exponent;
  return m;
}

// An open courtyard in the spirit of Sponza: 30 x 14 x 12 units centred on x, floor at y = 0,
// open to the sky and towards +z. A two-storey arcade of columns and round arches runs along the
// back and side walls three metres in front of them, carrying a gallery floor (with a
// balustrade) and a roof; curtains hang in some ground-floor arches, objects stand in the court.
SceneData atriumGeometry(int detail) {
  Builder b("atrium", detail);
  const int tiles = b.texture(floorTiles()), brick = b.texture(bricks()),
            cloth = b.texture(stripes()), planks = b.texture(wood());
  const int floorMat =
      b.material(makeMaterial("floor_tiles", {1, 1, 1}, glm::vec3(0.25f), 96, tiles));
  const int wallMat = b.material(makeMaterial("brick", {1, 1, 1}, glm::vec3(0.03f), 8, brick));
  const int stone = b.material(makeMaterial("stone", {0.78f, 0.74f, 0.66f}, glm::vec3(0.04f), 16));
  const int marble =
      b.material(makeMaterial("marble", {0.92f, 0.91f, 0.88f}, glm::vec3(0.35f), 128));
  std::array<int, 3> curtains{};
  const std::array<glm::vec3, 3> curtainColors{
      {{0.75f, 0.12f, 0.10f}, {0.15f, 0.50f, 0.20f}, {0.12f, 0.25f, 0.70f}}};
  for (int i = 0; i < 3; ++i) {
    Material m = makeMaterial("curtain", curtainColors[i], glm::vec3(0.02f), 4, cloth);
    m.name += std::to_string(i);
    m.doubleSided = true;  // a single sheet, seen from both sides
    curtains[i] = b.material(m);
  }
  // Metals reflect in their own colour and have little diffuse; glazes are glossy dielectrics.
  const int gold =
      b.material(makeMaterial("gold", {0.30f, 0.22f, 0.08f}, {0.95f, 0.75f, 0.35f}, 512));
  const int ceramic =
      b.material(makeMaterial("ceramic", {0.10f, 0.25f, 0.55f}, glm::vec3(0.6f), 1024));
  const int woodMat = b.material(makeMaterial("wood", {1, 1, 1}, glm::vec3(0.05f), 24, planks));
  const int plastic =
      b.material(makeMaterial("plastic", {0.80f, 0.10f, 0.10f}, glm::vec3(0.5f), 256));

  return b.build([&] {
    constexpr float kHalfWidth = 15, kBack = -6, kFront = 6, kHeight = 14, kWall = 0.5f;
    constexpr float kGallery = 3;  // gallery depth, wall to column centres
    constexpr float kInnerX = kHalfWidth - kWall, kInnerZ = kBack + kWall;
    quad(b, floorMat, {-kHalfWidth, 0, kBack}, {0, 0, kFront - kBack}, {2 * kHalfWidth, 0, 0},
         {0, 1, 0}, 1.0f, 2.0f);
    box(b, wallMat, {-kHalfWidth, 0, kBack}, {kHalfWidth, kHeight, kInnerZ}, 1.0f, 2.0f);
    box(b, wallMat, {-kHalfWidth, 0, kInnerZ}, {-kInnerX, kHeight, kFront}, 1.0f, 2.0f);
    box(b, wallMat, {kInnerX, 0, kInnerZ}, {kHalfWidth, kHeight, kFront}, 1.0f, 2.0f);

    const float rowX = kInnerX - kGallery, rowZ = kInnerZ + kGallery;
    const float pitch = 2 * rowX / 6;
    const Frame back{{-rowX, 0, rowZ}, {1, 0, 0}, {0, 0, 1}};
    const Frame left{{-rowX, 0, rowZ}, {0, 0, 1}, {1, 0, 0}};
    const Frame right{{rowX, 0, rowZ}, {0, 0, 1}, {-1, 0, 0}};
    const std::array<Storey, 2> storeys{{{0.0f, 4.0f, 6.0f}, {6.4f, 9.8f, 11.8f}}};
    constexpr float kSlab = 0.4f;
    for (const Storey& st : storeys) {
      for (int k = 0; k <= 6; ++k) {
        column(b, stone, back.at(k * pitch, st.floor, 0), st.spring - st.floor);
      }
      for (const Frame* side : {&left, &right}) {
        for (int k = 1; k <= 2; ++k) {
          column(b, stone, side->at(k * pitch, st.floor, 0), st.spring - st.floor);
        }
      }
      arcade(b, stone, back, 6, pitch, st);
      arcade(b, stone, left, 2, pitch, st);
      arcade(b, stone, right, 2, pitch, st);
      // The floor above this storey's arcade, U-shaped along the walls.
      const float edge = kAbacus / 2;
      box(b, stone, {-kInnerX, st.top, kInnerZ}, {kInnerX, st.top + kSlab, rowZ + edge}, 1.0f,
          kStoneTile);
      box(b, stone, {-kInnerX, st.top, rowZ + edge}, {-rowX + edge, st.top + kSlab, kFront}, 1.0f,
          kStoneTile);
      box(b, stone, {rowX - edge, st.top, rowZ + edge}, {kInnerX, st.top + kSlab, kFront}, 1.0f,
          kStoneTile);
    }
    const float clear = kAbacus / 2 + 0.05f;
    const float galleryFloor = storeys[1].floor;
    for (int k = 0; k < 6; ++k) {
      balustrade(b, marble, back, k * pitch + clear, (k + 1) * pitch - clear, galleryFloor);
    }
    for (const Frame* side : {&left, &right}) {
      for (int k = 0; k < 2; ++k) {
        balustrade(b, marble, *side, k * pitch + clear, (k + 1) * pitch - clear, galleryFloor);
      }
    }

    const float hang = storeys[0].spring - 0.1f;
    const auto curtainIn = [&](const Frame& f, int bay, int color, float phase) {
      curtain(b, curtains[color], f, bay * pitch + clear, (bay + 1) * pitch - clear, 0.3f, hang,
              phase);
    };
    curtainIn(back, 0, 0, 0.0f);
    curtainIn(back, 2, 1, 1.3f);
    curtainIn(back, 3, 2, 2.1f);
    curtainIn(back, 5, 0, 0.7f);
    curtainIn(left, 1, 1, 0.4f);
    curtainIn(right, 1, 2, 1.9f);

    vase(b, ceramic, {0, 0, 0.5f}, 1.6f);
    sphere(b, gold, {-4.5f, 0.7f, 1.0f}, 0.7f);
    sphere(b, gold, {4.0f, 0.5f, 2.8f}, 0.5f);
    torus(b, plastic, {2.2f, 0.22f, 0.8f}, 0.6f, 0.22f);
    box(b, woodMat, {-7.5f, 0, 2.0f}, {-6.5f, 1.0f, 3.0f}, 2.0f, 1.0f);
    box(b, woodMat, {-6.3f, 0, 3.2f}, {-5.6f, 0.7f, 3.9f}, 2.0f, 1.0f);
    box(b, woodMat, {-7.3f, 1.0f, 2.2f}, {-6.7f, 1.6f, 2.8f}, 2.0f, 1.0f);
  });
}

// The default view: from just outside the open front, at gallery height, looking at the middle
// of the back wall, so a portrait view shows both storeys and the court rather than the outside.
SceneData atrium(int detail) {
  SceneData s = atriumGeometry(detail);
  s.viewHint = ViewHint{{0.0, 6.0, 14.0}, {0.0, 5.5, -6.0}};
  return s;
}

// A unit cube centred on the origin, one colour per face (+x red, -x cyan, +y green, -y magenta,
// +z blue, -z yellow), each face a 2^detail x 2^detail grid.
SceneData cube(int detail) {
  Builder b("cube", detail);
  const std::array<glm::vec3, 6> normals{
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}};
  const std::array<glm::vec3, 6> colors{
      {{1, 0, 0}, {0, 1, 1}, {0, 1, 0}, {1, 0, 1}, {0, 0, 1}, {1, 1, 0}}};
  const std::array<const char*, 6> names{"+x", "-x", "+y", "-y", "+z", "-z"};
  for (int i = 0; i < 6; ++i) b.material(makeMaterial(names[i], colors[i], glm::vec3(0.04f), 32));
  return b.build([&] {
    for (int mat = 0; mat < 6; ++mat) {
      const glm::vec3 n = normals[mat];
      // Two edges spanning the face: any axis but the normal's, then the remaining one.
      const glm::vec3 eu = std::abs(n.x) > 0 ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
      const glm::vec3 ev = glm::cross(n, eu);
      b.patch(mat, 1, 1, [&](float u, float v) {
        return Vertex{0.5f * n + (u - 0.5f) * eu + (v - 0.5f) * ev, n, glm::vec2(u, 1.0f - v)};
      });
    }
  });
}

// The room of the thin-occluder scenes: a brick wall 20 cm thick whose face is at z = `wallZ`,
// 8 m wide and 4 m high, and a tiled floor from it to z = 2.
struct BrickRoom {
  int wall = 0, floor = 0;
  void build(Builder& b, float wallZ) const {
    box(b, wall, {-4.0f, 0.0f, wallZ - 0.2f}, {4.0f, 4.0f, wallZ}, 4, 2);
    box(b, floor, {-4.0f, -0.1f, wallZ}, {4.0f, 0.0f, 2.0f}, 4, 2);
  }
};
BrickRoom brickRoom(Builder& b) {
  const int brick = b.texture(bricks()), tiles = b.texture(floorTiles());
  BrickRoom r;
  r.wall = b.material(makeMaterial("wall", glm::vec3(1.0f), glm::vec3(0.02f), 16, brick));
  r.floor = b.material(makeMaterial("floor", glm::vec3(1.0f), glm::vec3(0.02f), 16, tiles));
  return r;
}

// Thin interleaved occluders in front of a textured wall, the case where two source cameras are
// not enough (issue 9): a fence of pickets 4 cm wide every 15 cm, 2 m in front of horizontal
// slats 6 cm high every 25 cm, 1.5 m in front of a brick wall; a tiled floor. Nothing moves with
// detail but the segmentation.
SceneData pickets(int detail) {
  Builder b("pickets", detail);
  const BrickRoom room = brickRoom(b);
  const int wood = b.material(makeMaterial("pickets", {0.85f, 0.8f, 0.7f}, glm::vec3(0.04f), 32));
  const int slat = b.material(makeMaterial("slats", {0.35f, 0.45f, 0.6f}, glm::vec3(0.04f), 32));
  SceneData s = b.build([&] {
    room.build(b, -3.5f);
    for (int j = 0; j < 12; ++j) {
      const float y = 0.3f + 0.25f * static_cast<float>(j);
      box(b, slat, {-3.5f, y, -2.0f}, {3.5f, y + 0.06f, -1.95f}, 4, 1);
    }
    for (int i = 0; i < 41; ++i) {
      const float x = -3.0f + 0.15f * static_cast<float>(i);
      box(b, wood, {x, 0.0f, 0.0f}, {x + 0.04f, 2.2f, 0.04f}, 4, 1);
    }
  });
  s.viewHint = ViewHint{{0.0, 1.4, 5.0}, {0.0, 1.4, -3.5}};
  return s;
}

// Strong highlights that move along the rail (thesis 3.5's test scenes were chosen for their
// specular materials): a row of glossy balls with dark diffuse colours and exponents 64 to 2048,
// two chrome spheres and a lacquered ring above them, and two tilted glossy panels turned so that
// their reflected light meets the default rail, in front of a matte backdrop, seen from a wide
// rail. The light is the renderer's (towards (0.35, 0.9, 0.45)).
SceneData highlights(int detail) {
  Builder b("highlights", detail);
  const int backdrop = b.material(makeMaterial("backdrop", glm::vec3(0.18f), glm::vec3(0.02f), 8));
  const std::array<float, 5> exponents{64, 192, 512, 1024, 2048};
  const std::array<glm::vec3, 5> colors{
      {{0.30f, 0.04f, 0.04f}, {0.04f, 0.22f, 0.06f}, {0.05f, 0.08f, 0.30f}, {0.25f, 0.20f, 0.04f}, {0.12f, 0.12f, 0.12f}}};
  std::array<int, 5> balls{};
  for (int i = 0; i < 5; ++i) {
    Material m = makeMaterial("ball", colors[i], glm::vec3(0.9f), exponents[i]);
    m.name += std::to_string(i);
    balls[i] = b.material(m);
  }
  const int chrome = b.material(makeMaterial("chrome", glm::vec3(0.06f), glm::vec3(1.0f), 768));
  const int lacquer = b.material(makeMaterial("lacquer", {0.35f, 0.05f, 0.20f}, glm::vec3(0.8f), 256));
  const int panel = b.material(makeMaterial("panel", {0.05f, 0.06f, 0.08f}, glm::vec3(0.9f), 1536));
  const glm::vec3 eye(0.0f, 1.8f, 6.0f);
  const glm::vec3 towardLight = glm::normalize(glm::vec3(0.35f, 0.9f, 0.45f));
  SceneData s = b.build([&] {
    box(b, backdrop, {-4.0f, 0.0f, -3.2f}, {4.0f, 3.5f, -3.0f}, 2, 1);
    box(b, backdrop, {-4.0f, -0.1f, -3.0f}, {4.0f, 0.0f, 2.0f}, 2, 1);
    for (int i = 0; i < 5; ++i)
      sphere(b, balls[i], {-1.6f + 0.8f * static_cast<float>(i), 0.36f, 0.3f}, 0.36f);
    sphere(b, chrome, {-1.2f, 1.5f, -1.4f}, 0.45f);
    sphere(b, chrome, {1.2f, 1.5f, -1.4f}, 0.45f);
    torus(b, lacquer, {0.0f, 1.5f, -1.0f}, 0.45f, 0.14f);
    // Each panel faces the half vector between the light and the rail's centre seen from its own
    // centre, so its highlight peaks at the middle views and sweeps across it along the rail.
    for (const glm::vec3 c : {glm::vec3(-2.6f, 1.9f, -2.2f), glm::vec3(2.6f, 1.9f, -2.2f)}) {
      const glm::vec3 n = glm::normalize(towardLight + glm::normalize(eye - c));
      const glm::vec3 eu = glm::normalize(glm::cross(glm::vec3(0, 1, 0), n)) * 1.4f;
      const glm::vec3 ev = glm::normalize(glm::cross(n, eu)) * 1.0f;
      quad(b, panel, c - 0.5f * eu - 0.5f * ev, eu, ev, n, 8.0f, 1.0f);
    }
  });
  // A rail of 2 at 7.2 from the target (a 16 degree cone; light-field displays span 35-50): the
  // default tenth of the distance (0.7) moves a highlight of exponent 512 by about its own width.
  s.viewHint = ViewHint{{eye.x, eye.y, eye.z}, {0.0, 0.9, -1.0}, 2.0};
  return s;
}

// Geometry thinner than a pixel in front of a textured wall (issue 9; coverage extent): 48 wires,
// flat strips 6 mm wide facing the rail at three depths, 1.5-3 m before a brick wall, and 240
// blades of grass, single tapering triangles 12 mm at the base, leaning either way. At 5 m from a
// rail of 256 or 420 pixels across they are a third to two thirds of a pixel wide: each view's
// pixel centres fall on a wire in some views and not in others. Nothing moves with detail but
// the segmentation.
SceneData wires(int detail) {
  Builder b("wires", detail);
  const BrickRoom room = brickRoom(b);
  const int steel = b.material(makeMaterial("wires", {0.9f, 0.88f, 0.8f}, glm::vec3(0.2f), 64));
  const int grass = b.material(makeMaterial("grass", {0.25f, 0.55f, 0.15f}, glm::vec3(0.02f), 8));
  SceneData s = b.build([&] {
    room.build(b, -3.0f);
    for (int i = 0; i < 48; ++i) {
      const float x = -2.35f + 0.1f * static_cast<float>(i), z = -0.6f * static_cast<float>(i % 3);
      quad(b, steel, {x, 0.0f, z}, {0.006f, 0.0f, 0.0f}, {0.0f, 2.4f, 0.0f}, {0, 0, 1}, 4, 1);
    }
    std::uint32_t seed = 12345u;
    const auto next = [&seed] {
      seed = seed * 1664525u + 1013904223u;
      return static_cast<float>(seed >> 8) / 16777216.0f;
    };
    for (int i = 0; i < 240; ++i) {
      const glm::vec3 root(-2.5f + 5.0f * next(), 0.0f, 0.2f + 1.2f * next());
      const float height = 0.25f + 0.2f * next(), lean = 0.3f * (next() - 0.5f);
      b.patch(grass, 1, 1, [&](float u, float v) {
        const float w = 0.012f * (1.0f - v);
        return Vertex{root + glm::vec3((u - 0.5f) * w + lean * v, height * v, 0.0f), {0, 0, 1},
                      glm::vec2(u, v)};
      });
    }
  });
  s.viewHint = ViewHint{{0.0, 1.2, 5.0}, {0.0, 1.0, -3.0}};
  return s;
}

// A box on three edge vectors from corner `lo` (a right-handed orthogonal frame, so the faces
// wind as box()'s): a slat or a bar turned any way. Built as box() is in its own axes and then
// turned, so the faces' shared edges have the same vertex positions to the bit (a turned sum
// rounds differently in each face: the edges would come apart as open ones).
void orientedBox(Builder& b, int mat, glm::vec3 lo, glm::vec3 x, glm::vec3 y, glm::vec3 z, float perMetre,
                 float tile) {
  const glm::vec3 size(glm::length(x), glm::length(y), glm::length(z));
  const glm::mat3 turn(x / size.x, y / size.y, z / size.z);
  const glm::vec3 ex(size.x, 0, 0), ey(0, size.y, 0), ez(0, 0, size.z);
  const auto face = [&](glm::vec3 corner, glm::vec3 eu, glm::vec3 ev, glm::vec3 normal) {
    const glm::vec3 du = glm::normalize(eu), dv = glm::normalize(ev);
    b.patch(mat, segments(glm::length(eu), perMetre), segments(glm::length(ev), perMetre),
            [&](float u, float v) {
              const glm::vec3 p = corner + eu * u + ev * v;
              return Vertex{lo + turn * p, turn * normal, glm::vec2(glm::dot(p, du), -glm::dot(p, dv)) / tile};
            });
  };
  const glm::vec3 o(0.0f);
  face(o, ey, ez, {-1, 0, 0});
  face(o + ex, ey, ez, {1, 0, 0});
  face(o, ex, ez, {0, -1, 0});
  face(o + ey, ex, ez, {0, 1, 0});
  face(o, ex, ey, {0, 0, -1});
  face(o + ez, ex, ey, {0, 0, 1});
}

// Solid thin occluders turned to the rail (issue 9; coverage extent's creases): four banks of
// louvres on vertical axes, 8 cm by 1 cm in section every 10 cm, turned by -30, 20, 45 and 70
// degrees, 2 m before a brick wall, and above them a trellis of 2.5 cm bars on both diagonals
// every 30 cm. A louvre shows a wide face and beside it a thin one, often under a pixel across
// at 5 m. Nothing moves with detail but the segmentation.
SceneData louvres(int detail) {
  Builder b("louvres", detail);
  const BrickRoom room = brickRoom(b);
  const int wood = b.material(makeMaterial("louvres", {0.88f, 0.86f, 0.8f}, glm::vec3(0.04f), 32));
  const int bars = b.material(makeMaterial("trellis", {0.55f, 0.42f, 0.3f}, glm::vec3(0.04f), 32));
  SceneData s = b.build([&] {
    room.build(b, -3.0f);
    const std::array<float, 4> degrees{-30.0f, 20.0f, 45.0f, 70.0f};
    for (int bank = 0; bank < 4; ++bank) {
      const float a = degrees[bank] * kPi / 180.0f;
      const glm::vec3 across(std::cos(a), 0.0f, -std::sin(a)), through(std::sin(a), 0.0f, std::cos(a));
      for (int i = 0; i < 12; ++i) {
        const glm::vec3 centre(-2.75f + 1.3f * static_cast<float>(bank) + 0.1f * static_cast<float>(i), 0.0f, -1.0f);
        orientedBox(b, wood, centre - 0.04f * across - 0.005f * through, 0.08f * across, {0.0f, 1.6f, 0.0f},
                    0.01f * through, 4, 1);
      }
    }
    for (int i = -8; i <= 8; ++i)
      for (int side = -1; side <= 1; side += 2) {
        const glm::vec3 along = glm::normalize(glm::vec3(static_cast<float>(side), 1.0f, 0.0f));
        const glm::vec3 across = glm::cross(glm::vec3(0.0f, 0.0f, 1.0f), along);
        const glm::vec3 start(0.3f * static_cast<float>(i) - 0.45f * static_cast<float>(side), 1.75f,
                              -0.6f + (side > 0 ? 0.0f : 0.03f));
        orientedBox(b, bars, start, 1.27f * along, 0.025f * across, {0.0f, 0.0f, 0.02f}, 4, 1);
      }
  });
  s.viewHint = ViewHint{{0.0, 1.4, 5.0}, {0.0, 1.4, -3.0}};
  return s;
}

struct Builtin {
  const char* name;
  SceneData (*build)(int detail);
};
constexpr std::array<Builtin, 6> kBuiltins{{{"atrium", &atrium},
                                            {"cube", &cube},
                                            {"highlights", &highlights},
                                            {"louvres", &louvres},
                                            {"pickets", &pickets},
                                            {"wires", &wires}}};

}  // namespace

SceneData builtinScene(const std::string& name, int detail) {
  for (const Builtin& builtin : kBuiltins) {
    if (name != builtin.name) continue;
    if (detail < 0 || detail > kMaxDetail) {
      throw Error("builtin scene '" + name + "': detail " + std::to_string(detail) +
                  " is out of range 0.." + std::to_string(kMaxDetail));
    }
    return builtin.build(detail);
  }
  std::string known;
  for (const std::string& n : builtinSceneNames()) known += (known.empty() ? "" : ", ") + n;
  throw Error("unknown builtin scene '" + name + "' (known: " + known + ")");
}

std::vector<std::string> builtinSceneNames() {
  std::vector<std::string> names;
  for (const Builtin& builtin : kBuiltins) names.emplace_back(builtin.name);
  return names;
}

}  // namespace epivol
