// glTF 2.0 loading. tinygltf parses the JSON and fetches buffers and image bytes; everything it
// hands back (indices, counts, byte ranges, numbers) is treated as untrusted and checked here
// before use, with 64-bit arithmetic, so a malformed file fails with an epivol::Error that names
// the file and the problem instead of crashing or reading out of bounds.
// Node animations (translation, rotation, scale) are read and checked like geometry; posing
// happens in Scene.cpp. Not read: skins, morph targets (weights channels are skipped), cameras,
// sparse accessors (refused), texture transforms, and every texture but base colour.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <functional>
#include <optional>
#include <set>
#include <string_view>

#include <nlohmann/json.hpp>

#include <stb_image.h>
#include <tiny_gltf.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "epivol/Error.h"
#include "epivol/Scene.h"

namespace epivol {
namespace {

// Decoded images are kept to what a GL texture can hold and to 256 MiB of RGBA8, so a small
// compressed file cannot make us allocate gigabytes.
constexpr int kMaxImageSide = 16384;
constexpr std::uint64_t kMaxImagePixels = std::uint64_t{1} << 26;
constexpr float kMinSpecularExponent = 1.0f;
constexpr float kMaxSpecularExponent = 2048.0f;

std::uint32_t readU32(std::span<const std::uint8_t> bytes, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, bytes.data() + at, 4);
  return v;  // GLB is little-endian, as is every platform Epivol builds for
}

// Stops the first malformed thing with a message that carries the file's name.
class FileErrors {
 public:
  explicit FileErrors(std::string file) : file_(std::move(file)) {}
  [[noreturn]] void operator()(const std::string& problem) const {
    throw Error(file_ + ": " + problem);
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

// tinygltf 2.7.0 checks the BIN chunk's length against the file size without counting the
// chunk's own 8-byte header, so a chunk that claims to run to the end of the file passes and its
// buffer is copied from past the end. The chunk layout is therefore checked here first.
void checkGlbLayout(std::span<const std::uint8_t> bytes, const FileErrors& fail) {
  constexpr std::uint32_t kJson = 0x4E4F534A, kBin = 0x004E4942;
  if (bytes.size() < 12) fail("truncated GLB: shorter than the 12-byte header");
  if (const std::uint32_t version = readU32(bytes, 4); version != 2) {
    fail("GLB version " + std::to_string(version) + " is not 2");
  }
  const std::uint64_t length = readU32(bytes, 8);
  if (length > bytes.size()) {
    fail("truncated GLB: the header says " + std::to_string(length) + " bytes, the file has " +
         std::to_string(bytes.size()));
  }
  if (length < bytes.size()) {
    fail("GLB header says " + std::to_string(length) + " bytes but the file has " +
         std::to_string(bytes.size()) + " (trailing data)");
  }
  std::uint64_t pos = 12;
  for (int chunk = 0; pos < length; ++chunk) {
    if (length - pos < 8)
      fail("truncated GLB: chunk " + std::to_string(chunk) + " header is cut off");
    const std::uint64_t chunkLength = readU32(bytes, pos);
    const std::uint32_t type = readU32(bytes, pos + 4);
    if (chunkLength > length - pos - 8) {
      fail("truncated GLB: chunk " + std::to_string(chunk) + " (" + std::to_string(chunkLength) +
           " bytes) runs past the end of the file");
    }
    if (chunk == 0 && type != kJson) fail("GLB's first chunk is not JSON");
    if (chunk == 1 && type != kBin) fail("GLB's second chunk is not BIN");
    pos += 8 + chunkLength;
  }
  if (pos == 12) fail("GLB has no JSON chunk");
}

// tinygltf reads external files through these, so a file loaded from memory without a base
// folder cannot reach the file system, and no load falls back to the working directory (which
// tinygltf searches after the base folder).
struct FileAccess {
  std::string baseDir;  // empty: external URIs refused
};

// A URI resolves only to a regular file inside the glTF's own folder once every "..", "." and
// symlink is resolved: a string-prefix test would let "../" or a symlink read outside it (and
// outside a daemon's scene root).
bool fileExists(const std::string& path, void* user) {
  const std::string& dir = static_cast<const FileAccess*>(user)->baseDir;
  if (dir.empty()) return false;
  std::error_code ec;
  const auto base = std::filesystem::weakly_canonical(dir, ec);
  if (ec) return false;
  const auto file = std::filesystem::weakly_canonical(path, ec);
  if (ec) return false;
  const auto [b, f] = std::mismatch(base.begin(), base.end(), file.begin(), file.end());
  return b == base.end() && f != file.end() && std::filesystem::is_regular_file(file, ec);
}

std::string expandFilePath(const std::string& path, void*) { return path; }

bool readWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path,
                   void* user) {
  return fileExists(path, user) && tinygltf::ReadWholeFile(out, err, path, nullptr);
}

bool refuseWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err = "writing is not supported";
  return false;
}

// Image bytes from URIs (data or external), by image index. Decoding waits until we know which
// images are base colour textures; images in bufferViews are read later from checked ranges
// because tinygltf hands them over without checking the view against its buffer.
using EncodedImages = std::map<int, std::vector<std::uint8_t>>;

bool keepEncodedImage(tinygltf::Image* image, int index, std::string*, std::string*, int, int,
                      const unsigned char* bytes, int size, void* user) {
  if (image->bufferView < 0 && bytes && size > 0) {
    (*static_cast<EncodedImages*>(user))[index].assign(bytes, bytes + size);
  }
  return true;
}

int componentSize(int componentType) {
  switch (componentType) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

// Which component types an attribute may use (glTF 2.0 spec, "Meshes", without
// KHR_mesh_quantization).
enum class Semantic { Position, Normal, TexCoord, Index, AnimationInput, AnimationOutput };

bool allowedComponent(Semantic s, int type, bool normalized) {
  switch (s) {
    case Semantic::Position:
    case Semantic::Normal:
    case Semantic::AnimationInput:
    case Semantic::AnimationOutput:  // normalized integer rotations are not supported
      return type == TINYGLTF_COMPONENT_TYPE_FLOAT;
    case Semantic::TexCoord:
      return type == TINYGLTF_COMPONENT_TYPE_FLOAT ||
             (normalized && (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                             type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT));
    case Semantic::Index:
      return type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
             type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
             type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  }
  return false;
}

// An accessor whose every element is known to lie inside its buffer.
struct AccessorView {
  const std::uint8_t* data = nullptr;
  std::size_t count = 0;
  std::size_t stride = 0;
  int componentType = 0;
  bool normalized = false;

  // Component c of element i, as a float (normalized integers mapped to [0, 1]).
  float component(std::size_t i, int c) const {
    const std::uint8_t* p = data + i * stride + c * componentSize(componentType);
    switch (componentType) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return *p / 255.0f;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        return v / 65535.0f;
      }
      default: {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      }
    }
  }

  std::uint32_t index(std::size_t i) const {
    const std::uint8_t* p = data + i * stride;
    switch (componentType) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return *p;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        return v;
      }
      default: {
        std::uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
    }
  }
};

const char* semanticName(Semantic s) {
  switch (s) {
    case Semantic::Position:
      return "POSITION";
    case Semantic::Normal:
      return "NORMAL";
    case Semantic::TexCoord:
      return "TEXCOORD_0";
    case Semantic::Index:
      return "indices";
    case Semantic::AnimationInput:
      return "sampler input";
    case Semantic::AnimationOutput:
      return "sampler output";
  }
  return "";
}

// Blinn-Phong exponent for a glTF roughness: alpha = roughness^2 (the glTF/Disney remapping),
// and n = 2/alpha^2 - 2 gives a Blinn-Phong lobe as wide as a Beckmann lobe of that alpha
// (Walter et al. 2007); clamped so rough surfaces keep a lobe and mirrors stay finite.
float specularExponentFromRoughness(double roughness) {
  const double alpha2 = std::pow(roughness, 4.0);
  if (alpha2 < 2.0 / (kMaxSpecularExponent + 2.0)) return kMaxSpecularExponent;
  return std::clamp(static_cast<float>(2.0 / alpha2 - 2.0), kMinSpecularExponent,
                    kMaxSpecularExponent);
}

class Loader {
 public:
  Loader(const tinygltf::Model& model, const FileErrors& fail, const EncodedImages& images)
      : m_(model), fail_(fail), encodedImages_(images) {}

  SceneData load() {
    out_.name = std::filesystem::path(fail_.file()).stem().string();
    checkRequiredExtensions();
    flattenNodes();
    readAnimations();
    if (out_.triangleCount() == 0) {
      fail_(
          "no triangles: the scene has no triangle primitives (only points or lines, or no "
          "meshes)");
    }
    if (out_.materials.empty()) defaultMaterial();
    return std::move(out_);
  }

 private:
  template <class T>
  const T& checked(const std::vector<T>& items, int index, const std::string& kind,
                   const std::string& user) const {
    if (index < 0 || static_cast<std::size_t>(index) >= items.size()) {
      fail_(kind + " index " + std::to_string(index) + " out of range (the file has " +
            std::to_string(items.size()) + "), used by " + user);
    }
    return items[static_cast<std::size_t>(index)];
  }

  void checkRequiredExtensions() const {
    for (const std::string& ext : m_.extensionsRequired) {
      if (ext != "KHR_materials_specular") fail_("requires unsupported extension " + ext);
    }
  }

  // --- nodes ------------------------------------------------------------------------------

  void flattenNodes() {
    const std::size_t n = m_.nodes.size();
    std::vector<int> parent(n, -1);
    for (std::size_t i = 0; i < n; ++i) {
      const std::string user = "node " + std::to_string(i);
      for (int child : m_.nodes[i].children) {
        checked(m_.nodes, child, "child node", user);
        if (parent[child] != -1) {
          fail_("node " + std::to_string(child) + " has two parents (nodes " +
                std::to_string(parent[child]) + " and " + std::to_string(i) + ")");
        }
        parent[child] = static_cast<int>(i);
      }
    }
    // With at most one parent each, a node that no parentless node reaches lies on a cycle or
    // hangs below one.
    std::vector<char> reached(n, 0);
    std::vector<int> stack;
    for (std::size_t i = 0; i < n; ++i) {
      if (parent[i] == -1) stack.push_back(static_cast<int>(i));
    }
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      reached[i] = 1;
      for (int child : m_.nodes[i].children) stack.push_back(child);
    }
    if (auto it = std::find(reached.begin(), reached.end(), 0); it != reached.end()) {
      fail_("cyclic node hierarchy: node " + std::to_string(it - reached.begin()) +
            " is its own ancestor or descends from a cycle");
    }

    // (glTF node, parent's world, parent's index in out_.nodes)
    struct Todo {
      int index;
      glm::dmat4 parentWorld;
      int parentNode;
    };
    std::vector<Todo> todo;
    for (int root : sceneRoots(parent)) todo.push_back({root, glm::dmat4(1.0), -1});
    nodeIndex_.assign(n, -1);
    while (!todo.empty()) {
      const auto [index, parentWorld, parentNode] = todo.back();
      todo.pop_back();
      const tinygltf::Node& node = m_.nodes[index];
      SceneNode sn = localTransform(node, index);
      sn.parent = parentNode;
      sn.gltfNode = index;
      const glm::dmat4 world = parentWorld * sn.local();
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) {
          if (!std::isfinite(world[c][r])) {
            fail_("node " + std::to_string(index) + " world transform is not finite (NaN/Inf)");
          }
        }
      }
      if (node.mesh != -1) {
        for (int prim : meshPrimitives(node.mesh, "node " + std::to_string(index))) {
          sn.instances.push_back(static_cast<int>(out_.instances.size()));
          out_.instances.push_back({prim, world});
        }
      }
      const int self = static_cast<int>(out_.nodes.size());
      nodeIndex_[index] = self;
      out_.nodes.push_back(std::move(sn));
      for (int child : node.children) todo.push_back({child, world, self});
    }
  }

  // The default scene's roots, or every parentless node when the file names no scene.
  std::vector<int> sceneRoots(const std::vector<int>& parent) const {
    std::vector<int> roots;
    if (m_.defaultScene == -1) {
      for (std::size_t i = 0; i < parent.size(); ++i) {
        if (parent[i] == -1) roots.push_back(static_cast<int>(i));
      }
      return roots;
    }
    const tinygltf::Scene& scene = checked(m_.scenes, m_.defaultScene, "scene", "'scene'");
    std::vector<char> listed(m_.nodes.size(), 0);
    for (int root : scene.nodes) {
      checked(m_.nodes, root, "node", "scene " + std::to_string(m_.defaultScene));
      if (parent[root] != -1) {
        fail_("scene root node " + std::to_string(root) + " is a child of node " +
              std::to_string(parent[root]) + " (two parents)");
      }
      if (listed[root]) fail_("scene lists node " + std::to_string(root) + " twice");
      listed[root] = 1;
      roots.push_back(root);
    }
    return roots;
  }

  SceneNode localTransform(const tinygltf::Node& node, int index) const {
    const std::string who = "node " + std::to_string(index);
    auto numbers = [&](const std::vector<double>& v, std::size_t want, const char* what) {
      if (!v.empty() && v.size() != want) {
        fail_(who + " " + what + " has " + std::to_string(v.size()) + " numbers, not " +
              std::to_string(want));
      }
      for (double x : v) {
        if (!std::isfinite(x)) fail_(who + " " + what + " is not finite (NaN/Inf)");
      }
      return !v.empty();
    };
    SceneNode sn;
    if (numbers(node.matrix, 16, "matrix")) {
      sn.hasMatrix = true;
      sn.matrix = glm::make_mat4(node.matrix.data());
      return sn;
    }
    if (numbers(node.translation, 3, "translation")) sn.translation = glm::make_vec3(node.translation.data());
    if (numbers(node.rotation, 4, "rotation")) {
      const auto& q = node.rotation;  // glTF order is x, y, z, w
      const glm::dquat rotation(q[3], q[0], q[1], q[2]);
      const double length = glm::length(rotation);
      if (!(length > 1e-12) || !std::isfinite(length))
        fail_(who + " rotation quaternion has zero length");
      sn.rotation = rotation / length;
    }
    if (numbers(node.scale, 3, "scale")) sn.scale = glm::make_vec3(node.scale.data());
    return sn;
  }

  // --- animations -------------------------------------------------------------------------

  // Channels that target nodes outside the default scene, or morph weights, are skipped: they
  // cannot move anything we draw.
  void readAnimations() {
    for (std::size_t a = 0; a < m_.animations.size(); ++a) {
      const tinygltf::Animation& ga = m_.animations[a];
      const std::string who = "animation " + std::to_string(a);
      Animation anim;
      anim.name = ga.name;
      bool first = true;
      for (std::size_t c = 0; c < ga.channels.size(); ++c) {
        const tinygltf::AnimationChannel& gc = ga.channels[c];
        const std::string where = who + " channel " + std::to_string(c);
        if (gc.target_path == "weights") continue;
        AnimationChannel ch;
        if (gc.target_path == "translation") ch.path = AnimationPath::Translation;
        else if (gc.target_path == "rotation") ch.path = AnimationPath::Rotation;
        else if (gc.target_path == "scale") ch.path = AnimationPath::Scale;
        else fail_(where + " has an unknown target path '" + gc.target_path + "'");
        checked(m_.nodes, gc.target_node, "node", where);
        const int node = nodeIndex_[static_cast<std::size_t>(gc.target_node)];
        if (node < 0) continue;
        if (out_.nodes[node].hasMatrix)
          fail_(where + " animates node " + std::to_string(gc.target_node) +
                ", which has a matrix (the glTF spec forbids animating it)");
        ch.node = node;
        const tinygltf::AnimationSampler& gs = checked(ga.samplers, gc.sampler, "sampler", where);
        if (gs.interpolation == "LINEAR" || gs.interpolation.empty())
          ch.interpolation = AnimationInterpolation::Linear;
        else if (gs.interpolation == "STEP") ch.interpolation = AnimationInterpolation::Step;
        else if (gs.interpolation == "CUBICSPLINE") ch.interpolation = AnimationInterpolation::CubicSpline;
        else fail_(where + " has an unknown interpolation '" + gs.interpolation + "'");

        const AccessorView in = accessor(gs.input, Semantic::AnimationInput, TINYGLTF_TYPE_SCALAR, where);
        const int components = ch.path == AnimationPath::Rotation ? 4 : 3;
        const AccessorView out = accessor(gs.output, Semantic::AnimationOutput,
                                          components == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3, where);
        if (in.count == 0) fail_(where + " sampler has no keys");
        const std::size_t perKey = ch.interpolation == AnimationInterpolation::CubicSpline ? 3 : 1;
        if (out.count != in.count * perKey)
          fail_(where + " sampler has " + std::to_string(in.count) + " key times but " +
                std::to_string(out.count) + " values (expected " + std::to_string(in.count * perKey) + ")");
        for (std::size_t i = 0; i < in.count; ++i) {
          const double t = in.component(i, 0);
          if (!std::isfinite(t)) fail_(where + " key time " + std::to_string(i) + " is not finite");
          if (!ch.times.empty() && !(t > ch.times.back()))
            fail_(where + " key times are not strictly increasing at key " + std::to_string(i));
          ch.times.push_back(t);
        }
        for (std::size_t i = 0; i < out.count; ++i) {
          glm::dvec4 v(0.0);
          for (int k = 0; k < components; ++k) {
            v[k] = out.component(i, k);
            if (!std::isfinite(v[k])) fail_(where + " value " + std::to_string(i) + " is not finite");
          }
          ch.values.push_back(v);
        }
        anim.start = first ? ch.times.front() : std::min(anim.start, ch.times.front());
        anim.end = first ? ch.times.back() : std::max(anim.end, ch.times.back());
        first = false;
        anim.channels.push_back(std::move(ch));
      }
      if (!anim.channels.empty()) out_.animations.push_back(std::move(anim));
    }
  }

  // --- meshes -----------------------------------------------------------------------------

  // Indices into out_.primitives of a mesh's triangle primitives, converted on first use.
  const std::vector<int>& meshPrimitives(int meshIndex, const std::string& user) {
    const tinygltf::Mesh& mesh = checked(m_.meshes, meshIndex, "mesh", user);
    auto [it, inserted] = meshes_.try_emplace(meshIndex);
    if (!inserted) return it->second;
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      const std::string where =
          "mesh " + std::to_string(meshIndex) + " primitive " + std::to_string(p);
      if (auto prim = convertPrimitive(mesh.primitives[p], where)) {
        it->second.push_back(static_cast<int>(out_.primitives.size()));
        out_.primitives.push_back(std::move(*prim));
      }
    }
    return it->second;
  }

  // Checks an accessor's type, component type and byte range against its bufferView and
  // buffer, all in 64-bit with overflow checks, before anything reads through it.
  AccessorView accessor(int index, Semantic semantic, int type, const std::string& where) const {
    const std::string who =
        "accessor " + std::to_string(index) + " (" + where + " " + semanticName(semantic) + ")";
    const tinygltf::Accessor& a =
        checked(m_.accessors, index, "accessor", where + " " + semanticName(semantic));
    if (a.sparse.isSparse) fail_(who + " is sparse, which is not supported");
    if (a.type != type) fail_(who + " has the wrong type for " + semanticName(semantic));
    if (!allowedComponent(semantic, a.componentType, a.normalized)) {
      fail_(who + " has a bad component type " + std::to_string(a.componentType) +
            (a.normalized ? " (normalized)" : ""));
    }
    if (a.bufferView < 0) fail_(who + " has no bufferView");
    const std::span<const std::uint8_t> view = bufferView(a.bufferView, who);
    const tinygltf::BufferView& bv = m_.bufferViews[a.bufferView];

    const std::uint64_t elementSize =
        std::uint64_t(componentSize(a.componentType)) * tinygltf::GetNumComponentsInType(a.type);
    const std::uint64_t stride = bv.byteStride ? bv.byteStride : elementSize;
    if (stride < elementSize) {
      fail_(who + " elements (" + std::to_string(elementSize) + " bytes) overlap: byteStride " +
            std::to_string(stride));
    }
    // glTF 2.0 3.6.2.4: offsets and strides are multiples of the component size.
    const std::uint64_t component = componentSize(a.componentType);
    if ((std::uint64_t(a.byteOffset) + bv.byteOffset) % component != 0 || stride % component != 0) {
      fail_(who + " is misaligned: byteOffset " + std::to_string(a.byteOffset) +
            " in bufferView " + std::to_string(a.bufferView) + " (at " +
            std::to_string(bv.byteOffset) + "), stride " + std::to_string(stride) +
            ", not multiples of its " + std::to_string(component) + "-byte components");
    }
    std::uint64_t end = 0;
    if (a.count > 0) {
      std::uint64_t span;
      if (__builtin_mul_overflow(std::uint64_t(a.count - 1), stride, &span) ||
          __builtin_add_overflow(span, elementSize, &span) ||
          __builtin_add_overflow(span, std::uint64_t(a.byteOffset), &end)) {
        fail_(who + " byte range overflows (count " + std::to_string(a.count) + ")");
      }
    }
    if (end > view.size() || a.byteOffset > view.size()) {
      fail_(who + " (count " + std::to_string(a.count) + ", offset " +
            std::to_string(a.byteOffset) + ") needs " + std::to_string(end) +
            " bytes: exceeds bufferView " + std::to_string(a.bufferView) + " of " +
            std::to_string(view.size()) + " bytes");
    }
    return {view.data() + a.byteOffset, a.count, static_cast<std::size_t>(stride), a.componentType,
            a.normalized};
  }

  std::span<const std::uint8_t> bufferView(int index, const std::string& user) const {
    const tinygltf::BufferView& bv = checked(m_.bufferViews, index, "bufferView", user);
    const tinygltf::Buffer& buffer =
        checked(m_.buffers, bv.buffer, "buffer", "bufferView " + std::to_string(index));
    std::uint64_t end;
    if (__builtin_add_overflow(std::uint64_t(bv.byteOffset), std::uint64_t(bv.byteLength), &end) ||
        end > buffer.data.size()) {
      fail_("bufferView " + std::to_string(index) + " (offset " + std::to_string(bv.byteOffset) +
            ", length " + std::to_string(bv.byteLength) + ") exceeds buffer " +
            std::to_string(bv.buffer) + " of " + std::to_string(buffer.data.size()) +
            " bytes (buffer too short)");
    }
    return {buffer.data.data() + bv.byteOffset, static_cast<std::size_t>(bv.byteLength)};
  }

  // Reads N floats per vertex into each vertex's field, rejecting NaN/Inf.
  template <int N, class Field>
  void readAttribute(const AccessorView& view, Semantic semantic, const std::string& where,
                     std::vector<Vertex>& vertices, Field field) const {
    if (view.count != vertices.size()) {
      fail_(where + " " + semanticName(semantic) + " has " + std::to_string(view.count) +
            " elements but POSITION has " + std::to_string(vertices.size()) +
            " (attribute count mismatch)");
    }
    for (std::size_t i = 0; i < view.count; ++i) {
      auto& value = vertices[i].*field;
      for (int c = 0; c < N; ++c) {
        value[c] = view.component(i, c);
        if (!std::isfinite(value[c])) {
          fail_(where + " " + semanticName(semantic) + " is not finite (NaN/Inf) at vertex " +
                std::to_string(i));
        }
      }
    }
  }

  std::optional<Primitive> convertPrimitive(const tinygltf::Primitive& gp,
                                            const std::string& where) {
    switch (gp.mode) {
      case TINYGLTF_MODE_TRIANGLES:
      case TINYGLTF_MODE_TRIANGLE_STRIP:
      case TINYGLTF_MODE_TRIANGLE_FAN:
        break;
      case TINYGLTF_MODE_POINTS:
      case TINYGLTF_MODE_LINE:
      case TINYGLTF_MODE_LINE_LOOP:
      case TINYGLTF_MODE_LINE_STRIP:
        return std::nullopt;  // nothing to shade
      default:
        fail_(where + " has an unknown primitive mode " + std::to_string(gp.mode));
    }
    const auto attribute = [&](const char* name) {
      const auto it = gp.attributes.find(name);
      return it == gp.attributes.end() ? -1 : it->second;
    };
    const int positions = attribute("POSITION");
    if (positions < 0) fail_(where + " has no POSITION attribute");

    Primitive prim;
    const AccessorView pv = accessor(positions, Semantic::Position, TINYGLTF_TYPE_VEC3, where);
    if (pv.count > std::numeric_limits<std::uint32_t>::max()) {
      fail_(where + " has more vertices than 32-bit indices can address");
    }
    prim.vertices.resize(pv.count);
    readAttribute<3>(pv, Semantic::Position, where, prim.vertices, &Vertex::position);
    const int normals = attribute("NORMAL");
    if (normals >= 0) {
      readAttribute<3>(accessor(normals, Semantic::Normal, TINYGLTF_TYPE_VEC3, where),
                       Semantic::Normal, where, prim.vertices, &Vertex::normal);
      for (Vertex& v : prim.vertices) {
        const float len = glm::length(v.normal);
        v.normal = len > 0.0f ? v.normal / len : glm::vec3(0, 0, 1);
      }
    }
    // Only TEXCOORD_0 is loaded: it is the only set base colour textures are read with here.
    if (const int uvs = attribute("TEXCOORD_0"); uvs >= 0) {
      readAttribute<2>(accessor(uvs, Semantic::TexCoord, TINYGLTF_TYPE_VEC2, where),
                       Semantic::TexCoord, where, prim.vertices, &Vertex::uv);
    }

    prim.indices = triangleIndices(gp, where, static_cast<std::uint32_t>(pv.count));
    if (prim.indices.empty()) return std::nullopt;
    if (normals < 0) generateSmoothNormals(prim);
    prim.material = gp.material == -1 ? defaultMaterial() : material(gp.material, where);
    prim.boundsMin = prim.boundsMax = prim.vertices.front().position;
    for (const Vertex& v : prim.vertices) {
      prim.boundsMin = glm::min(prim.boundsMin, v.position);
      prim.boundsMax = glm::max(prim.boundsMax, v.position);
    }
    return prim;
  }

  // The primitive's triangles as an index list (3 per triangle), strips and fans unrolled in
  // the order the glTF spec gives, which keeps their winding.
  std::vector<std::uint32_t> triangleIndices(const tinygltf::Primitive& gp,
                                             const std::string& where,
                                             std::uint32_t vertexCount) const {
    std::vector<std::uint32_t> source;
    if (gp.indices >= 0) {
      const AccessorView iv = accessor(gp.indices, Semantic::Index, TINYGLTF_TYPE_SCALAR, where);
      source.resize(iv.count);
      for (std::size_t i = 0; i < iv.count; ++i) {
        source[i] = iv.index(i);
        if (source[i] >= vertexCount) {
          fail_(where + " index " + std::to_string(i) + " is " + std::to_string(source[i]) +
                ", out of range for " + std::to_string(vertexCount) + " vertices");
        }
      }
    } else {
      source.resize(vertexCount);
      for (std::uint32_t i = 0; i < vertexCount; ++i) source[i] = i;
    }

    if (gp.mode == TINYGLTF_MODE_TRIANGLES) {
      if (source.size() % 3 != 0) {
        fail_(where + " has " + std::to_string(source.size()) +
              " triangle vertices, not a multiple of 3");
      }
      return source;
    }
    std::vector<std::uint32_t> out;
    if (source.size() < 3) return out;
    out.reserve((source.size() - 2) * 3);
    for (std::size_t i = 0; i + 2 < source.size(); ++i) {
      if (gp.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        const std::size_t odd = i % 2;
        out.insert(out.end(), {source[i], source[i + 1 + odd], source[i + 2 - odd]});
      } else {
        out.insert(out.end(), {source[i + 1], source[i + 2], source[0]});
      }
    }
    return out;
  }

  // Area-weighted: each triangle adds its unnormalized face normal (length = twice its area)
  // to its corners, so large faces dominate and slivers barely count.
  static void generateSmoothNormals(Primitive& prim) {
    std::vector<glm::vec3> sum(prim.vertices.size(), glm::vec3(0));
    for (std::size_t t = 0; t < prim.indices.size(); t += 3) {
      const std::uint32_t a = prim.indices[t], b = prim.indices[t + 1], c = prim.indices[t + 2];
      const glm::vec3 n = glm::cross(prim.vertices[b].position - prim.vertices[a].position,
                                     prim.vertices[c].position - prim.vertices[a].position);
      sum[a] += n;
      sum[b] += n;
      sum[c] += n;
    }
    for (std::size_t i = 0; i < sum.size(); ++i) {
      const float len = glm::length(sum[i]);
      prim.vertices[i].normal =
          len > 0.0f && std::isfinite(len) ? sum[i] / len : glm::vec3(0, 0, 1);
    }
  }

  // --- materials and textures ---------------------------------------------------------------

  int defaultMaterial() {
    if (defaultMaterial_ < 0) {
      Material grey;
      grey.name = "default";
      grey.baseColor = glm::vec4(0.8f, 0.8f, 0.8f, 1.0f);
      defaultMaterial_ = static_cast<int>(out_.materials.size());
      out_.materials.push_back(grey);
    }
    return defaultMaterial_;
  }

  int material(int index, const std::string& user) {
    const tinygltf::Material& gm = checked(m_.materials, index, "material", user);
    auto [it, inserted] = materials_.try_emplace(index, -1);
    if (inserted) {
      Material mat = convertMaterial(gm, "material " + std::to_string(index));
      it->second = static_cast<int>(out_.materials.size());
      out_.materials.push_back(std::move(mat));
    }
    return it->second;
  }

  double factor(double v, const std::string& what) const {
    if (!std::isfinite(v)) fail_(what + " is not finite (NaN/Inf)");
    return std::clamp(v, 0.0, 1.0);  // the spec's range; writers overshoot by rounding
  }

  Material convertMaterial(const tinygltf::Material& gm, const std::string& who) {
    Material mat;
    mat.name = gm.name;
    const tinygltf::PbrMetallicRoughness& pbr = gm.pbrMetallicRoughness;
    if (pbr.baseColorFactor.size() != 4) fail_(who + " baseColorFactor does not have 4 numbers");
    for (int c = 0; c < 4; ++c) {
      mat.baseColor[c] = float(factor(pbr.baseColorFactor[c], who + " baseColorFactor"));
    }
    if (pbr.baseColorTexture.index >= 0) {
      mat.baseColorTexture = texture(pbr.baseColorTexture.index, who);
    }
    if (gm.alphaMode == "OPAQUE") {
      mat.alphaMode = AlphaMode::Opaque;
    } else if (gm.alphaMode == "MASK") {
      mat.alphaMode = AlphaMode::Mask;
    } else if (gm.alphaMode == "BLEND") {
      mat.alphaMode = AlphaMode::Blend;
    } else {
      fail_(who + " has an unknown alphaMode '" + gm.alphaMode + "'");
    }
    if (!std::isfinite(gm.alphaCutoff) || gm.alphaCutoff < 0.0)
      fail_(who + " has a bad alphaCutoff");
    mat.alphaCutoff = float(gm.alphaCutoff);
    mat.doubleSided = gm.doubleSided;

    // Specular colour is the glTF Fresnel F0 (KHR_materials_specular's formula, which with the
    // extension absent is F0 = mix(0.04, baseColor, metallic)):
    //   F0 = mix(min(0.04 * specularColorFactor, 1) * specularFactor, baseColor, metallic).
    // 0.04 is the F0 of the default IOR 1.5; KHR_materials_ior is not read.
    const double metallic = factor(pbr.metallicFactor, who + " metallicFactor");
    const double roughness = factor(pbr.roughnessFactor, who + " roughnessFactor");
    glm::dvec3 specularColor(1.0);
    double specularFactor = 1.0;
    if (const auto ext = gm.extensions.find("KHR_materials_specular"); ext != gm.extensions.end()) {
      const tinygltf::Value& v = ext->second;
      const std::string what = who + " KHR_materials_specular";
      if (!v.IsObject()) fail_(what + " is not a JSON object (wrong JSON type)");
      if (v.Has("specularFactor")) {
        if (!v.Get("specularFactor").IsNumber()) fail_(what + " specularFactor is not a number");
        specularFactor = factor(v.Get("specularFactor").GetNumberAsDouble(), what);
      }
      if (v.Has("specularColorFactor")) {
        const tinygltf::Value& c = v.Get("specularColorFactor");
        if (c.ArrayLen() != 3) fail_(what + " specularColorFactor is not 3 numbers");
        for (int i = 0; i < 3; ++i) {
          if (!c.Get(i).IsNumber()) fail_(what + " specularColorFactor is not 3 numbers");
          specularColor[i] = c.Get(i).GetNumberAsDouble();
          if (!std::isfinite(specularColor[i]) || specularColor[i] < 0.0) {
            fail_(what + " specularColorFactor is negative or not finite");
          }
        }
      }
    }
    const glm::dvec3 dielectric = glm::min(0.04 * specularColor, glm::dvec3(1.0)) * specularFactor;
    mat.specularColor =
        glm::vec3(glm::mix(dielectric, glm::dvec3(glm::vec3(mat.baseColor)), metallic));
    mat.specularExponent = specularExponentFromRoughness(roughness);
    return mat;
  }

  int texture(int index, const std::string& user) {
    const tinygltf::Texture& gt = checked(m_.textures, index, "texture", user);
    const std::string who = "texture " + std::to_string(index);
    if (gt.source < 0) fail_(who + " has no image source");
    checked(m_.images, gt.source, "image", who);
    auto [it, inserted] = textures_.try_emplace(gt.source, -1);
    if (inserted) {
      Texture tex = decodeImage(gt.source);
      it->second = static_cast<int>(out_.textures.size());
      out_.textures.push_back(std::move(tex));
    }
    return it->second;
  }

  // Decodes to RGBA8 whatever the file stores (grey, grey+alpha, RGB, RGBA; 16-bit is reduced
  // to 8), keeping the sRGB encoding: stb_image converts channels but not colour spaces.
  Texture decodeImage(int index) const {
    const tinygltf::Image& image = m_.images[index];
    const std::string label =
        image.uri.starts_with("data:") || image.uri.empty() ? image.name : image.uri;
    const std::string who =
        "image " + std::to_string(index) + (label.empty() ? "" : " '" + label + "'");
    std::span<const std::uint8_t> bytes;
    if (image.bufferView >= 0) {
      bytes = bufferView(image.bufferView, who);
    } else if (const auto it = encodedImages_.find(index); it != encodedImages_.end()) {
      bytes = it->second;
    } else {
      fail_(who + " could not be read (missing file, or external URIs are refused here)");
    }
    if (bytes.empty() || bytes.size() > std::size_t(std::numeric_limits<int>::max())) {
      fail_(who + " has an unusable size of " + std::to_string(bytes.size()) + " bytes");
    }
    const int size = static_cast<int>(bytes.size());
    int w = 0, h = 0, channels = 0;
    if (!stbi_info_from_memory(bytes.data(), size, &w, &h, &channels)) {
      fail_(who + " failed to decode: " + stbi_failure_reason());
    }
    if (w < 1 || h < 1 || w > kMaxImageSide || h > kMaxImageSide ||
        std::uint64_t(w) * std::uint64_t(h) > kMaxImagePixels) {
      fail_(who + " is " + std::to_string(w) + " x " + std::to_string(h) +
            " pixels, too large to decode");
    }
    stbi_uc* pixels = stbi_load_from_memory(bytes.data(), size, &w, &h, &channels, 4);
    if (!pixels) fail_(who + " failed to decode: " + stbi_failure_reason());
    Texture tex;
    tex.name = label;
    tex.width = w;
    tex.height = h;
    tex.rgba.assign(pixels, pixels + std::size_t(w) * std::size_t(h) * 4);
    stbi_image_free(pixels);
    return tex;
  }

  const tinygltf::Model& m_;
  const FileErrors& fail_;
  const EncodedImages& encodedImages_;
  SceneData out_;
  std::map<int, std::vector<int>> meshes_;  // glTF mesh -> out_.primitives
  std::vector<int> nodeIndex_;  // glTF node -> index into out_.nodes, -1 when not in the scene
  std::map<int, int> materials_;            // glTF material -> out_.materials
  std::map<int, int> textures_;             // glTF image -> out_.textures
  int defaultMaterial_ = -1;
};

// tinygltf's messages are newline-separated and quote whole data URIs; keep them readable.
std::string oneLine(const std::string& text) {
  constexpr std::size_t kMaxLine = 160;
  std::string out;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    if (end > start) {
      if (!out.empty()) out += "; ";
      out += text.substr(start, std::min(end - start, kMaxLine));
      if (end - start > kMaxLine) out += "...";
    }
    start = end + 1;
  }
  return out;
}

// What tinygltf reads without a word: a negative index or offset (an index of -1 means "none"
// to it, an offset of -4 wraps or reads as 0) and a major version other than 2.
void checkRawJson(std::string_view text, const FileErrors& fail) {
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object()) return;  // tinygltf names the parse error
  if (const auto asset = doc.find("asset"); asset != doc.end() && asset->is_object()) {
    if (const auto version = asset->find("version");
        version != asset->end() && version->is_string()) {
      const std::string v = version->get<std::string>();
      if (!v.starts_with("2.")) fail("asset.version \"" + v + "\" is not glTF 2.x");
    }
  }
  static const std::set<std::string_view> kNonNegative{
      "byteOffset", "byteLength", "byteStride", "count",  "indices", "material",
      "bufferView", "buffer",     "mesh",       "source", "sampler", "index",
      "scene",      "texCoord",   "camera",     "skin"};
  std::function<void(const nlohmann::json&, const std::string&)> walk =
      [&](const nlohmann::json& node, const std::string& path) {
        if (node.is_object()) {
          for (const auto& [key, value] : node.items()) {
            const std::string at = path.empty() ? key : path + "." + key;
            if (kNonNegative.count(key) && value.is_number() && value.get<double>() < 0)
              fail(at + " must not be negative, got " + value.dump());
            walk(value, at);
          }
        } else if (node.is_array()) {
          for (std::size_t i = 0; i < node.size(); ++i)
            walk(node[i], path + "[" + std::to_string(i) + "]");
        }
      };
  walk(doc, "");
}

SceneData parse(std::span<const std::uint8_t> bytes, const FileErrors& fail,
                const std::filesystem::path& baseDir) {
  if (bytes.empty()) fail("empty file");
  if (bytes.size() > std::numeric_limits<std::uint32_t>::max()) fail("file is larger than 4 GiB");
  const bool glb = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  if (!glb && fail.file().ends_with(".glb")) fail("not a GLB file: bad magic (expected 'glTF')");
  if (glb) checkGlbLayout(bytes, fail);
  if (glb) {
    const std::uint32_t jsonLength = readU32(bytes, 12);  // checkGlbLayout checked the chunk
    checkRawJson({reinterpret_cast<const char*>(bytes.data()) + 20, jsonLength}, fail);
  } else {
    checkRawJson({reinterpret_cast<const char*>(bytes.data()), bytes.size()}, fail);
  }

  FileAccess access{baseDir.empty() ? std::string() : baseDir.string()};
  EncodedImages images;
  tinygltf::TinyGLTF gltf;
  gltf.SetFsCallbacks({&fileExists, &expandFilePath, &readWholeFile, &refuseWrite, &access});
  gltf.SetImageLoader(&keepEncodedImage, &images);
  tinygltf::Model model;
  std::string err, warn;
  const auto size = static_cast<unsigned int>(bytes.size());
  const bool ok =
      glb ? gltf.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), size, access.baseDir)
          : gltf.LoadASCIIFromString(&model, &err, &warn,
                                     reinterpret_cast<const char*>(bytes.data()), size,
                                     access.baseDir);
  // tinygltf reports some problems (wrong JSON types of optional members, misaligned chunks)
  // in `err` and still returns true; those are malformed files too.
  if (!ok || !err.empty()) {
    fail(err.empty() ? "glTF parse failed (bad JSON?)" : oneLine(err));
  }
  return Loader(model, fail, images).load();
}

}  // namespace

SceneData loadGltfFromMemory(std::span<const std::uint8_t> bytes, const std::string& name,
                             const std::filesystem::path& baseDir) {
  const FileErrors fail(name);
  try {
    return parse(bytes, fail, baseDir);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // tinygltf and nlohmann::json throw on a few inputs (and allocation can fail): same report.
    fail(std::string("glTF parse failed: ") + e.what());
  }
}

SceneData loadGltf(const std::filesystem::path& path) {
  const FileErrors fail(path.string());
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("cannot open file");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  if (in.bad()) fail("read error");
  const std::filesystem::path dir = path.parent_path();
  return loadGltfFromMemory(bytes, path.string(), dir.empty() ? "." : dir);
}

}  // namespace epivol
