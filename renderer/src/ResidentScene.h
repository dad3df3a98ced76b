#pragma once
// A scene made resident on the GPU: one vertex buffer and one index buffer for all primitives,
// textures with mipmaps, and the draw list. World transforms stay in double on the CPU; each
// frame turns them into camera-relative float model-view matrices.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <utility>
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

  // Triangles that coverage extent's sweep takes as thin from the rail's centre camera at width
  // x height pixels a view: those that may be thin (epipolar/ThinGeometry.h) and pass
  // sweptOnScreen there, as coverage.geom.glsl tests them. At most kThinSample triangles are tested and the
  // count scaled, so a frame's cost stays bounded.
  static constexpr std::size_t kThinSample = 32768;
  std::uint64_t thinTriangles(const CameraRail& rail, int width, int height) const;

  // Sample culling (shaders/sample_cull.comp.glsl): of every draw's triangles, those that may
  // cover a pixel centre of the view of any of up to kMaxCameras source cameras, in their order,
  // for draw(Culled). The cameras: scene.vert.glsl's uView (offset along the rail, NDC shift),
  // sharing its uProj and the view's size in pixels. A call for the cameras of the last one, in
  // the same frame (beginFrame) and pose, keeps what it chose; any other culls again, so every
  // frame pays for its own.
  struct SampleView {
    static constexpr int kMaxCameras = 8;
    glm::mat4 projection;
    std::array<glm::vec2, kMaxCameras> cameras{};
    int count = 0;
    glm::ivec2 size;
    bool operator==(const SampleView&) const = default;
  };

  // Issues every draw with `program` bound: per instance the camera-relative model-view
  // (viewRelative * (world - railCenter)), the normal matrix, and the material. `instances` is
  // the instance count of each draw (the number of views for layered rendering).
  // `set` limits each draw to the triangles coverage extent sweeps from the camera of the last
  // selectSwept (Swept: of those that may be a thin object's, have an open edge or have a
  // neighbour, epipolar/ThinGeometry.h, and come last in its index range, the ones it chose)
  // or to the others (Unswept), so the rest skip its geometry shader. A program
  // that declares uEdgeFlagBase (coverage.geom.glsl) gets the swept triangles' open edges: a
  // buffer texture at unit contract::kEdgeFlags, a word per triangle in draw order (bits 0-2
  // its open edges and contours, bit 3 whether it may be a thin object's, bits 4-6 its creases,
  // bits 7-27 1 + the index of its strip lines, 0 for none), and those strip lines: a buffer
  // texture at unit contract::kEdgeStrips (epipolar/ThinGeometry.h, thinStrips). Swept and Unswept
  // draw what the last selectSwept chose (one instance only).
  // `materials` limits it to the draws whose material is opaque or has an alpha cut-off (mask,
  // blend): coverage extent's alpha extent is compiled only into the programs for the latter.
  // Culled draws what the last cullToSamples kept (one instance only).
  enum class DrawSet { All, Swept, Unswept, Culled };
  enum class MaterialSet { All, Opaque, CutOff };
  void draw(const gl::Program& program, const glm::dmat4& viewRelative,
            const glm::dvec3& railCenter, int instances, DrawSet set = DrawSet::All,
            MaterialSet materials = MaterialSet::All) const;
  // Of the triangles coverage extent may sweep, chooses those it must from a source camera
  // `cameraOffset` along the rail (sweep_select.comp.glsl, program `select`): those that may be
  // thin, have an open edge, or have a contour from it; draw(Swept) then draws them and
  // draw(Unswept) the rest. Reuses the choice of a recent call whose camera and scene pose were
  // the same (as many as fit kSelectionBytes, at least two).
  // With `cull` (that camera's view, one camera; `select` compiled with SAMPLE_CULL) it also
  // leaves out the triangles not swept that cannot cover one of its pixel centres, as
  // cullToSamples does.
  void selectSwept(const gl::Program& select, const glm::dmat4& viewRelative, const glm::dvec3& railCenter,
                   double cameraOffset, const std::optional<SampleView>& cull = std::nullopt) const;
  // Sample culling's three programs (CULL_MARK, CULL_SCAN, CULL_SCATTER).
  struct CullPrograms {
    const gl::Program& mark;
    const gl::Program& scan;
    const gl::Program& scatter;
  };
  // Returns whether it culled (false: the last call's choice stands).
  bool cullToSamples(const CullPrograms& programs, const glm::dmat4& viewRelative, const glm::dvec3& railCenter,
                     const SampleView& view) const;
  // Whether cullToSamples can run: the index buffer as a buffer texture of a texel a triangle,
  // the vertices of two texels each, and the list in one storage block.
  bool cullFits(std::uint64_t maxStorageBlockBytes, std::uint64_t maxTextureBufferTexels) const;
  std::uint64_t culledKept() const;                        // triangles the last cull kept (reads back)
  std::uint64_t drawnTriangles() const;                    // of every draw, one instance each
  // A new frame: the next cullToSamples culls again, even for the same view.
  void beginFrame() const { ++frameSerial_; }

  // Whether the selection's buffers fit one storage block (the vertices, the adjacency, the
  // lists) and one texture buffer (the flags): coverage extent needs them to.
  bool selectionFits(std::uint64_t maxStorageBlockBytes, std::uint64_t maxTextureBufferTexels) const;
  std::uint64_t selectionBytes() const { return selectionBytes_; }  // its lists, as allocated
  std::uint64_t selectedSweptTriangles() const;  // how many the last selectSwept chose (reads back)
  std::uint64_t selectedPlainTriangles() const;  // and of the rest it may sweep, how many it kept
  bool hasCutOff() const;  // some draw's material has an alpha cut-off
  std::uint64_t cutOffTriangles() const;  // of the draws whose material has one
  bool hasSwept() const;  // some primitive has triangles the sweep takes
  std::uint64_t sweptTriangles() const;  // it may sweep, over all draws (instances count again)

  // Base colour textures as resolve shading samples them: one 2-D array per texture size (sRGB,
  // full mip chain, repeating), and per material the array and layer of its texture.
  struct TextureGroup {
    gl::Texture array;
    int width, height, layers, levels;
  };
  const std::vector<TextureGroup>& textureGroups() const { return groups_; }
  const std::vector<Material>& materials() const { return materials_; }
  // {group, layer} of material m's base colour texture; {-1, 0} when it has none.
  std::pair<int, int> materialTexture(int m) const {
    const int t = materials_.at(static_cast<size_t>(m)).baseColorTexture;
    return t >= 0 && t < static_cast<int>(textureLayer_.size()) ? textureLayer_[static_cast<size_t>(t)]
                                                                 : std::pair<int, int>{-1, 0};
  }

 private:
  struct Draw {
    GLsizei count;
    std::uint64_t firstIndex;
    GLint baseVertex;
    int material;
    glm::dmat4 world;
    int instance;  // index into SceneData::instances (draws are sorted by material)
    int primitive;
  };
  bool cutOff(const Draw& d) const;  // its material has an alpha cut-off
  bool singleSided(const Draw& d) const;  // its back faces are culled (GL_CULL_FACE; sample culling)
  static glm::dmat4 modelView(const Draw& d, const glm::dmat4& viewRelative, const glm::dvec3& railCenter);
  gl::VertexArray vao_;
  gl::Buffer vertices_, indices_;
  // The selection (selectSwept): the sweepable triangles' adjacency (6 indices each: corner k, then
  // the far corner of the neighbour across edge k, k + 1, or corner k again), each draw's region
  // of the lists, and what the selection last wrote, for the camera of selected_.
  struct SelectKey {
    glm::dmat4 viewRelative;
    glm::dvec3 railCenter;
    double cameraOffset;
    std::uint64_t worldSerial;
    std::optional<SampleView> cull;
    bool operator==(const SelectKey&) const = default;
  };
  gl::Buffer adjacency_;
  std::vector<GLint> selectRegion_;  // per draw: its first triangle in the lists
  std::uint64_t selectTriangles_ = 0;
  std::uint64_t vertexBytes_ = 0, adjacencyBytes_ = 0, edgeFlagCount_ = 0;  // for selectionFits
  std::uint64_t worldSerial_ = 0;    // counts setWorld's changes
  // One camera's selection: the triangles to sweep and the rest (one index list, each draw's
  // region of it the swept from its start and the rest from its end, drawn indirectly through
  // its vertex array), the former's flags, two draw commands per draw: 16 bytes a sweepable
  // triangle of every draw. Kept for as many recent cameras as fit kSelectionBytes, and at least
  // two, so the sources of a standing rail render frame after frame without selecting again.
  struct Selection {
    gl::VertexArray vao;
    gl::Buffer list, flagWords, commands;
    gl::Texture flags{gl::NoCreate};
    std::optional<SelectKey> key;
    std::uint64_t lastUse = 0;
  };
  static constexpr std::uint64_t kSelectionBytes = 32ull << 20;
  size_t selectionSlots() const;
  std::uint64_t listTriangles() const;      // a list's room: every sweepable triangle, at least one
  std::uint64_t commandBytes() const;       // two draw commands a draw
  std::uint64_t bytesPerSelection() const;
  std::unique_ptr<Selection> makeSelection() const;
  mutable std::vector<std::unique_ptr<Selection>> selections_;
  mutable Selection* selected_ = nullptr;
  mutable std::uint64_t selectionUses_ = 0;
  mutable std::uint64_t selectionBytes_ = 0;
  // Sample culling's buffers (allocated by the first cullToSamples): per chunk of 8 triangles
  // its kept bits and place, per workgroup of 512 its count and first place and its draw, per
  // draw its first workgroup and its table (12 texels: sample_cull.comp.glsl), the list (3
  // indices a triangle of every draw) and a command per draw.
  struct CullKey {
    SampleView view;
    glm::dmat4 viewRelative;
    glm::dvec3 railCenter;
    std::uint64_t worldSerial, frameSerial;
    bool operator==(const CullKey&) const = default;
  };
  struct Cull {
    gl::VertexArray vao;
    gl::Buffer chunks, groups, drawGroups, groupDraws, drawTable, list, commands;
    gl::Texture triangles{gl::NoCreate}, vertices{gl::NoCreate}, groupDrawsView{gl::NoCreate},
        drawInts{gl::NoCreate}, drawRows{gl::NoCreate};
    std::vector<GLuint> firstGroup;  // per draw, and the total after the last
  };
  // The rounding bounds of a draw's window sums (sample_test.glsl) from these cameras.
  glm::vec3 windowTerms(const SampleView& view, const Draw& d, const glm::dmat4& modelView) const;
  std::vector<glm::vec3> primitiveExtent_;       // per primitive: the largest |coordinate| of its vertices
  std::vector<GLuint> cullFirstGroups() const;  // per draw its first workgroup, then their number
  std::uint64_t cullBufferBytes() const;        // what the first cullToSamples allocates (in stats_.gpuBytes)
  mutable std::unique_ptr<Cull> cull_;
  mutable std::optional<CullKey> cullKey_;
  mutable std::uint64_t frameSerial_ = 0;
  std::uint64_t vertexCount_ = 0, triangleCount_ = 0;  // in the buffers (draws may share them)
  std::vector<TextureGroup> groups_;
  std::vector<std::pair<int, int>> textureLayer_;  // per texture: {group, layer}
  std::vector<gl::Texture> textures_;              // per texture: a view of its layer
  gl::Texture white_;
  std::vector<Material> materials_;
  std::vector<Draw> draws_;
  std::vector<std::vector<glm::vec3>> thinCorners_;  // per primitive: corners of those that may be thin
  std::vector<GLsizei> sweptCount_;  // per primitive: how many triangles the sweep takes (its last)
  std::vector<GLint> edgeFlagBase_;  // per primitive: its first sweepable triangle in edgeFlags_
                                     // (and in adjacency_, 6 indices each)
  gl::Buffer edgeFlagBytes_;
  gl::Texture edgeFlags_;  // R32UI buffer texture per sweepable triangle: open edges, thin, neighbours, creases, strip
  gl::Buffer edgeStripBytes_;
  gl::Texture edgeStrips_;  // RGBA32F buffer texture, two texels per sweepable triangle (thinStrips)
  SceneStats stats_;
};

}  // namespace epivol
