#include "epivol/Scene.h"

#include <algorithm>
#include <string_view>

#include <glm/gtc/matrix_transform.hpp>

#include "epivol/Error.h"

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
    // The indices, and the adjacency coverage extent reads (6 indices a triangle: ResidentScene).
    bytes += p.vertices.size() * sizeof(Vertex) + 3 * p.indices.size() * sizeof(std::uint32_t);
  }
  // Textures are sampled with a full mip chain, which adds a third to the base level.
  for (const Texture& t : textures) bytes += t.rgba.size() + t.rgba.size() / 3;
  std::vector<std::uint64_t> drawTriangles;
  for (const Instance& inst : instances)
    if (inst.primitive >= 0 && static_cast<std::size_t>(inst.primitive) < primitives.size())
      drawTriangles.push_back(primitives[static_cast<std::size_t>(inst.primitive)].indices.size() / 3);
  bytes += sampleCullBytes(drawTriangles);
  return bytes;
}

std::uint64_t sampleCullBytes(const std::vector<std::uint64_t>& drawTriangles) {
  // A workgroup's chunk words, count and draw; a draw's first workgroup, command and 12-texel table.
  constexpr std::uint64_t kGroupTriangles = 512, kGroupWords = 64 + 1 + 1, kDrawWords = 1 + 5 + 48;
  std::uint64_t triangles = 0, groups = 0;
  for (std::uint64_t t : drawTriangles) {
    triangles += t;
    groups += (t + kGroupTriangles - 1) / kGroupTriangles;
  }
  const std::uint64_t draws = drawTriangles.size();
  return 4 * (3 * std::max<std::uint64_t>(triangles, 1) + kGroupWords * std::max<std::uint64_t>(groups, 1) + 1 +
              kDrawWords * std::max<std::uint64_t>(draws, 1));
}

glm::dmat4 SceneNode::local() const {
  if (hasMatrix) return matrix;
  // T * R * S, in the order the loader always built it, so a scene's rest pose is unchanged.
  glm::dmat4 m = glm::translate(glm::dmat4(1.0), translation);
  m *= glm::mat4_cast(rotation);
  return glm::scale(m, scale);
}

namespace {

glm::dquat quatOf(const glm::dvec4& v) { return glm::dquat(v.w, v.x, v.y, v.z); }

// The channel's value at `t` (xyzw; w unused for translation and scale).
glm::dvec4 sampleChannel(const AnimationChannel& ch, double t) {
  const auto& times = ch.times;
  const bool cubic = ch.interpolation == AnimationInterpolation::CubicSpline;
  const auto value = [&](std::size_t k) { return ch.values[cubic ? 3 * k + 1 : k]; };
  if (t <= times.front()) return value(0);
  if (t >= times.back()) return value(times.size() - 1);
  // First key after t; t lies in [times[k], times[k + 1]).
  const std::size_t k1 = static_cast<std::size_t>(std::upper_bound(times.begin(), times.end(), t) - times.begin());
  const std::size_t k = k1 - 1;
  const double span = times[k1] - times[k];
  const double u = (t - times[k]) / span;
  const bool rotation = ch.path == AnimationPath::Rotation;
  switch (ch.interpolation) {
    case AnimationInterpolation::Step:
      return value(k);
    case AnimationInterpolation::Linear: {
      if (!rotation) return glm::mix(value(k), value(k1), u);
      const glm::dquat q = glm::slerp(quatOf(value(k)), quatOf(value(k1)), u);
      return {q.x, q.y, q.z, q.w};
    }
    case AnimationInterpolation::CubicSpline: {
      // glTF 2.0 appendix C: Hermite with tangents scaled by the key interval.
      const double u2 = u * u, u3 = u2 * u;
      const glm::dvec4 p0 = value(k), p1 = value(k1);
      const glm::dvec4 m0 = span * ch.values[3 * k + 2], m1 = span * ch.values[3 * k1];
      glm::dvec4 v = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 +
                     (u3 - u2) * m1;
      if (rotation) {
        const double len = glm::length(v);
        v = len > 1e-12 ? v / len : p0;
      }
      return v;
    }
  }
  return value(k);
}

}  // namespace

std::vector<glm::dmat4> poseInstances(const SceneData& scene, const Animation& animation,
                                      double seconds) {
  std::vector<SceneNode> nodes = scene.nodes;
  for (const AnimationChannel& ch : animation.channels) {
    SceneNode& n = nodes.at(static_cast<std::size_t>(ch.node));
    const glm::dvec4 v = sampleChannel(ch, seconds);
    switch (ch.path) {
      case AnimationPath::Translation:
        n.translation = glm::dvec3(v);
        break;
      case AnimationPath::Rotation: {
        const glm::dquat q = quatOf(v);
        const double len = glm::length(q);
        if (len > 1e-12) n.rotation = q / len;
        break;
      }
      case AnimationPath::Scale:
        n.scale = glm::dvec3(v);
        break;
    }
  }
  std::vector<glm::dmat4> world(nodes.size());
  std::vector<glm::dmat4> instances(scene.instances.size());
  for (std::size_t i = 0; i < scene.instances.size(); ++i) instances[i] = scene.instances[i].world;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const SceneNode& n = nodes[i];
    world[i] = n.parent < 0 ? n.local() : world[static_cast<std::size_t>(n.parent)] * n.local();
    for (int inst : n.instances) instances.at(static_cast<std::size_t>(inst)) = world[i];
  }
  return instances;
}

const Animation& findAnimation(const SceneData& scene, const std::string& name) {
  if (scene.animations.empty())
    throw Error("scene '" + scene.name + "' has no node animations");
  if (name.empty()) return scene.animations.front();
  std::string names;
  for (const Animation& a : scene.animations) {
    if (a.name == name) return a;
    names += (names.empty() ? "'" : ", '") + a.name + "'";
  }
  throw Error("scene '" + scene.name + "' has no animation '" + name + "' (it has " + names + ")");
}

SceneData loadSceneSpec(const std::string& spec, int detail) {
  constexpr std::string_view kBuiltin = "builtin:";
  if (spec.starts_with(kBuiltin)) return builtinScene(spec.substr(kBuiltin.size()), detail);
  return loadGltf(spec);
}

}  // namespace epivol
