#pragma once
// A scene made resident on the GPU: one vertex buffer and one index buffer for all primitives,
// textures with mipmaps, and the draw list. World transforms stay in double on the CPU; each
// frame turns them into camera-relative float model-view matrices.
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "epivol/Renderer.h"
#include "epivol/Scene.h"
#include "gl/Objects.h"
#include "gl/Program.h"

namespace epivol {

class ResidentScene {
 public:
  explicit ResidentScene(const SceneData& scene);

  const SceneStats& stats() const { return stats_; }
  int instances() const { return static_cast<int>(draws_.size()); }

  // New world transforms, one per SceneData::instances entry in that order (an animation's
  // pose). Returns whether any changed. Throws epivol::Error on a count mismatch or NaN/Inf.
  bool setWorld(std::span<const glm::dmat4> worlds);

  // Issues every draw with `program` bound: per instance the camera-relative model-view
  // (viewRelative * (world - railCenter)), the normal matrix, and the material. `instances` is
  // the instance count of each draw (the number of views for layered rendering).
  void draw(const gl::Program& program, const glm::dmat4& viewRelative,
            const glm::dvec3& railCenter, int instances) const;

 private:
  struct Draw {
    GLsizei count;
    std::uint64_t firstIndex;
    GLint baseVertex;
    int material;
    glm::dmat4 world;
    int instance;  // index into SceneData::instances (draws are sorted by material)
  };
  gl::VertexArray vao_;
  gl::Buffer vertices_, indices_;
  std::vector<gl::Texture> textures_;
  gl::Texture white_;
  std::vector<Material> materials_;
  std::vector<Draw> draws_;
  SceneStats stats_;
};

}  // namespace epivol
