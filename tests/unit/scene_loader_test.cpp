// glTF loading: the real scenes in shared/, small files built here that each exercise one
// feature, a committed corpus of malformed files (one problem each), and random mutations of a
// valid .glb that must throw or load but never crash.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>

#include <stb/stb_image_write.h>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include "epivol/Error.h"
#include "epivol/Scene.h"

namespace epivol {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kFloat = 5126, kUByte = 5121, kUShort = 5123, kUInt = 5125;

std::string base64(const std::vector<std::uint8_t>& bytes) {
  static constexpr char kChars[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? bytes[i + k] : 0);
    for (std::size_t k = 0; k < 4; ++k) out += k <= n ? kChars[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

// A w x h PNG whose i-th sample is seed + 37 i, so every channel of every texel is predictable.
std::vector<std::uint8_t> png(int w, int h, int channels, std::uint8_t seed) {
  std::vector<std::uint8_t> pixels(std::size_t(w) * h * channels);
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = std::uint8_t(seed + 37 * i);
  std::vector<std::uint8_t> out;
  stbi_write_png_to_func(
      [](void* ctx, void* data, int size) {
        auto* v = static_cast<std::vector<std::uint8_t>*>(ctx);
        v->insert(v->end(), static_cast<std::uint8_t*>(data),
                  static_cast<std::uint8_t*>(data) + size);
      },
      &out, w, h, channels, pixels.data(), w * channels);
  return out;
}

// Builds a small glTF document with one buffer; the test edits `doc` directly for everything
// that is not buffer data.
class GltfWriter {
 public:
  GltfWriter() {
    doc["asset"] = {{"version", "2.0"}};
    for (const char* key :
         {"accessors", "bufferViews", "meshes", "nodes", "materials", "textures", "images"}) {
      doc[key] = json::array();
    }
  }

  int view(const void* data, std::size_t size) {
    bin_.resize((bin_.size() + 3) / 4 * 4);
    doc["bufferViews"].push_back(
        {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", size}});
    bin_.insert(bin_.end(), static_cast<const std::uint8_t*>(data),
                static_cast<const std::uint8_t*>(data) + size);
    return int(doc["bufferViews"].size()) - 1;
  }

  int accessor(const void* data, std::size_t size, int componentType, std::size_t count,
               const char* type, bool normalized = false) {
    json a = {{"bufferView", view(data, size)},
              {"componentType", componentType},
              {"count", count},
              {"type", type}};
    if (normalized) a["normalized"] = true;
    doc["accessors"].push_back(a);
    return int(doc["accessors"].size()) - 1;
  }

  int vec3(const std::vector<glm::vec3>& v) {
    return accessor(v.data(), v.size() * 12, kFloat, v.size(), "VEC3");
  }
  int vec2(const std::vector<glm::vec2>& v) {
    return accessor(v.data(), v.size() * 8, kFloat, v.size(), "VEC2");
  }
  template <class Index>
  int indices(const std::vector<Index>& v) {
    const int type = sizeof(Index) == 1 ? kUByte : sizeof(Index) == 2 ? kUShort : kUInt;
    return accessor(v.data(), v.size() * sizeof(Index), type, v.size(), "SCALAR");
  }

  // A mesh of one primitive; returns the mesh index.
  int mesh(json primitive) {
    doc["meshes"].push_back({{"primitives", {primitive}}});
    return int(doc["meshes"].size()) - 1;
  }

  int node(json n) {
    doc["nodes"].push_back(n);
    return int(doc["nodes"].size()) - 1;
  }

  int pngImage(const std::vector<std::uint8_t>& file) {
    doc["images"].push_back(
        {{"bufferView", view(file.data(), file.size())}, {"mimeType", "image/png"}});
    return int(doc["images"].size()) - 1;
  }

  std::vector<std::uint8_t> gltf() const {
    json d = doc;
    d["buffers"] = {{{"byteLength", bin_.size()},
                     {"uri", "data:application/octet-stream;base64," + base64(bin_)}}};
    const std::string text = d.dump();
    return {text.begin(), text.end()};
  }

  std::vector<std::uint8_t> glb() const {
    json d = doc;
    d["buffers"] = {{{"byteLength", bin_.size()}}};
    std::string text = d.dump();
    text.resize((text.size() + 3) / 4 * 4, ' ');
    std::vector<std::uint8_t> bin = bin_;
    bin.resize((bin.size() + 3) / 4 * 4, 0);
    std::vector<std::uint8_t> out;
    auto u32 = [&](std::uint32_t v) {
      for (int i = 0; i < 4; ++i) out.push_back(std::uint8_t(v >> (8 * i)));
    };
    out.insert(out.end(), {'g', 'l', 'T', 'F'});
    u32(2);
    u32(std::uint32_t(12 + 8 + text.size() + 8 + bin.size()));
    u32(std::uint32_t(text.size()));
    u32(0x4E4F534A);
    out.insert(out.end(), text.begin(), text.end());
    u32(std::uint32_t(bin.size()));
    u32(0x004E4942);
    out.insert(out.end(), bin.begin(), bin.end());
    return out;
  }

  const std::vector<std::uint8_t>& bin() const { return bin_; }

  json doc;

 private:
  std::vector<std::uint8_t> bin_;
};

const std::vector<glm::vec3> kTriangle{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};

// One triangle mesh (index 0) with the given primitive members added.
GltfWriter triangleFile(json extra = json::object()) {
  GltfWriter w;
  json prim = {{"attributes", {{"POSITION", w.vec3(kTriangle)}}}};
  prim.update(extra);
  w.mesh(prim);
  w.node({{"mesh", 0}});
  return w;
}

SceneData load(const GltfWriter& w, const std::string& name = "test.gltf") {
  return loadGltfFromMemory(w.gltf(), name);
}

glm::dvec3 worldPosition(const SceneData& s, const Instance& inst, std::uint32_t vertex) {
  return glm::dvec3(
      inst.world *
      glm::dvec4(glm::dvec3(s.primitives[inst.primitive].vertices[vertex].position), 1));
}

void expectNear(glm::dvec3 a, glm::dvec3 b, double tol = 1e-9) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

// --- real scenes ----------------------------------------------------------------------------

fs::path sharedScene(const char* relative) {
  return fs::path(EPIVOL_SHARED_DIR) / "scenes" / relative;
}

// Why a real-scene test did not run, in the test's own output: the scenes are not part of the
// repository (README, "Tests").
std::string missingScene(const fs::path& path) {
  return "real scene " + path.string() + " not present: these scenes live outside the "
         "repository (../shared/scenes); configure with -DEPIVOL_SHARED_DIR=DIR to point at "
         "a folder holding scenes/ to run this test";
}

bool finiteBounds(const Bounds& b) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(b.min[i]) || !std::isfinite(b.max[i]) || !(b.min[i] < b.max[i]))
      return false;
  }
  return !b.empty;
}

TEST(RealScenes, DamagedHelmet) {
  const fs::path path = sharedScene("DamagedHelmet/glTF/DamagedHelmet.gltf");
  if (!fs::exists(path)) GTEST_SKIP() << missingScene(path);
  const SceneData s = loadGltf(path);
  EXPECT_EQ(s.triangleCount(), 15452u);
  EXPECT_TRUE(finiteBounds(s.worldBounds()));
  ASSERT_EQ(s.materials.size(), 1u);
  // Only the base colour (albedo) image is decoded, not the normal, AO or emissive maps.
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_EQ(s.materials[0].baseColorTexture, 0);
  EXPECT_EQ(s.textures[0].width, 2048);
  EXPECT_EQ(s.textures[0].rgba.size(), 2048u * 2048u * 4u);
}

TEST(RealScenes, StanfordBunny) {
  const fs::path path = sharedScene("StanfordBunny/bunny.gltf");
  if (!fs::exists(path)) GTEST_SKIP() << missingScene(path);
  const SceneData s = loadGltf(path);
  EXPECT_EQ(s.triangleCount(), 69666u);
  EXPECT_TRUE(finiteBounds(s.worldBounds()));
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_TRUE(s.textures.empty());
  EXPECT_EQ(s.materials[0].baseColorTexture, -1);
  EXPECT_FLOAT_EQ(s.materials[0].baseColor.r, 0.5f);
  // Dielectric (metallic 0) and fully rough: F0 0.04, the widest lobe.
  EXPECT_FLOAT_EQ(s.materials[0].specularColor.g, 0.04f);
  EXPECT_FLOAT_EQ(s.materials[0].specularExponent, 1.0f);
}

TEST(RealScenes, PineTree) {
  const fs::path path = sharedScene("PineTree/scene.gltf");
  if (!fs::exists(path)) GTEST_SKIP() << missingScene(path);
  const SceneData s = loadGltf(path);
  EXPECT_EQ(s.triangleCount(), 1650u);
  EXPECT_TRUE(finiteBounds(s.worldBounds()));
  ASSERT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.textures.size(), 2u);
  int blended = 0;
  for (const Material& m : s.materials) {
    EXPECT_TRUE(m.doubleSided) << m.name;
    EXPECT_GE(m.baseColorTexture, 0) << m.name;
    blended += m.alphaMode == AlphaMode::Blend;
  }
  EXPECT_EQ(blended, 1);  // the foliage atlas; the trunk is opaque
}

// --- features -------------------------------------------------------------------------------

TEST(GltfLoader, NodeHierarchyComposesTrsInOrder) {
  GltfWriter w = triangleFile();
  w.doc["nodes"] = json::array();
  // Parent: T(10, 0, 0) R(90 deg about z) S(2); child: T(0, 1, 0) and the mesh.
  const double s = std::sqrt(0.5);
  w.node({{"translation", {10, 0, 0}},
          {"rotation", {0, 0, s, s}},
          {"scale", {2, 2, 2}},
          {"children", {1}},
          {"mesh", 0}});
  w.node({{"translation", {0, 1, 0}}, {"mesh", 0}});
  const SceneData scene = load(w);
  ASSERT_EQ(scene.instances.size(), 2u);
  ASSERT_EQ(scene.primitives.size(), 1u) << "a mesh used twice is converted once";
  EXPECT_EQ(scene.triangleCount(), 2u);
  const Instance* parent = &scene.instances[0];
  const Instance* child = &scene.instances[1];
  if (worldPosition(scene, *parent, 0).x < worldPosition(scene, *child, 0).x)
    std::swap(parent, child);
  // Vertex (1, 0, 0): parent = T(R(S v)) = (10, 2, 0); child = parent(T(0,1,0) v) = (8, 2, 0).
  expectNear(worldPosition(scene, *parent, 1), {10, 2, 0});
  expectNear(worldPosition(scene, *child, 1), {8, 2, 0});
  expectNear(worldPosition(scene, *child, 0), {8, 0, 0});
}

TEST(GltfLoader, MatrixNodeAndDefaultScene) {
  GltfWriter w = triangleFile();
  w.doc["nodes"] = json::array();
  // Column-major: the translation is in elements 12..14.
  w.node({{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 6, 7, 1}}, {"mesh", 0}});
  w.node({{"mesh", 0}});  // a root that only the second scene lists
  w.doc["scenes"] = {{{"nodes", {0}}}, {{"nodes", {1}}}};
  w.doc["scene"] = 0;
  const SceneData scene = load(w);
  ASSERT_EQ(scene.instances.size(), 1u);
  expectNear(worldPosition(scene, scene.instances[0], 2), {5, 7, 7});

  w.doc.erase("scene");  // no default scene: every root node
  EXPECT_EQ(load(w).instances.size(), 2u);
}

TEST(GltfLoader, IndexWidths) {
  const std::vector<glm::vec3> quad{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const std::vector<std::uint32_t> expected{0, 1, 2, 0, 2, 3};
  auto loadWith = [&](auto indices) {
    GltfWriter w;
    w.mesh({{"attributes", {{"POSITION", w.vec3(quad)}}}, {"indices", w.indices(indices)}});
    w.node({{"mesh", 0}});
    return load(w).primitives.at(0).indices;
  };
  EXPECT_EQ(loadWith(std::vector<std::uint8_t>{0, 1, 2, 0, 2, 3}), expected);
  EXPECT_EQ(loadWith(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3}), expected);
  EXPECT_EQ(loadWith(std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}), expected);
}

TEST(GltfLoader, NonIndexedStripAndFan) {
  const std::vector<glm::vec3> quad{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  auto loadMode = [&](int mode) {
    GltfWriter w;
    w.mesh({{"attributes", {{"POSITION", w.vec3(quad)}}}, {"mode", mode}});
    w.node({{"mesh", 0}});
    return load(w).primitives.at(0);
  };
  EXPECT_THROW(loadMode(4), Error) << "4 vertices are not whole triangles";
  const Primitive strip = loadMode(5);
  EXPECT_EQ(strip.indices, (std::vector<std::uint32_t>{0, 1, 2, 1, 3, 2}));
  const Primitive fan = loadMode(6);
  EXPECT_EQ(fan.indices, (std::vector<std::uint32_t>{1, 2, 0, 2, 3, 0}));
  // Strips keep one winding: both triangles face +z, as do their generated normals.
  for (const Vertex& v : strip.vertices) expectNear(v.normal, {0, 0, 1}, 1e-6);

  GltfWriter w;
  const int positions = w.vec3({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}});
  w.mesh({{"attributes", {{"POSITION", positions}}}});
  w.node({{"mesh", 0}});
  EXPECT_EQ(load(w).primitives.at(0).indices, (std::vector<std::uint32_t>{0, 1, 2, 3, 4, 5}));
}

TEST(GltfLoader, PointsAndLinesAreSkipped) {
  GltfWriter w = triangleFile();
  const int positions = w.vec3(kTriangle);
  w.doc["meshes"][0]["primitives"].push_back(
      {{"attributes", {{"POSITION", positions}}}, {"mode", 0}});
  w.doc["meshes"][0]["primitives"].push_back(
      {{"attributes", {{"POSITION", positions}}}, {"mode", 1}});
  const SceneData s = load(w);
  EXPECT_EQ(s.primitives.size(), 1u);
  EXPECT_EQ(s.triangleCount(), 1u);
}

TEST(GltfLoader, GeneratesAreaWeightedSmoothNormals) {
  // Two triangles sharing the edge (0,0,0)-(0,0,1): a large one in the xz plane facing +y and a
  // small one in the yz plane facing +x (both counter-clockwise seen from their front).
  GltfWriter w;
  const int positions = w.vec3({{0, 0, 0}, {0, 0, 1}, {4, 0, 0}, {0, 1, 0}});
  w.mesh({{"attributes", {{"POSITION", positions}}},
          {"indices", w.indices(std::vector<std::uint16_t>{0, 1, 2, 0, 3, 1})}});
  w.node({{"mesh", 0}});
  const Primitive p = load(w).primitives.at(0);
  expectNear(p.vertices[2].normal, {0, 1, 0}, 1e-6);
  expectNear(p.vertices[3].normal, {1, 0, 0}, 1e-6);
  // Shared corners: areas 2 and 0.5 weigh +y four times +x.
  expectNear(p.vertices[0].normal, glm::normalize(glm::dvec3(1, 4, 0)), 1e-6);
  expectNear(p.vertices[1].normal, glm::normalize(glm::dvec3(1, 4, 0)), 1e-6);
}

TEST(GltfLoader, ReadsNormalsAndTexcoords) {
  GltfWriter w = triangleFile();
  const std::vector<glm::vec3> normals(3, glm::vec3(0, 0, 2));     // not unit: normalized on load
  const std::vector<std::uint16_t> uvs{0, 0, 65535, 0, 0, 32768};  // normalized unsigned short
  w.doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = w.vec3(normals);
  w.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] =
      w.accessor(uvs.data(), uvs.size() * 2, kUShort, 3, "VEC2", true);
  const Primitive p = load(w).primitives.at(0);
  expectNear(p.vertices[0].normal, {0, 0, 1});
  EXPECT_FLOAT_EQ(p.vertices[1].uv.x, 1.0f);
  EXPECT_NEAR(p.vertices[2].uv.y, 0.5f, 1e-4);
  EXPECT_EQ(p.boundsMax, glm::vec3(1, 1, 0));
}

TEST(GltfLoader, SpecularFromExtensionOrMetallicRoughness) {
  GltfWriter w = triangleFile({{"material", 0}});
  w.doc["materials"] = {
      {{"pbrMetallicRoughness",
        {{"baseColorFactor", {0.8, 0.2, 0.1, 1}},
         {"metallicFactor", 0.5},
         {"roughnessFactor", 0.5}}}},
      {{"pbrMetallicRoughness", {{"metallicFactor", 0.0}, {"roughnessFactor", 0.0}}},
       {"extensions",
        {{"KHR_materials_specular",
          {{"specularFactor", 0.5}, {"specularColorFactor", {1.0, 0.5, 50.0}}}}}}}};
  w.doc["meshes"][0]["primitives"].push_back(
      {{"attributes", {{"POSITION", w.vec3(kTriangle)}}}, {"material", 1}});
  const SceneData s = load(w);
  ASSERT_EQ(s.materials.size(), 2u);
  const Material& derived = s.materials[0];
  // F0 = mix(0.04, baseColor, metallic); roughness 0.5 -> alpha 0.25 -> 2 / 0.0625 - 2 = 30.
  expectNear(derived.specularColor, {0.42, 0.12, 0.07}, 1e-6);
  EXPECT_FLOAT_EQ(derived.specularExponent, 30.0f);
  const Material& ext = s.materials[1];
  // min(0.04 * specularColorFactor, 1) * specularFactor, for a dielectric.
  expectNear(ext.specularColor, {0.02, 0.01, 0.5}, 1e-6);
  EXPECT_FLOAT_EQ(ext.specularExponent, 2048.0f) << "a mirror is clamped, not infinite";
}

TEST(GltfLoader, AlphaModesAndDoubleSided) {
  GltfWriter w = triangleFile({{"material", 0}});
  w.doc["materials"] = {{{"alphaMode", "MASK"}, {"alphaCutoff", 0.25}, {"doubleSided", true}},
                        {{"alphaMode", "BLEND"}}};
  w.doc["meshes"][0]["primitives"].push_back(
      {{"attributes", {{"POSITION", w.vec3(kTriangle)}}}, {"material", 1}});
  w.doc["meshes"][0]["primitives"].push_back({{"attributes", {{"POSITION", w.vec3(kTriangle)}}}});
  const SceneData s = load(w);
  ASSERT_EQ(s.materials.size(), 3u) << "two from the file and the default for the third";
  EXPECT_EQ(s.materials[0].alphaMode, AlphaMode::Mask);
  EXPECT_FLOAT_EQ(s.materials[0].alphaCutoff, 0.25f);
  EXPECT_TRUE(s.materials[0].doubleSided);
  EXPECT_EQ(s.materials[1].alphaMode, AlphaMode::Blend);
  EXPECT_FALSE(s.materials[1].doubleSided);
  EXPECT_EQ(s.materials[2].alphaMode, AlphaMode::Opaque);
  EXPECT_EQ(s.primitives[2].material, 2);
}

TEST(GltfLoader, DecodesGreyRgbAndRgbaImagesToRgba8) {
  for (int channels : {1, 2, 3, 4}) {
    GltfWriter w = triangleFile({{"material", 0}});
    const int image = w.pngImage(png(3, 2, channels, 7));
    w.doc["textures"] = {{{"source", image}}};
    w.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
    for (const char* name : {"image.gltf", "image.glb"}) {
      const SceneData s =
          loadGltfFromMemory(fs::path(name).extension() == ".glb" ? w.glb() : w.gltf(), name);
      ASSERT_EQ(s.textures.size(), 1u);
      const Texture& t = s.textures[0];
      ASSERT_EQ(t.width, 3);
      ASSERT_EQ(t.height, 2);
      ASSERT_EQ(t.rgba.size(), 24u);
      // The second texel of the first row, from the pattern png() wrote, channel by channel.
      const std::uint8_t first = std::uint8_t(7 + 37 * channels);
      if (channels <= 2) {
        EXPECT_EQ(t.rgba[4], first) << channels;
        EXPECT_EQ(t.rgba[5], first) << "grey is copied to green";
        EXPECT_EQ(t.rgba[7], channels == 2 ? std::uint8_t(first + 37) : 255);
      } else {
        EXPECT_EQ(t.rgba[5], std::uint8_t(first + 37)) << channels;
        EXPECT_EQ(t.rgba[7], channels == 4 ? std::uint8_t(first + 3 * 37) : 255);
      }
    }
  }
}

TEST(GltfLoader, ExternalFilesResolveOnlyUnderTheBaseFolder) {
  const fs::path dir =
      fs::temp_directory_path() / ("epivol_scene_loader_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  GltfWriter w = triangleFile({{"material", 0}});
  w.doc["buffers"] = {{{"byteLength", w.bin().size()}, {"uri", "tri%20data.bin"}}};
  w.doc["images"] = {{{"uri", "tex.png"}}};
  w.doc["textures"] = {{{"source", 0}}};
  w.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
  const std::string text = w.doc.dump();
  std::ofstream(dir / "tri.gltf") << text;
  std::ofstream(dir / "tri data.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(w.bin().data()), std::streamsize(w.bin().size()));
  const std::vector<std::uint8_t> image = png(2, 2, 3, 1);
  std::ofstream(dir / "tex.png", std::ios::binary)
      .write(reinterpret_cast<const char*>(image.data()), std::streamsize(image.size()));

  const SceneData s = loadGltf(dir / "tri.gltf");
  EXPECT_EQ(s.triangleCount(), 1u);
  EXPECT_EQ(s.textures.at(0).width, 2);
  EXPECT_EQ(loadSceneSpec((dir / "tri.gltf").string()).triangleCount(), 1u);

  const std::vector<std::uint8_t> bytes(text.begin(), text.end());
  EXPECT_EQ(loadGltfFromMemory(bytes, "mem.gltf", dir).triangleCount(), 1u);
  try {
    loadGltfFromMemory(bytes, "mem.gltf");
    ADD_FAILURE() << "external URIs must be refused without a base folder";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mem.gltf"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(GltfLoader, GlbWithEmbeddedImage) {
  GltfWriter w = triangleFile({{"material", 0}});
  w.doc["textures"] = {{{"source", w.pngImage(png(4, 4, 4, 3))}}};
  w.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
  const SceneData s = loadGltfFromMemory(w.glb(), "embedded.glb");
  EXPECT_EQ(s.triangleCount(), 1u);
  EXPECT_EQ(s.textures.at(0).width, 4);
  EXPECT_EQ(s.name, "embedded");
}

// --- SceneData ------------------------------------------------------------------------------

TEST(SceneData, BoundsAreExactUnderRotationAndCountInstances) {
  SceneData s;
  Primitive p;
  p.vertices = {Vertex{{1, 0, 0}}, Vertex{{-1, 0, 0}}, Vertex{{0, 0, 0}}};
  p.indices = {0, 1, 2};
  s.primitives.push_back(p);
  s.instances.push_back({0, glm::rotate(glm::dmat4(1.0), glm::radians(45.0), glm::dvec3(0, 0, 1))});
  s.instances.push_back({0, glm::translate(glm::dmat4(1.0), glm::dvec3(0, 0, 1e5))});
  const Bounds b = s.worldBounds();
  // The rotated segment spans +-sqrt(0.5) in x and y; its rotated local box would span +-1.
  expectNear(b.min, {-1, -std::sqrt(0.5), 0});
  expectNear(b.max, {1, std::sqrt(0.5), 1e5});
  EXPECT_EQ(s.triangleCount(), 2u);

  Texture t;
  t.rgba.resize(3 * 1024);
  s.textures.push_back(t);
  // Vertices, indices and their adjacency (6 a triangle), the texture with its mip chain, and
  // sample culling's words: per instance 3 for its triangle, 66 for its workgroup, 1 for its
  // first workgroup, 5 for its command and 48 for its table, and 1 for the workgroups' count.
  EXPECT_EQ(s.estimatedGpuBytes(),
            3 * sizeof(Vertex) + 3 * 4 + 6 * 4 + 3 * 1024 + 1024 + 4 * (2 * (3 + 66 + 1 + 5 + 48) + 1));

  Bounds empty;
  EXPECT_TRUE(empty.empty);
  empty.extend({1, 2, 3});
  EXPECT_FALSE(empty.empty);
  EXPECT_EQ(empty.min, empty.max);
}

TEST(SceneData, LoadSceneSpecDispatches) {
  EXPECT_EQ(loadSceneSpec("builtin:cube", 0).triangleCount(), 12u);
  EXPECT_THROW(loadSceneSpec("builtin:nope"), Error);
  EXPECT_THROW(loadSceneSpec("/nonexistent/scene.gltf"), Error);
}

// --- malformed files ------------------------------------------------------------------------

// Each committed malformed file and a word its error must contain besides the file's name.
const std::map<std::string, std::string> kMalformed{
    {"accessor_out_of_range.gltf", "exceeds bufferView"},
    {"accessor_overflow.gltf", "overflow"},
    {"asset_version_3.gltf", "asset.version \"3.0\" is not glTF 2.x"},
    {"misaligned_accessor.gltf", "misaligned"},
    {"negative_byte_offset.gltf", "accessors[0].byteOffset must not be negative, got -4"},
    {"negative_indices.gltf", "meshes[0].primitives[0].indices must not be negative, got -1"},
    {"attribute_count_mismatch.gltf", "mismatch"},
    {"bad_accessor_type.gltf", "wrong type"},
    {"bad_alpha_mode.gltf", "alphaMode"},
    {"bad_component_type.gltf", "component type"},
    {"bad_glb_magic.glb", "magic"},
    {"bad_glb_version.glb", "version"},
    {"bad_image.gltf", "decode"},
    {"bad_matrix_size.gltf", "not 16"},
    {"buffer_too_short.gltf", "buffer too short"},
    {"cyclic_nodes.gltf", "cyclic"},
    {"empty_file.gltf", "empty"},
    {"glb_chunk_past_end.glb", "past the end"},
    {"glb_trailing_data.glb", "trailing"},
    {"huge_count.gltf", "exceeds"},
    {"image_index_out_of_range.gltf", "image index 2 out of range"},
    {"index_count_not_multiple_of_3.gltf", "multiple of 3"},
    {"index_out_of_range.gltf", "out of range for 3 vertices"},
    {"inf_matrix.gltf", "not finite"},
    {"material_index_out_of_range.gltf", "material index 3 out of range"},
    {"mesh_index_out_of_range.gltf", "mesh index 5 out of range"},
    {"missing_asset.gltf", "asset"},
    {"missing_buffer.gltf", "not found"},
    {"missing_image.gltf", "could not be read"},
    {"missing_position.gltf", "POSITION"},
    {"nan_position.gltf", "NaN"},
    {"no_triangles.gltf", "no triangles"},
    {"node_index_out_of_range.gltf", "node index 7 out of range"},
    {"node_two_parents.gltf", "two parents"},
    {"not_json.gltf", "parse error"},
    {"number_overflow.gltf", "overflow"},
    {"overlapping_byte_stride.gltf", "byteStride"},
    {"scene_index_out_of_range.gltf", "scene index 3 out of range"},
    {"texture_index_out_of_range.gltf", "texture index 4 out of range"},
    {"truncated.glb", "truncated"},
    {"unsupported_required_extension.gltf", "unsupported extension"},
    {"wrong_json_type.gltf", "not a positive integer"},
    {"zero_quaternion.gltf", "quaternion"},
};

TEST(MalformedGltf, EveryFileThrowsNamingFileAndProblem) {
  const fs::path dir = fs::path(EPIVOL_TEST_DATA) / "malformed";
  std::set<std::string> seen;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    seen.insert(name);
    const auto expected = kMalformed.find(name);
    if (expected == kMalformed.end()) {
      ADD_FAILURE() << name << " has no expected message in kMalformed";
      continue;
    }
    try {
      loadGltf(entry.path());
      ADD_FAILURE() << name << " loaded";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(name), std::string::npos) << what;
      EXPECT_NE(what.find(expected->second), std::string::npos)
          << name << ": expected '" << expected->second << "' in: " << what;
    }
  }
  for (const auto& [name, word] : kMalformed) EXPECT_TRUE(seen.count(name)) << name << " missing";
  EXPECT_GE(seen.size(), 20u);
}

// A .glb with a node hierarchy, normals, texture coordinates and an embedded image, so that
// mutations reach every part of the loader.
GltfWriter richFile() {
  GltfWriter w;
  const std::vector<glm::vec3> positions{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const std::vector<glm::vec3> normals(4, glm::vec3(0, 0, 1));
  const std::vector<glm::vec2> uvs{{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  w.mesh({{"attributes",
           {{"POSITION", w.vec3(positions)},
            {"NORMAL", w.vec3(normals)},
            {"TEXCOORD_0", w.vec2(uvs)}}},
          {"indices", w.indices(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3})},
          {"material", 0}});
  w.node({{"children", {1}}, {"translation", {1, 2, 3}}, {"mesh", 0}});
  w.node({{"rotation", {0, 0, 0, 1}}, {"scale", {2, 2, 2}}, {"mesh", 0}});
  w.doc["scenes"] = {{{"nodes", {0}}}};
  w.doc["scene"] = 0;
  w.doc["textures"] = {{{"source", w.pngImage(png(4, 4, 4, 9))}}};
  w.doc["materials"] = {
      {{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}, {"alphaMode", "MASK"}}};
  return w;
}

TEST(MalformedGltf, RandomMutationsOfAGlbThrowOrLoad) {
  const std::vector<std::uint8_t> original = richFile().glb();
  ASSERT_EQ(loadGltfFromMemory(original, "rich.glb").triangleCount(), 4u);
  // std::mt19937's sequence is fixed by the standard (its distributions are not), so the
  // mutants are the same everywhere.
  std::mt19937 rng(20240607);
  const auto below = [&](std::size_t n) { return std::size_t(rng() % n); };
  std::vector<std::size_t> digits;  // JSON digits: changing one keeps the chunk's length
  std::uint32_t jsonLength;
  std::memcpy(&jsonLength, &original[12], 4);
  for (std::size_t i = 20; i < 20 + jsonLength; ++i) {
    if (std::isdigit(original[i])) digits.push_back(i);
  }
  int loaded = 0, rejected = 0;
  constexpr int kMutants = 400;
  for (int m = 0; m < kMutants; ++m) {
    std::vector<std::uint8_t> bytes = original;
    switch (m % 4) {
      case 0:  // a few random bytes anywhere
        for (std::size_t k = 1 + below(4); k > 0; --k)
          bytes[below(bytes.size())] = std::uint8_t(rng());
        break;
      case 1:  // a number in the JSON (an index, count, offset or length)
        for (std::size_t k = 1 + below(2); k > 0; --k)
          bytes[digits[below(digits.size())]] = std::uint8_t('0' + below(10));
        break;
      case 2: {  // a 32-bit word set to an edge value
        static constexpr std::uint32_t kEdges[] = {0,          1,          0x7FFFFFFF,
                                                   0x80000000, 0xFFFFFFFF, 0x7FC00000};
        const std::uint32_t v = kEdges[below(std::size(kEdges))];
        std::memcpy(&bytes[below(bytes.size() / 4) * 4], &v, 4);
        break;
      }
      default:  // truncation
        bytes.resize(below(bytes.size()));
        break;
    }
    try {
      loadGltfFromMemory(bytes, "mutant.glb");
      ++loaded;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("mutant.glb"), std::string::npos) << e.what();
      ++rejected;
    }
  }
  // Both outcomes happen, so the mutants exercise validation and the success path alike.
  EXPECT_GT(loaded, 10);
  EXPECT_GT(rejected, 100);
  RecordProperty("loaded", loaded);
  RecordProperty("rejected", rejected);
}

// The scene shipped in the repository (scenes/steps.gltf), which the README's daemon and loader
// examples use: it must load in a fresh clone, with what scripts/make-demo-scene.py put in it.
TEST(ShippedScene, StepsLoads) {
  const fs::path path = fs::path(EPIVOL_SOURCE_DIR) / "scenes" / "steps.gltf";
  ASSERT_TRUE(fs::exists(path)) << path;
  const SceneData s = loadGltf(path);
  EXPECT_EQ(s.triangleCount(), 6u * 12u);
  EXPECT_EQ(s.materials.size(), 6u);
  EXPECT_TRUE(finiteBounds(s.worldBounds()));
  EXPECT_NEAR(s.worldBounds().max.y, 1.7, 1e-5);  // the green box's top
}

}  // namespace
}  // namespace epivol
