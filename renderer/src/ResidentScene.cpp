#include "ResidentScene.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <string>

#include "epipolar/ThinGeometry.h"
#include "epipolar/VolumeContract.h"
#include "gl/Textures.h"
#include "epivol/Error.h"

namespace epivol {
namespace {
// The strip index has 21 bits of the edge flags' word.
constexpr std::size_t kMaxStrips = (std::size_t(1) << 21) - 1;

// glTF's default sampler: trilinear, repeating.
void setSampling(GLenum target) {
  glTexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  glTexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_REPEAT);
}
// sweep_select.comp.glsl reads a vertex as 8 floats.
static_assert(sizeof(Vertex) == 8 * sizeof(float));
// The vertex attributes of the bound vertex array, from the bound array buffer (Vertex).
void setVertexLayout() {
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        reinterpret_cast<void*>(offsetof(Vertex, position)));
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        reinterpret_cast<void*>(offsetof(Vertex, normal)));
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        reinterpret_cast<void*>(offsetof(Vertex, uv)));
}
// A compute pass run in the middle of another's set-up (single-pass acquisition has bound its
// nodes): the storage buffer bindings 0 .. count - 1 and the program as they were, put back when
// it goes.
class KeepStorageBindings {
 public:
  explicit KeepStorageBindings(GLuint count) : count_(count) {
    for (GLuint b = 0; b < count_; ++b) {
      glGetInteger64i_v(GL_SHADER_STORAGE_BUFFER_BINDING, b, &bound_[b][0]);
      glGetInteger64i_v(GL_SHADER_STORAGE_BUFFER_START, b, &bound_[b][1]);
      glGetInteger64i_v(GL_SHADER_STORAGE_BUFFER_SIZE, b, &bound_[b][2]);
    }
    glGetIntegerv(GL_CURRENT_PROGRAM, &program_);
  }
  KeepStorageBindings(const KeepStorageBindings&) = delete;
  KeepStorageBindings& operator=(const KeepStorageBindings&) = delete;
  ~KeepStorageBindings() {
    for (GLuint b = 0; b < count_; ++b) {
      const auto buffer = static_cast<GLuint>(bound_[b][0]);
      if (buffer != 0 && bound_[b][2] > 0)
        glBindBufferRange(GL_SHADER_STORAGE_BUFFER, b, buffer, static_cast<GLintptr>(bound_[b][1]),
                          static_cast<GLsizeiptr>(bound_[b][2]));
      else
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, b, buffer);
    }
    glUseProgram(static_cast<GLuint>(program_));
  }

 private:
  GLuint count_;
  GLint64 bound_[8][3] = {};
  GLint program_ = 0;
};
}  // namespace

ResidentScene::ResidentScene(const SceneData& scene) {
  if (scene.primitives.empty() || scene.instances.empty())
    throw Error("scene '" + scene.name + "' has no geometry to make resident");
  std::vector<GLint> baseVertex(scene.primitives.size());
  std::vector<std::uint64_t> firstIndex(scene.primitives.size());
  std::uint64_t nv = 0, ni = 0;
  for (size_t i = 0; i < scene.primitives.size(); ++i) {
    const Primitive& p = scene.primitives[i];
    if (p.indices.size() % 3 != 0)
      throw Error("scene '" + scene.name + "': primitive " + std::to_string(i) + " has " +
                  std::to_string(p.indices.size()) + " indices, not a multiple of 3");
    glm::vec3 extent(0.0f);
    for (const Vertex& v : p.vertices) extent = glm::max(extent, glm::abs(v.position));
    primitiveExtent_.push_back(extent);
    baseVertex[i] = static_cast<GLint>(nv);
    firstIndex[i] = ni;
    nv += scene.primitives[i].vertices.size();
    ni += scene.primitives[i].indices.size();
  }
  if (nv > 0x7fffffffull) throw Error("scene '" + scene.name + "' has too many vertices");

  glBindVertexArray(vao_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(nv * sizeof(Vertex)), nullptr,
               GL_STATIC_DRAW);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, indices_.id());
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(ni * sizeof(std::uint32_t)),
               nullptr, GL_STATIC_DRAW);
  std::vector<std::uint32_t> flags;  // of the swept triangles, in draw order (edgeFlags_)
  std::vector<std::uint32_t> adjacency;  // of the swept triangles, in draw order (adjacency_)
  std::vector<glm::vec4> strips;         // of the thin ones with strip lines, two texels each (edgeStrips_)
  for (size_t i = 0; i < scene.primitives.size(); ++i) {
    const auto& p = scene.primitives[i];
    glBufferSubData(GL_ARRAY_BUFFER, static_cast<GLintptr>(baseVertex[i] * sizeof(Vertex)),
                    static_cast<GLsizeiptr>(p.vertices.size() * sizeof(Vertex)),
                    p.vertices.data());
    // The triangles coverage extent may sweep (epipolar/ThinGeometry.h: those that may be a
    // thin object's, those with an open edge and those with a neighbour, where a contour may
    // be) last, in their order, so that the rest of each draw never goes near its geometry
    // shader; their open edges (bits 0-2), whether they may be thin (bit 3), which edges have a
    // neighbour (bits 4-6), which are creases (bits 8-10) and their strip lines (bits 11-31: 1 +
    // the index in edgeStrips_, 0 for none) go to the GPU, a word each, with their adjacency (each edge's
    // neighbour's far corner, 6 indices a triangle), from which selectSwept picks per source
    // camera those it sweeps; the corners of those that may be thin stay on the CPU for
    // --coverage auto's count.
    const std::vector<std::uint8_t> capable = thinCapable(p);
    const MeshEdges edges = meshEdges(p);
    const std::vector<StripLines> lines = thinStrips(p, capable);
    std::vector<std::uint32_t> ordered;
    ordered.reserve(p.indices.size());
    auto& corners = thinCorners_.emplace_back();
    edgeFlagBase_.push_back(static_cast<GLint>(flags.size()));
    for (int pass = 0; pass < 2; ++pass)
      for (size_t t = 0; t < capable.size(); ++t) {
        std::uint8_t neighbours = 0;
        for (int k = 0; k < 3; ++k)
          if (edges.opposite[3 * t + k] != kNoNeighbour) neighbours |= static_cast<std::uint8_t>(16u << k);
        if ((capable[t] != 0 || edges.open[t] != 0 || neighbours != 0) != (pass == 1)) continue;
        for (int k = 0; k < 3; ++k) ordered.push_back(p.indices[3 * t + k]);
        if (pass == 0) continue;
        std::uint32_t strip = 0;  // 1 + its index in edgeStrips_, 0 for none
        if (lines[t].a != lines[t].b && strips.size() / 2 < kMaxStrips) {
          strips.push_back(lines[t].a);
          strips.push_back(lines[t].b);
          strip = static_cast<std::uint32_t>(strips.size() / 2);
        }
        flags.push_back(edges.open[t] | (capable[t] != 0 ? 8u : 0u) | neighbours |
                        (static_cast<std::uint32_t>(edges.crease[t]) << 8) | (strip << 11));
        for (int k = 0; k < 3; ++k) {
          const std::uint32_t far = edges.opposite[3 * t + k];
          adjacency.push_back(p.indices[3 * t + k]);
          adjacency.push_back(far != kNoNeighbour ? far : p.indices[3 * t + k]);
        }
        if (capable[t] != 0)
          for (int k = 0; k < 3; ++k) corners.push_back(p.vertices[p.indices[3 * t + k]].position);
      }
    sweptCount_.push_back(static_cast<GLsizei>(flags.size() - static_cast<size_t>(edgeFlagBase_.back())));
    glBufferSubData(GL_ELEMENT_ARRAY_BUFFER,
                    static_cast<GLintptr>(firstIndex[i] * sizeof(std::uint32_t)),
                    static_cast<GLsizeiptr>(ordered.size() * sizeof(std::uint32_t)), ordered.data());
  }
  if (flags.empty()) flags.push_back(0);  // a buffer texture needs storage
  glBindBuffer(GL_TEXTURE_BUFFER, edgeFlagBytes_.id());
  glBufferData(GL_TEXTURE_BUFFER, static_cast<GLsizeiptr>(flags.size() * sizeof(flags[0])), flags.data(),
               GL_STATIC_DRAW);
  glBindBuffer(GL_TEXTURE_BUFFER, 0);
  edgeFlags_ = gl::makeBufferTexture(edgeFlagBytes_, GL_R32UI);
  if (strips.empty()) strips.resize(2, glm::vec4(0.0f));
  glBindBuffer(GL_TEXTURE_BUFFER, edgeStripBytes_.id());
  glBufferData(GL_TEXTURE_BUFFER, static_cast<GLsizeiptr>(strips.size() * sizeof(glm::vec4)), strips.data(),
               GL_STATIC_DRAW);
  glBindBuffer(GL_TEXTURE_BUFFER, 0);
  edgeStrips_ = gl::makeBufferTexture(edgeStripBytes_, GL_RGBA32F);
  setVertexLayout();
  glBindVertexArray(0);
  // The sweepable triangles' adjacency, read by the selection (selectSwept), in room for every
  // triangle's (SceneData::estimatedGpuBytes counts that much: nearly every triangle is).
  adjacencyBytes_ = std::max<std::uint64_t>(2 * ni, 6) * sizeof(std::uint32_t);
  vertexBytes_ = nv * sizeof(Vertex);
  vertexCount_ = nv;
  triangleCount_ = ni / 3;
  edgeFlagCount_ = flags.size();
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, adjacency_.id());
  glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(adjacencyBytes_), nullptr, GL_STATIC_DRAW);
  glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(adjacency.size() * sizeof(std::uint32_t)),
                  adjacency.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);

  // Textures of one size share a 2-D array (one layer each, full mip chain); each texture is a
  // view of its layer, which the scene passes bind. The arrays let resolve shading
  // (epipolar/ResolveShading.h) sample any material's texture in one pass, at no extra memory.
  std::uint64_t textureBytes = 0;
  textureLayer_.resize(scene.textures.size());
  std::vector<std::pair<int, int>> sizes;
  for (size_t i = 0; i < scene.textures.size(); ++i) {
    const auto& t = scene.textures[i];
    const std::pair<int, int> wh{t.width, t.height};
    auto it = std::find(sizes.begin(), sizes.end(), wh);
    const int group = static_cast<int>(it - sizes.begin());
    if (it == sizes.end()) sizes.push_back(wh);
    int layer = 0;
    for (size_t j = 0; j < i; ++j) layer += textureLayer_[j].first == group ? 1 : 0;
    textureLayer_[i] = {group, layer};
  }
  for (size_t g = 0; g < sizes.size(); ++g) {
    const auto [w, h] = sizes[g];
    int layers = 0;
    for (const auto& tl : textureLayer_) layers += tl.first == static_cast<int>(g) ? 1 : 0;
    const int levels = 1 + static_cast<int>(std::floor(std::log2(std::max(w, h))));
    TextureGroup group{gl::Texture{}, w, h, layers, levels};
    glBindTexture(GL_TEXTURE_2D_ARRAY, group.array.id());
    glTexStorage3D(GL_TEXTURE_2D_ARRAY, levels, GL_SRGB8_ALPHA8, w, h, layers);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    for (size_t i = 0; i < scene.textures.size(); ++i)
      if (textureLayer_[i].first == static_cast<int>(g))
        glTexSubImage3D(GL_TEXTURE_2D_ARRAY, 0, 0, 0, textureLayer_[i].second, w, h, 1, GL_RGBA,
                        GL_UNSIGNED_BYTE, scene.textures[i].rgba.data());
    glGenerateMipmap(GL_TEXTURE_2D_ARRAY);
    setSampling(GL_TEXTURE_2D_ARRAY);
    glBindTexture(GL_TEXTURE_2D_ARRAY, 0);
    groups_.push_back(std::move(group));
  }
  // Per texture, as SceneData::estimatedGpuBytes counts them (the daemon checks that estimate).
  for (const auto& t : scene.textures) textureBytes += static_cast<std::uint64_t>(t.width) * t.height * 4 * 4 / 3;
  for (const auto& [group, layer] : textureLayer_) {
    const TextureGroup& g = groups_[static_cast<size_t>(group)];
    gl::Texture tex;
    glTextureView(tex.id(), GL_TEXTURE_2D, g.array.id(), GL_SRGB8_ALPHA8, 0,
                  static_cast<GLuint>(g.levels), static_cast<GLuint>(layer), 1);
    glBindTexture(GL_TEXTURE_2D, tex.id());
    setSampling(GL_TEXTURE_2D);
    textures_.push_back(std::move(tex));
  }
  const std::uint8_t whiteTexel[4] = {255, 255, 255, 255};
  glBindTexture(GL_TEXTURE_2D, white_.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_SRGB8_ALPHA8, 1, 1, 0, GL_RGBA, GL_UNSIGNED_BYTE, whiteTexel);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glBindTexture(GL_TEXTURE_2D, 0);

  materials_ = scene.materials;
  if (materials_.empty()) materials_.push_back(Material{});
  for (const auto& inst : scene.instances) {
    const auto& p = scene.primitives.at(static_cast<size_t>(inst.primitive));
    draws_.push_back({static_cast<GLsizei>(p.indices.size()), firstIndex[inst.primitive],
                      baseVertex[inst.primitive],
                      std::clamp(p.material, 0, static_cast<int>(materials_.size()) - 1),
                      inst.world, static_cast<int>(draws_.size()), inst.primitive});
  }
  // Group draws by material so state changes stay few.
  std::stable_sort(draws_.begin(), draws_.end(),
                   [](const Draw& a, const Draw& b) { return a.material < b.material; });
  // Each draw's region of what the selection writes (selectSwept, allocated by its first call).
  for (const Draw& d : draws_) {
    selectRegion_.push_back(static_cast<GLint>(selectTriangles_));
    selectTriangles_ += static_cast<std::uint64_t>(sweptCount_[static_cast<size_t>(d.primitive)]);
  }

  stats_.name = scene.name;
  stats_.triangles = scene.triangleCount();
  stats_.bounds = scene.worldBounds();
  stats_.materials = static_cast<int>(materials_.size());
  stats_.textures = static_cast<int>(scene.textures.size());
  // Sample culling's buffers are counted from the start: the first epipolar frame allocates them.
  stats_.gpuBytes = nv * sizeof(Vertex) + ni * sizeof(std::uint32_t) + textureBytes + adjacencyBytes_ + cullBufferBytes();
}

bool ResidentScene::setWorld(std::span<const glm::dmat4> worlds) {
  if (worlds.size() != draws_.size())
    throw Error("instance transforms: got " + std::to_string(worlds.size()) + " for a scene of " +
                std::to_string(draws_.size()) + " instances");
  for (const glm::dmat4& m : worlds)
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r)
        if (!std::isfinite(m[c][r])) throw Error("instance transforms: not finite (NaN/Inf)");
  bool changed = false;
  for (Draw& d : draws_) {
    const glm::dmat4& m = worlds[static_cast<std::size_t>(d.instance)];
    if (d.world != m) {
      d.world = m;
      changed = true;
    }
  }
  if (changed) ++worldSerial_;
  return changed;
}

std::uint64_t ResidentScene::sweptTriangles() const {
  std::uint64_t n = 0;
  for (const Draw& d : draws_) n += static_cast<std::uint64_t>(sweptCount_[static_cast<size_t>(d.primitive)]);
  return n;
}

bool ResidentScene::hasSwept() const {
  for (const auto& c : sweptCount_)
    if (c > 0) return true;
  return false;
}

bool ResidentScene::singleSided(const Draw& d) const { return !materials_[static_cast<size_t>(d.material)].doubleSided; }

bool ResidentScene::cutOff(const Draw& d) const {
  return materials_[static_cast<size_t>(d.material)].alphaMode != AlphaMode::Opaque;
}

std::uint64_t ResidentScene::cutOffTriangles() const {
  std::uint64_t n = 0;
  for (const Draw& d : draws_) n += cutOff(d) ? static_cast<std::uint64_t>(d.count / 3) : 0;
  return n;
}

bool ResidentScene::hasCutOff() const {
  return std::any_of(draws_.begin(), draws_.end(), [&](const Draw& d) { return cutOff(d); });
}

void ResidentScene::draw(const gl::Program& program, const glm::dmat4& viewRelative,
                         const glm::dvec3& railCenter, int instances, DrawSet set,
                         MaterialSet materials) const {
  if (set != DrawSet::All && instances != 1) throw Error("the sweep draws one instance at a time");
  glActiveTexture(GL_TEXTURE0);
  program.set("uBaseColorTex", 0);
  int boundMaterial = -1;
  const bool materialIndex = program.declares("uMaterialIndex");  // resolve shading's sources
  const bool edgeFlags = program.declares("uEdgeFlagBase");        // coverage extent's sweep
  if (set == DrawSet::Culled && (!cull_ || !cullKey_ || edgeFlags || instances != 1))
    throw Error("culled draws need cullToSamples first, one instance and no sweep");
  if (((set != DrawSet::All && set != DrawSet::Culled) || edgeFlags) && !selected_)
    throw Error("the sweep draws what selectSwept chose: nothing is chosen");
  if (edgeFlags) {
    glActiveTexture(GL_TEXTURE0 + contract::kEdgeFlags);
    glBindTexture(GL_TEXTURE_BUFFER, selected_->flags.id());
    glActiveTexture(GL_TEXTURE0 + contract::kEdgeStrips);
    glBindTexture(GL_TEXTURE_BUFFER, edgeStrips_.id());
    glActiveTexture(GL_TEXTURE0);
  }
  if (set != DrawSet::All)
    glBindBuffer(GL_DRAW_INDIRECT_BUFFER, set == DrawSet::Culled ? cull_->commands.id() : selected_->commands.id());
  for (size_t di = 0; di < draws_.size(); ++di) {
    const Draw& d = draws_[di];
    // The draw's triangles, or of those coverage extent may sweep (the last ones) the ones
    // selectSwept chose for the sweep (Swept), or the others (Unswept: the rest of the draw's
    // range and the selection's other list).
    const GLsizei sweepable = 3 * sweptCount_[static_cast<size_t>(d.primitive)];
    const GLsizei count = set == DrawSet::All || set == DrawSet::Culled ? d.count
                          : set == DrawSet::Swept                      ? sweepable
                                                                       : d.count - sweepable;
    if (count == 0 && (set != DrawSet::Unswept || sweepable == 0)) continue;
    if (materials != MaterialSet::All && cutOff(d) != (materials == MaterialSet::CutOff)) continue;
    if (d.material != boundMaterial) {
      const Material& m = materials_[static_cast<size_t>(d.material)];
      const bool textured =
          m.baseColorTexture >= 0 && m.baseColorTexture < static_cast<int>(textures_.size());
      glBindTexture(GL_TEXTURE_2D, textured ? textures_[m.baseColorTexture].id() : white_.id());
      program.set("uBaseColor", m.baseColor);
      program.set("uAlphaCutoff", m.alphaMode == AlphaMode::Opaque ? -1.0f
                                  : m.alphaMode == AlphaMode::Mask ? m.alphaCutoff
                                                                   : 0.5f);
      program.set("uSpecular", glm::vec4(m.specularColor, m.specularExponent));
      if (materialIndex) program.set("uMaterialIndex", d.material);
      if (singleSided(d))
        glEnable(GL_CULL_FACE);
      else
        glDisable(GL_CULL_FACE);
      boundMaterial = d.material;
    }
    const glm::dmat4 mv = modelView(d, viewRelative, railCenter);
    program.set("uModelView", glm::mat4(mv));
    program.set("uNormalMatrix", glm::mat3(glm::transpose(glm::inverse(glm::dmat3(mv)))));
    // gl_PrimitiveIDIn counts from 0 in each draw: its first triangle's flags.
    if (edgeFlags) program.set("uEdgeFlagBase", selectRegion_[di]);
    const auto command = [&](int k) { return reinterpret_cast<void*>((10 * di + 5 * static_cast<size_t>(k)) * sizeof(GLuint)); };
    if (set == DrawSet::Culled) {
      glBindVertexArray(cull_->vao.id());
      glDrawElementsIndirect(GL_TRIANGLES, GL_UNSIGNED_INT, reinterpret_cast<void*>(5 * di * sizeof(GLuint)));
      continue;
    }
    if (set == DrawSet::Swept) {
      glBindVertexArray(selected_->vao.id());
      glDrawElementsIndirect(GL_TRIANGLES, GL_UNSIGNED_INT, command(0));
      continue;
    }
    glBindVertexArray(vao_.id());
    if (count > 0)
      glDrawElementsInstancedBaseVertex(GL_TRIANGLES, count, GL_UNSIGNED_INT,
                                        reinterpret_cast<void*>(d.firstIndex * sizeof(std::uint32_t)), instances,
                                        d.baseVertex);
    if (set == DrawSet::Unswept && sweepable > 0) {
      glBindVertexArray(selected_->vao.id());
      glDrawElementsIndirect(GL_TRIANGLES, GL_UNSIGNED_INT, command(1));
    }
  }
  if (set != DrawSet::All) glBindBuffer(GL_DRAW_INDIRECT_BUFFER, 0);
  glBindVertexArray(0);
}

glm::dmat4 ResidentScene::modelView(const Draw& d, const glm::dmat4& viewRelative, const glm::dvec3& railCenter) {
  // Camera-relative in double: the rail centre is subtracted before anything becomes float.
  glm::dmat4 world = d.world;
  world[3] -= glm::dvec4(railCenter, 0.0);
  return viewRelative * world;
}

// A selection's storage, for every draw's region.
std::unique_ptr<ResidentScene::Selection> ResidentScene::makeSelection() const {
  auto sel = std::make_unique<Selection>();
  const std::uint64_t triangles = listTriangles();
  glBindVertexArray(sel->vao.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, sel->list.id());
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(triangles * 3 * sizeof(std::uint32_t)), nullptr,
               GL_DYNAMIC_DRAW);
  setVertexLayout();
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_TEXTURE_BUFFER, sel->flagWords.id());
  glBufferData(GL_TEXTURE_BUFFER, static_cast<GLsizeiptr>(triangles * sizeof(std::uint32_t)), nullptr, GL_DYNAMIC_DRAW);
  glBindBuffer(GL_TEXTURE_BUFFER, 0);
  sel->flags = gl::makeBufferTexture(sel->flagWords, GL_R32UI);
  glBindBuffer(GL_DRAW_INDIRECT_BUFFER, sel->commands.id());
  glBufferData(GL_DRAW_INDIRECT_BUFFER, static_cast<GLsizeiptr>(commandBytes()), nullptr, GL_DYNAMIC_DRAW);
  glBindBuffer(GL_DRAW_INDIRECT_BUFFER, 0);
  selectionBytes_ += bytesPerSelection();
  return sel;
}

std::uint64_t ResidentScene::listTriangles() const { return std::max<std::uint64_t>(selectTriangles_, 1); }
std::uint64_t ResidentScene::commandBytes() const { return std::max<size_t>(draws_.size(), 1) * 10 * sizeof(GLuint); }
// The list (3 indices) and the flags (a word) of every sweepable triangle, and the commands.
std::uint64_t ResidentScene::bytesPerSelection() const {
  return listTriangles() * 4 * sizeof(std::uint32_t) + commandBytes();
}

size_t ResidentScene::selectionSlots() const {
  return static_cast<size_t>(std::max<std::uint64_t>(2, kSelectionBytes / bytesPerSelection()));
}

bool ResidentScene::selectionFits(std::uint64_t maxStorageBlockBytes, std::uint64_t maxTextureBufferTexels) const {
  return vertexBytes_ <= maxStorageBlockBytes && adjacencyBytes_ <= maxStorageBlockBytes &&
         listTriangles() * 3 * sizeof(std::uint32_t) <= maxStorageBlockBytes &&
         listTriangles() <= maxTextureBufferTexels && edgeFlagCount_ <= maxTextureBufferTexels;
}

// scene.vert.glsl's transform from a camera's view space (its offset along x, the projection, the
// NDC shift of x by w) and the viewport, (x, y) -> (x + w, y + w) * size / 2, composed in double:
// after a model-view, rows 0, 1 and 3 give window x * w, y * w and w (sample_test.glsl).
static glm::dmat4 windowTransform(const ResidentScene::SampleView& view, const glm::vec2& camera) {
  glm::dmat4 offset(1.0), shift(1.0), viewport(1.0);
  offset[3][0] = -camera.x;
  shift[3][0] = camera.y;
  viewport[0][0] = viewport[3][0] = 0.5 * view.size.x;
  viewport[1][1] = viewport[3][1] = 0.5 * view.size.y;
  return viewport * shift * glm::dmat4(view.projection) * offset;
}

static glm::vec4 windowRow(const glm::dmat4& m, int r) { return glm::vec4(m[0][r], m[1][r], m[2][r], m[3][r]); }

// The vertex shader's sums (model-view, offset, projection, shift) and the cull's own (a row
// times a corner) round relative to their terms, which for vertices far from their model's
// origin may be much larger than the result: bound each of window x * w, y * w and w by the
// magnitude of every camera-space coordinate (the primitive's extent through |model-view|, and
// the cameras' offsets) through |viewport * shift * projection|, with room for a dozen roundings.
glm::vec3 ResidentScene::windowTerms(const SampleView& view, const Draw& d, const glm::dmat4& mv) const {
  const glm::dvec3 a(primitiveExtent_[static_cast<size_t>(d.primitive)]);
  glm::dvec4 t(0.0, 0.0, 0.0, 1.0);  // |camera-space coordinate| bounds
  for (int i = 0; i < 3; ++i)
    t[i] = std::abs(mv[0][i]) * a.x + std::abs(mv[1][i]) * a.y + std::abs(mv[2][i]) * a.z + std::abs(mv[3][i]);
  double offset = 0.0;
  for (int c = 0; c < view.count; ++c) offset = std::max(offset, std::abs(static_cast<double>(view.cameras[static_cast<size_t>(c)].x)));
  t.x += offset;
  constexpr double kRounding = 16.0 * 0x1p-23;
  glm::dvec3 terms(0.0);
  for (int c = 0; c < view.count; ++c) {
    glm::vec2 camera = view.cameras[static_cast<size_t>(c)];
    camera.x = 0.0f;  // the offset is in t.x
    const glm::dmat4 r = windowTransform(view, camera);
    for (int row : {0, 1, 3}) {
      double sum = 0.0;
      for (int i = 0; i < 4; ++i) sum += std::abs(r[i][row]) * t[i];
      const int k = row == 3 ? 2 : row;
      terms[k] = std::max(terms[k], kRounding * sum);
    }
  }
  return glm::vec3(terms);
}

// Triangles of command `which` of the `perDraw` indirect commands of each of `draws` draws
// (reads back).
static std::uint64_t commandTriangles(const gl::Buffer& buffer, size_t draws, size_t perDraw, size_t which) {
  std::vector<GLuint> commands(5 * perDraw * draws);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, buffer.id());
  glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(commands.size() * sizeof(GLuint)),
                     commands.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  std::uint64_t n = 0;
  for (size_t di = 0; di < draws; ++di) n += commands[5 * (perDraw * di + which)] / 3;
  return n;
}

std::uint64_t ResidentScene::selectedSweptTriangles() const {
  return selected_ ? commandTriangles(selected_->commands, draws_.size(), 2, 0) : 0;
}

std::uint64_t ResidentScene::selectedPlainTriangles() const {
  return selected_ ? commandTriangles(selected_->commands, draws_.size(), 2, 1) : 0;
}

void ResidentScene::selectSwept(const gl::Program& select, const glm::dmat4& viewRelative,
                                const glm::dvec3& railCenter, double cameraOffset,
                                const std::optional<SampleView>& cull) const {
  const SelectKey key{viewRelative, railCenter, cameraOffset, worldSerial_, cull};
  for (const auto& sel : selections_)
    if (sel->key == key) {
      selected_ = sel.get();
      selected_->lastUse = ++selectionUses_;
      return;
    }
  if (selections_.size() < selectionSlots()) {
    selections_.push_back(makeSelection());
    selected_ = selections_.back().get();
  } else {
    selected_ = std::min_element(selections_.begin(), selections_.end(), [](const auto& a, const auto& b) {
                  return a->lastUse < b->lastUse;
                })->get();
  }
  selected_->key = key;
  selected_->lastUse = ++selectionUses_;
  // Each draw's two commands start empty at its region of the list, the plain one at its end.
  std::vector<GLuint> commands(10 * draws_.size(), 0);
  for (size_t di = 0; di < draws_.size(); ++di) {
    const GLuint first = 3 * static_cast<GLuint>(selectRegion_[di]);
    for (int k = 0; k < 2; ++k) {
      GLuint* c = &commands[10 * di + 5 * static_cast<size_t>(k)];
      c[1] = 1;
      c[2] = k == 0 ? first : first + 3 * static_cast<GLuint>(sweptCount_[static_cast<size_t>(draws_[di].primitive)]);
      c[3] = static_cast<GLuint>(draws_[di].baseVertex);
    }
  }
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, selected_->commands.id());
  glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(commands.size() * sizeof(GLuint)), commands.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  const KeepStorageBindings keep(5);
  select.use();
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, vertices_.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, adjacency_.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, selected_->list.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, selected_->flagWords.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 4, selected_->commands.id());
  glActiveTexture(GL_TEXTURE0 + contract::kEdgeFlags);
  glBindTexture(GL_TEXTURE_BUFFER, edgeFlags_.id());
  glActiveTexture(GL_TEXTURE0);
  select.set("uCamera", static_cast<float>(cameraOffset));
  for (size_t di = 0; di < draws_.size(); ++di) {
    const Draw& d = draws_[di];
    const GLsizei n = sweptCount_[static_cast<size_t>(d.primitive)];
    if (n == 0) continue;
    const glm::dmat4 mv = modelView(d, viewRelative, railCenter);
    select.set("uModelView", glm::mat4(mv));
    if (cull) {
      const glm::dmat4 m = windowTransform(*cull, cull->cameras[0]) * mv;
      select.set("uWindowX", windowRow(m, 0));
      select.set("uWindowY", windowRow(m, 1));
      select.set("uWindowW", windowRow(m, 3));
      select.set("uWindowTerms", windowTerms(*cull, d, mv));
      select.set("uSize", glm::vec2(cull->size));
      select.set("uSingleSided", singleSided(d) ? 1 : 0);
    }
    select.set("uBaseVertex", d.baseVertex);
    select.set("uRegion", selectRegion_[di]);
    select.set("uCommand", static_cast<int>(2 * di));
    // At most 65535 workgroups a dispatch (GL's least maximum), of 256 triangles each.
    constexpr GLsizei kChunk = 65535 * 256;
    for (GLsizei start = 0; start < n; start += kChunk) {
      const GLsizei count = std::min(kChunk, n - start);
      select.set("uFirst", edgeFlagBase_[static_cast<size_t>(d.primitive)] + start);
      select.set("uCount", static_cast<int>(count));
      glDispatchCompute(static_cast<GLuint>((count + 255) / 256), 1, 1);
    }
  }
  glMemoryBarrier(GL_COMMAND_BARRIER_BIT | GL_ELEMENT_ARRAY_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT |
                  GL_BUFFER_UPDATE_BARRIER_BIT);
}

namespace {
// sample_cull.comp.glsl's chunk and workgroup: 8 triangles an invocation, 64 invocations
// (sampleCullBytes counts their words).
constexpr std::uint64_t kCullChunk = 8, kCullGroup = 64, kCullGroupTriangles = kCullChunk * kCullGroup;
// Texels of a draw's table: two of ints, the window rows y and w, and x for each camera.
constexpr size_t kCullDrawTexels = 4 + ResidentScene::SampleView::kMaxCameras;
}  // namespace

std::uint64_t ResidentScene::drawnTriangles() const {
  std::uint64_t n = 0;
  for (const Draw& d : draws_) n += static_cast<std::uint64_t>(d.count / 3);
  return n;
}

std::vector<GLuint> ResidentScene::cullFirstGroups() const {
  std::vector<GLuint> first;
  GLuint groups = 0;
  for (const Draw& d : draws_) {
    first.push_back(groups);
    groups += static_cast<GLuint>((static_cast<std::uint64_t>(d.count / 3) + kCullGroupTriangles - 1) /
                                  kCullGroupTriangles);
  }
  first.push_back(groups);
  return first;
}

std::uint64_t ResidentScene::cullBufferBytes() const {
  std::vector<std::uint64_t> triangles;
  for (const Draw& d : draws_) triangles.push_back(static_cast<std::uint64_t>(d.count / 3));
  return sampleCullBytes(triangles);
}

bool ResidentScene::cullFits(std::uint64_t maxStorageBlockBytes, std::uint64_t maxTextureBufferTexels) const {
  const std::uint64_t groups = cullFirstGroups().back();
  return triangleCount_ <= maxTextureBufferTexels && 2 * vertexCount_ <= maxTextureBufferTexels &&
         groups <= maxTextureBufferTexels && draws_.size() * kCullDrawTexels <= maxTextureBufferTexels &&
         drawnTriangles() * 3 * sizeof(GLuint) <= maxStorageBlockBytes &&
         groups * kCullGroup * sizeof(GLuint) <= maxStorageBlockBytes &&
         draws_.size() * 5 * sizeof(GLuint) <= maxStorageBlockBytes && drawnTriangles() < (1ull << 31);
}

bool ResidentScene::cullToSamples(const CullPrograms& programs, const glm::dmat4& viewRelative,
                                  const glm::dvec3& railCenter, const SampleView& view) const {
  const CullKey key{view, viewRelative, railCenter, worldSerial_, frameSerial_};
  if (cullKey_ == key) return false;
  cullKey_ = key;
  const size_t draws = std::max<size_t>(draws_.size(), 1);
  if (!cull_) {
    cull_ = std::make_unique<Cull>();
    Cull& c = *cull_;
    c.firstGroup = cullFirstGroups();
    const GLuint groups = std::max<GLuint>(c.firstGroup.back(), 1);
    std::uint64_t allocated = 0;  // must be what the scene's bytes count (cullBufferBytes)
    const auto storage = [&](const gl::Buffer& b, std::uint64_t bytes, const void* data) {
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, b.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(bytes), data, GL_DYNAMIC_DRAW);
      allocated += bytes;
    };
    storage(c.chunks, static_cast<std::uint64_t>(groups) * kCullGroup * sizeof(GLuint), nullptr);
    storage(c.groups, groups * sizeof(GLuint), nullptr);
    storage(c.drawGroups, c.firstGroup.size() * sizeof(GLuint), c.firstGroup.data());
    std::vector<GLuint> groupDraws(groups, 0);  // each workgroup's draw
    for (size_t di = 0; di < draws_.size(); ++di)
      std::fill(groupDraws.begin() + c.firstGroup[di], groupDraws.begin() + c.firstGroup[di + 1],
                static_cast<GLuint>(di));
    storage(c.groupDraws, groupDraws.size() * sizeof(GLuint), groupDraws.data());
    storage(c.drawTable, draws * kCullDrawTexels * 16, nullptr);
    // Each draw's command: one instance from its base vertex; the scan writes count and first.
    std::vector<GLuint> commands(5 * draws, 0);
    for (size_t di = 0; di < draws_.size(); ++di) {
      commands[5 * di + 1] = 1;
      commands[5 * di + 3] = static_cast<GLuint>(draws_[di].baseVertex);
    }
    storage(c.commands, commands.size() * sizeof(GLuint), commands.data());
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    glBindVertexArray(c.vao.id());
    glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, c.list.id());
    const std::uint64_t listBytes = std::max<std::uint64_t>(drawnTriangles(), 1) * 3 * sizeof(GLuint);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(listBytes), nullptr, GL_DYNAMIC_DRAW);
    allocated += listBytes;
    if (allocated != cullBufferBytes())
      throw Error("sample culling allocated " + std::to_string(allocated) + " bytes where the scene counts " +
                  std::to_string(cullBufferBytes()));
    setVertexLayout();
    glBindVertexArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    c.triangles = gl::makeBufferTexture(indices_, GL_RGB32UI);
    c.vertices = gl::makeBufferTexture(vertices_, GL_RGBA32F);
    c.groupDrawsView = gl::makeBufferTexture(c.groupDraws, GL_R32UI);
    c.drawInts = gl::makeBufferTexture(c.drawTable, GL_RGBA32I);
    c.drawRows = gl::makeBufferTexture(c.drawTable, GL_RGBA32F);
  }
  const Cull& c = *cull_;
  // Each draw's table (sample_cull.comp.glsl): its first triangle, triangles, base vertex and
  // first workgroup; whether single-sided and its sums' rounding bounds; then its window rows y,
  // w and x a camera.
  std::vector<glm::vec4> table(draws * kCullDrawTexels, glm::vec4(0.0f));
  for (size_t di = 0; di < draws_.size(); ++di) {
    const Draw& d = draws_[di];
    glm::vec4* t = &table[di * kCullDrawTexels];
    const GLint ints[8] = {static_cast<GLint>(d.firstIndex / 3), d.count / 3, d.baseVertex,
                           static_cast<GLint>(c.firstGroup[di]),
                           singleSided(d) ? 1 : 0, 0, 0, 0};
    std::memcpy(t, ints, sizeof(ints));
    const glm::dmat4 mv = modelView(d, viewRelative, railCenter);
    const glm::vec3 terms = windowTerms(view, d, mv);
    t[1].y = terms.x;
    t[1].z = terms.y;
    t[1].w = terms.z;
    for (int i = 0; i < view.count; ++i) {
      const glm::dmat4 m = windowTransform(view, view.cameras[static_cast<size_t>(i)]) * mv;
      if (i == 0) {
        t[2] = windowRow(m, 1);
        t[3] = windowRow(m, 3);
      }
      t[4 + i] = windowRow(m, 0);
    }
  }
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, c.drawTable.id());
  glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(table.size() * sizeof(glm::vec4)), table.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  const KeepStorageBindings keep(4);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, c.chunks.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, c.groups.id());
  for (const auto& [unit, texture] : {std::pair{contract::kCullTriangles, &c.triangles},
                                      std::pair{contract::kCullVertices, &c.vertices},
                                      std::pair{contract::kCullGroupDraws, &c.groupDrawsView},
                                      std::pair{contract::kCullDrawInts, &c.drawInts},
                                      std::pair{contract::kCullDrawRows, &c.drawRows}}) {
    glActiveTexture(GL_TEXTURE0 + unit);
    glBindTexture(GL_TEXTURE_BUFFER, texture->id());
  }
  glActiveTexture(GL_TEXTURE0);
  // Every draw's workgroups at once, at most 65535 a dispatch (GL's least maximum).
  const auto allGroups = [&](const gl::Program& prog) {
    prog.use();
    constexpr GLuint kMaxGroups = 65535;
    const GLuint groups = c.firstGroup.back();
    for (GLuint g = 0; g < groups; g += kMaxGroups) {
      prog.set("uGroupBase", static_cast<int>(g));
      glDispatchCompute(std::min(kMaxGroups, groups - g), 1, 1);
    }
  };
  programs.mark.use();
  programs.mark.set("uSize", glm::vec2(view.size));
  programs.mark.set("uCameras", view.count);
  allGroups(programs.mark);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  programs.scan.use();
  programs.scan.set("uDraws", static_cast<int>(draws_.size()));
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, c.drawGroups.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, c.commands.id());
  glDispatchCompute(1, 1, 1);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, c.list.id());
  allGroups(programs.scatter);
  // Drawn from (commands, indices) and read back (culledKept).
  glMemoryBarrier(GL_COMMAND_BARRIER_BIT | GL_ELEMENT_ARRAY_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
  return true;
}

std::uint64_t ResidentScene::culledKept() const {
  return cull_ ? commandTriangles(cull_->commands, draws_.size(), 1, 0) : 0;
}

std::uint64_t ResidentScene::thinTriangles(const CameraRail& rail, int width, int height) const {
  std::size_t capable = 0;
  for (const Draw& d : draws_) capable += thinCorners_[static_cast<size_t>(d.primitive)].size() / 3;
  if (capable == 0) return 0;
  const std::size_t stride = (capable + kThinSample - 1) / kThinSample;
  const glm::dmat4 view = rail.viewRelative();
  const glm::dvec3 centre = rail.params().center;
  const double p00 = rail.p00(), p11 = rail.p11(), nearPlane = rail.params().nearPlane;
  std::uint64_t swept = 0, tested = 0;
  std::size_t next = 0, index = 0;
  for (const Draw& d : draws_) {
    const std::vector<glm::vec3>& corners = thinCorners_[static_cast<size_t>(d.primitive)];
    if (corners.empty()) continue;
    glm::dmat4 world = d.world;
    world[3] -= glm::dvec4(centre, 0.0);
    const glm::dmat4 mv = view * world;
    for (std::size_t t = 0; t < corners.size() / 3; ++t, ++index) {
      if (index != next) continue;
      next += stride;
      ++tested;
      glm::dvec3 v[3];
      glm::dvec2 w[3];
      bool inFront = true;
      for (int k = 0; k < 3; ++k) {
        v[k] = glm::dvec3(mv * glm::dvec4(glm::dvec3(corners[3 * t + k]), 1.0));
        inFront = inFront && -v[k].z > nearPlane;
        w[k] = glm::dvec2((p00 * v[k].x / -v[k].z * 0.5 + 0.5) * width, (p11 * v[k].y / -v[k].z * 0.5 + 0.5) * height);
      }
      if (inFront && sweptOnScreen(w, v)) ++swept;
    }
  }
  return tested == capable ? swept : swept * capable / std::max<std::uint64_t>(tested, 1);
}

}  // namespace epivol
