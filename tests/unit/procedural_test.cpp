// Built-in procedural scenes: triangle counts per detail level, determinism, bounds, and
// orientation (unit outward normals, counter-clockwise winding seen from the front).
#include <gtest/gtest.h>

#include "epipolar/ThinGeometry.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "epivol/CameraRail.h"
#include "epivol/Error.h"
#include "epivol/Scene.h"

namespace epivol {
namespace {

const Primitive& primitiveOf(const SceneData& s, const std::string& material) {
  for (const Primitive& p : s.primitives) {
    if (s.materials[p.material].name == material) return p;
  }
  throw std::runtime_error("no primitive with material " + material);
}

// Volume enclosed by a closed, outward-oriented triangle mesh (negative if it faces inward).
double signedVolume(const Primitive& p) {
  double v = 0;
  for (std::size_t t = 0; t < p.indices.size(); t += 3) {
    const glm::dvec3 a = p.vertices[p.indices[t]].position,
                     b = p.vertices[p.indices[t + 1]].position,
                     c = p.vertices[p.indices[t + 2]].position;
    v += glm::dot(a, glm::cross(b, c)) / 6.0;
  }
  return v;
}

TEST(Atrium, TriangleCountsGrowFourfoldPerDetail) {
  std::uint64_t previous = 0;
  for (int detail = 0; detail <= 3; ++detail) {
    const std::uint64_t n = builtinScene("atrium", detail).triangleCount();
    if (detail == 0) {
      EXPECT_GE(n, 15000u);
      EXPECT_LE(n, 30000u);
    } else {
      // Every surface is split in two both ways, so the count is exactly 4x: detail 4 is then
      // 256x detail 0, over a million (checked by generating it below).
      EXPECT_EQ(n, previous * 4) << detail;
    }
    previous = n;
  }
  EXPECT_GT(previous * 4, 1'000'000u);
}

// Its build time is recorded, not asserted: a wall-clock bound failed under load (two other
// builds on two cores), and speed belongs in the benchmarks (the CLI's report has setup_ms).
TEST(Atrium, Detail4IsOverAMillionTriangles) {
  const auto start = std::chrono::steady_clock::now();
  const SceneData s = builtinScene("atrium", 4);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_GT(s.triangleCount(), 1'000'000u);
  RecordProperty("seconds", std::to_string(seconds));
}

TEST(Atrium, IsDeterministic) {
  const SceneData a = builtinScene("atrium", 1), b = builtinScene("atrium", 1);
  ASSERT_EQ(a.primitives.size(), b.primitives.size());
  for (std::size_t i = 0; i < a.primitives.size(); ++i) {
    const Primitive &pa = a.primitives[i], &pb = b.primitives[i];
    ASSERT_EQ(pa.vertices.size(), pb.vertices.size());
    EXPECT_EQ(
        std::memcmp(pa.vertices.data(), pb.vertices.data(), pa.vertices.size() * sizeof(Vertex)),
        0);
    EXPECT_EQ(pa.indices, pb.indices);
  }
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (std::size_t i = 0; i < a.textures.size(); ++i)
    EXPECT_EQ(a.textures[i].rgba, b.textures[i].rgba);
}

TEST(Atrium, BoundsAndOpenFront) {
  const SceneData s = builtinScene("atrium", 0);
  const Bounds b = s.worldBounds();
  EXPECT_NEAR(b.min.x, -15, 1e-4);
  EXPECT_NEAR(b.max.x, 15, 1e-4);
  EXPECT_NEAR(b.min.y, 0, 1e-4);
  EXPECT_NEAR(b.max.y, 14, 1e-4);
  EXPECT_NEAR(b.min.z, -6, 1e-4);
  EXPECT_NEAR(b.max.z, 6, 1e-4);
  // No front wall: near z = +6 there is only floor, side walls and the side galleries, so a
  // camera on +z looking at the centre sees in.
  for (const Primitive& p : s.primitives) {
    for (const Vertex& v : p.vertices) {
      if (v.position.z > 5.5f) {
        EXPECT_TRUE(v.position.y == 0.0f || std::abs(v.position.x) > 11.0f) << v.position.x;
      }
    }
  }
}

TEST(Atrium, MaterialsTexturesAndCurtains) {
  const SceneData s = builtinScene("atrium", 0);
  EXPECT_GE(s.materials.size(), 6u);
  EXPECT_EQ(s.textures.size(), 4u);
  for (const Texture& t : s.textures) {
    EXPECT_GE(t.width, 128) << t.name;
    EXPECT_EQ(t.rgba.size(), std::size_t(t.width) * t.height * 4) << t.name;
  }
  // Some specular variety: matte brick to glossy ceramic.
  float lowest = 1e9f, highest = 0;
  for (const Material& m : s.materials) {
    lowest = std::min(lowest, m.specularExponent);
    highest = std::max(highest, m.specularExponent);
    EXPECT_LT(m.baseColorTexture, int(s.textures.size()));
  }
  EXPECT_LE(lowest, 8.0f);
  EXPECT_GE(highest, 512.0f);
  // Curtains hang a few metres in front of the back wall (inner face at z = -5.5), wavy.
  const Primitive& curtain = primitiveOf(s, "curtain0");
  EXPECT_TRUE(s.materials[curtain.material].doubleSided);
  EXPECT_GT(curtain.boundsMin.z, -5.5f + 2.0f);
  EXPECT_GT(curtain.boundsMax.z - curtain.boundsMin.z, 0.1f) << "flat, not wavy";
}

TEST(Atrium, NormalsAreUnitOutwardAndMatchWinding) {
  const SceneData s = builtinScene("atrium", 1);
  for (const Primitive& p : s.primitives) {
    const std::string& name = s.materials[p.material].name;
    int wrong = 0;
    for (const Vertex& v : p.vertices) {
      if (std::abs(glm::length(v.normal) - 1.0f) > 1e-4f) ++wrong;
    }
    EXPECT_EQ(wrong, 0) << name << ": normals not unit length";
    // Each triangle's face normal (counter-clockwise) must agree with its vertex normals.
    wrong = 0;
    for (std::size_t t = 0; t < p.indices.size(); t += 3) {
      const Vertex &a = p.vertices[p.indices[t]], &b = p.vertices[p.indices[t + 1]],
                   &c = p.vertices[p.indices[t + 2]];
      const glm::vec3 face = glm::cross(b.position - a.position, c.position - a.position);
      if (glm::length(face) < 1e-9f) continue;  // the zero-area triangles at a lathe's poles
      if (glm::dot(face, a.normal + b.normal + c.normal) <= 0.0f) ++wrong;
    }
    EXPECT_EQ(wrong, 0) << name << ": triangles wound against their normals";
  }
  for (const Vertex& v : primitiveOf(s, "floor_tiles").vertices)
    EXPECT_EQ(v.normal, glm::vec3(0, 1, 0));
  // Closed solids enclose positive volume only if they face outward.
  for (const char* closed : {"brick", "wood", "gold", "ceramic", "plastic"}) {
    EXPECT_GT(signedVolume(primitiveOf(s, closed)), 0.0) << closed;
  }
  // The two gold spheres (radii 0.7 and 0.5), tessellated slightly inside their true surface.
  const double spheres = 4.0 / 3.0 * 3.14159265358979 * (0.343 + 0.125);
  EXPECT_NEAR(signedVolume(primitiveOf(s, "gold")), spheres, 0.03 * spheres);
}

TEST(ProceduralCube, TrianglesFacesAndOrientation) {
  for (int detail = 0; detail <= 4; ++detail) {
    const SceneData s = builtinScene("cube", detail);
    EXPECT_EQ(s.triangleCount(), 12u << (2 * detail));
    ASSERT_EQ(s.materials.size(), 6u);
    const Bounds b = s.worldBounds();
    EXPECT_EQ(b.min, glm::dvec3(-0.5));
    EXPECT_EQ(b.max, glm::dvec3(0.5));
    double volume = 0;
    for (const Primitive& p : s.primitives) {
      volume += signedVolume(p);
      for (const Vertex& v : p.vertices) {
        EXPECT_FLOAT_EQ(glm::dot(v.normal, v.position), 0.5f)
            << "face normal points out of the cube";
      }
    }
    EXPECT_NEAR(volume, 1.0, 1e-5);
  }
  const SceneData s = builtinScene("cube", 0);
  for (std::size_t i = 0; i < s.materials.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_NE(s.materials[i].baseColor, s.materials[j].baseColor);
  }
}

TEST(ProceduralScenes, NamesAndErrors) {
  const std::vector<std::string> names = builtinSceneNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "atrium"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "cube"), names.end());
  EXPECT_THROW(builtinScene("sponza", 0), Error);
  EXPECT_THROW(builtinScene("atrium", 5), Error);
  EXPECT_THROW(builtinScene("atrium", -1), Error);
  EXPECT_THROW(builtinScene("cube", 5), Error);
  try {
    builtinScene("sponza");
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("atrium"), std::string::npos) << "lists the known names";
  }
  EXPECT_EQ(loadSceneSpec("builtin:atrium", 0).triangleCount(),
            builtinScene("atrium", 0).triangleCount());
}

// builtin:highlights is the piecewise-specular benchmark scene: glossy materials of high exponent
// and a default rail wide enough to move them (a tenth of the distance would be 0.7).
TEST(Procedural, HighlightsHasStrongSpecularAndAWideRail) {
  const SceneData s = builtinScene("highlights", 0);
  int glossy = 0;
  for (const Material& m : s.materials) glossy += m.specularExponent >= 512 && m.specularColor.r >= 0.8f;
  EXPECT_GE(glossy, 5);
  ASSERT_TRUE(s.viewHint.has_value());
  const RailParams p = defaultRailFor(s.worldBounds(), 32, 1.0, s.viewHint);
  EXPECT_DOUBLE_EQ(p.baseline, 2.0);
  EXPECT_GT(s.triangleCount(), 1000u);
}

// builtin:wires is coverage extent's benchmark scene: a fifth of its triangles are needles (wires'
// pieces and blades) that the automatic choice counts as possibly thin.
TEST(Procedural, WiresAreNeedles) {
  const SceneData s = builtinScene("wires", 0);
  ASSERT_TRUE(s.viewHint.has_value());
  std::uint64_t needles = 0, triangles = 0;
  for (const Primitive& p : s.primitives) {
    const auto capable = thinCapable(p);
    needles += static_cast<std::uint64_t>(std::count(capable.begin(), capable.end(), 1));
    triangles += capable.size();
  }
  EXPECT_GE(needles, 48u * 10 * 2 + 240) << "every wire piece and blade";
  EXPECT_GT(static_cast<double>(needles), 0.15 * static_cast<double>(triangles));  // 1200 of 6448
}

// builtin:louvres is the creases' benchmark scene: its louvres and trellis bars are closed solids
// (no open edge, so turning them kept their shared edges to the bit), each triangle wound the
// way its normal points, and every louvre's and bar's four long edges are creases.
TEST(Procedural, LouvresAreClosedSolidsWithCreases) {
  const SceneData s = builtinScene("louvres", 0);
  ASSERT_TRUE(s.viewHint.has_value());
  int solids = 0;
  for (const Primitive& p : s.primitives) {
    const std::string& name = s.materials.at(static_cast<size_t>(p.material)).name;
    if (name != "louvres" && name != "trellis") continue;
    ++solids;
    const MeshEdges e = meshEdges(p);
    EXPECT_EQ(std::count(e.open.begin(), e.open.end(), 0), static_cast<std::ptrdiff_t>(e.open.size())) << name;
    int creased = 0;
    for (auto bits : e.crease) creased += (bits & 1) + ((bits >> 1) & 1) + ((bits >> 2) & 1);
    // Each box has 12 edges, each creased from both sides, and some split along their length.
    const size_t boxes = name == "louvres" ? 48 : 34;
    EXPECT_GE(creased, static_cast<int>(boxes * 12 * 2)) << name;
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const Vertex &a = p.vertices[p.indices[t]], &b = p.vertices[p.indices[t + 1]], &c = p.vertices[p.indices[t + 2]];
      ASSERT_GT(glm::dot(glm::cross(b.position - a.position, c.position - a.position), a.normal), 0.0f)
          << name << " triangle " << t / 3;
    }
  }
  EXPECT_EQ(solids, 2);
}

}  // namespace
}  // namespace epivol
