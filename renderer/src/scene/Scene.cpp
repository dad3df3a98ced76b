#include "epivol/Scene.h"

#include <string_view>

namespace epivol {

void Bounds::extend(const glm::dvec3& p) {
  if (empty) {
    min = max = p;
    empty = false;
    return;
  }
  min = glm::min(min, p);
  max = glm::max(max, p);
}

std::uint64_t SceneData::triangleCount() const {
  std::uint64_t n = 0;
  for (const Instance& inst : instances) n += primitives[inst.primitive].indices.size() / 3;
  return n;
}

Bounds SceneData::worldBounds() const {
  // Every vertex goes through its instance's matrix: the box of a transformed local box would be
  // loose under rotation, and callers frame cameras and choose near/far from these bounds.
  Bounds b;
  for (const Instance& inst : instances) {
    for (const Vertex& v : primitives[inst.primitive].vertices) {
      b.extend(glm::dvec3(inst.world * glm::dvec4(glm::dvec3(v.position), 1.0)));
    }
  }
  return b;
}

std::uint64_t SceneData::estimatedGpuBytes() const {
  std::uint64_t bytes = 0;
  for (const Primitive& p : primitives) {
    bytes += p.vertices.size() * sizeof(Vertex) + p.indices.size() * sizeof(std::uint32_t);
  }
  // Textures are sampled with a full mip chain, which adds a third to the base level.
  for (const Texture& t : textures) bytes += t.rgba.size() + t.rgba.size() / 3;
  return bytes;
}

SceneData loadSceneSpec(const std::string& spec, int detail) {
  constexpr std::string_view kBuiltin = "builtin:";
  if (spec.starts_with(kBuiltin)) return builtinScene(spec.substr(kBuiltin.size()), detail);
  return loadGltf(spec);
}

}  // namespace epivol
