#pragma once
// Scenes on the CPU: what a glTF file or a procedural generator produces, before it is made
// resident on the GPU. Geometry keeps its local coordinates in float; node transforms stay in
// double so a scene far from the origin keeps its precision (rendering is camera-relative).
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace epivol {

struct Vertex {
  glm::vec3 position{0};
  glm::vec3 normal{0, 0, 1};
  glm::vec2 uv{0};
};

enum class AlphaMode { Opaque, Mask, Blend };

struct Material {
  std::string name;
  glm::vec4 baseColor{1, 1, 1, 1};  // linear factor
  int baseColorTexture = -1;         // index into SceneData::textures, -1 = none
  AlphaMode alphaMode = AlphaMode::Opaque;
  float alphaCutoff = 0.5f;          // Mask only; Blend is rendered as Mask at 0.5 (no sorting)
  bool doubleSided = false;
  // Blinn-Phong term for the view-dependent part of shading: from KHR_materials_specular when
  // present, else derived from metallic-roughness (see renderer/src/scene/GltfLoader.cpp).
  glm::vec3 specularColor{0.04f};
  float specularExponent = 32.0f;
};

// 8-bit RGBA texels, sRGB-encoded, rows top-down as in the image file (glTF UV (0,0) is the
// first texel of the first row).
struct Texture {
  std::string name;
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;
};

struct Primitive {
  std::vector<Vertex> vertices;
  std::vector<std::uint32_t> indices;  // always indexed after loading (3 per triangle)
  int material = 0;                    // index into SceneData::materials (always valid)
  glm::vec3 boundsMin{0}, boundsMax{0};  // local
};

// One placement of a primitive in the world (a glTF node's mesh, hierarchy flattened).
struct Instance {
  int primitive = 0;
  glm::dmat4 world{1.0};
};

struct Bounds {
  glm::dvec3 min{0}, max{0};
  bool empty = true;
  glm::dvec3 center() const { return (min + max) * 0.5; }
  glm::dvec3 size() const { return max - min; }
  void extend(const glm::dvec3& p);
};

// A camera that frames a scene well (an interior from inside, say), for default rails.
struct ViewHint {
  glm::dvec3 eye{0};
  glm::dvec3 target{0, 0, -1};
  double baseline = 0;  // the default rail's; 0: defaultBaseline (a tenth of the distance)
};

// The node hierarchy behind the instances, kept so animations can re-pose them. Nodes are in
// depth-first order from the scene roots, so a parent always comes before its children.
struct SceneNode {
  int parent = -1;             // index into SceneData::nodes, -1 for a root
  int gltfNode = -1;           // the node's index in the file (for messages)
  bool hasMatrix = false;      // a node given by "matrix" is not animatable (glTF 2.0 spec)
  glm::dmat4 matrix{1.0};      // used when hasMatrix
  glm::dvec3 translation{0.0};
  glm::dquat rotation{1.0, 0.0, 0.0, 0.0};  // unit, w first (glm order)
  glm::dvec3 scale{1.0};
  std::vector<int> instances;  // indices into SceneData::instances this node places
  glm::dmat4 local() const;
};

enum class AnimationPath { Translation, Rotation, Scale };
enum class AnimationInterpolation { Linear, Step, CubicSpline };

// One glTF animation channel with its sampler: key times (seconds, strictly increasing) and
// values (xyz, or the quaternion as x, y, z, w as in the file; CUBICSPLINE stores in-tangent,
// value, out-tangent per key).
struct AnimationChannel {
  int node = 0;  // index into SceneData::nodes
  AnimationPath path = AnimationPath::Translation;
  AnimationInterpolation interpolation = AnimationInterpolation::Linear;
  std::vector<double> times;
  std::vector<glm::dvec4> values;
};

struct Animation {
  std::string name;  // "" when the file gives none
  std::vector<AnimationChannel> channels;
  double start = 0, end = 0;  // first and last key time over all channels
};

struct SceneData {
  std::string name;
  std::optional<ViewHint> viewHint;  // set by procedural scenes; none for files
  std::vector<Primitive> primitives;
  std::vector<Instance> instances;
  std::vector<Material> materials;  // at least one (a default grey one when the file has none)
  std::vector<Texture> textures;
  std::vector<SceneNode> nodes;        // glTF files only; empty for procedural scenes
  std::vector<Animation> animations;   // glTF node animations (translation, rotation, scale)

  std::uint64_t triangleCount() const;  // over instances
  Bounds worldBounds() const;           // over instances, in double
  // Vertex, index, adjacency, texture and sample culling bytes once resident (ResidentScene).
  std::uint64_t estimatedGpuBytes() const;
};

// Sample culling's buffers for draws of these triangle counts (ResidentScene::cullToSamples):
// the list, 12 bytes a triangle; per workgroup of 512 triangles its chunks' words, count and
// draw; per draw its first workgroup, an indirect command and its table (192 bytes).
std::uint64_t sampleCullBytes(const std::vector<std::uint64_t>& drawTriangles);

// Every instance's world transform with `animation` evaluated at `seconds` (clamped to the
// animation's key range; LINEAR lerps, rotations slerp, STEP holds, CUBICSPLINE is Hermite), in
// the order of SceneData::instances. Nodes no channel targets keep their rest transform.
std::vector<glm::dmat4> poseInstances(const SceneData& scene, const Animation& animation,
                                      double seconds);
// The animation called `name`, or the first one when `name` is empty; throws epivol::Error
// listing the names the scene has.
const Animation& findAnimation(const SceneData& scene, const std::string& name);

// Loads a .gltf (with its external or data-URI buffers and images) or .glb file. Throws
// epivol::Error naming the file and the problem for anything malformed: bad JSON or wrong JSON
// types, missing buffers or images, out-of-range accessors or indices, NaN/Inf positions, cyclic
// or multiply-parented nodes, non-triangle primitives only, etc. Never crashes on bad input.
SceneData loadGltf(const std::filesystem::path& path);
// The same from memory: `bytes` is a .glb, or .gltf JSON whose external URIs resolve under
// baseDir (empty baseDir: external URIs are refused). `name` is used in error messages.
SceneData loadGltfFromMemory(std::span<const std::uint8_t> bytes, const std::string& name,
                             const std::filesystem::path& baseDir = {});

// Procedural scenes needing no files: "atrium" (the default, an architectural interior in the
// spirit of the thesis's Sponza; detail 0..4 scales it by subdivision from about 20k to over 1M
// triangles) and "cube". Throws epivol::Error for an unknown name or a detail out of range.
SceneData builtinScene(const std::string& name, int detail = 1);
std::vector<std::string> builtinSceneNames();

// "builtin:NAME" -> builtinScene(NAME, detail); anything else is a path for loadGltf.
SceneData loadSceneSpec(const std::string& spec, int detail = 1);

}  // namespace epivol
