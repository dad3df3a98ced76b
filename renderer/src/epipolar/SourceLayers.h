#pragma once
// Stage 1 of the epipolar pipeline (thesis 3.3.1): source acquisition. A strategy turns one
// source camera into depth layers (layer 0 the nearest surface, layer k + 1 the nearest surface
// behind layer k by the extended depth offset, 3.4.1) that the interpolator reads as sampler2D
// at bindings 0-3. Two strategies share this interface:
//   DepthPeeler            one geometry pass per layer (epipolar/DepthPeeler.h)
//   SinglePassAcquisition  one geometry pass per source into per-pixel fragment lists, then a
//                          resolve that forms every layer (epipolar/SinglePassAcquisition.h)
// The pipeline calls, per source: acquire(), then for k = 0, 1, ... layer(k) and nonEmpty(k),
// interpolating each layer before asking for the next. With conservative visibility estimation
// (epipolar/VisibilityEstimation.h) each strategy masks layer k + 1 by what layer k hides.
#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "epipolar/VolumeContract.h"
#include "pipelines/Pipeline.h"

namespace epivol {

class VisibilityEstimation;

struct SourceCamera {
  double offset;  // b_s along the rail
  double row;     // its position in view units (view index, may be fractional)
};

// One depth layer as the interpolator reads it: color RGBA16F (albedo * (ambient + Lambert),
// alpha 1), depth R32F (linear view depth, 0 = empty), normal RGBA16F (view-space normal, w the
// specular exponent), specular RGBA8 (only with layerExtra). Resolve shading stores other things
// in colour, normal.w and specular (shaders/source_sample.glsl).
struct LayerTextures {
  gl::Texture color{gl::NoCreate}, depth{gl::NoCreate}, normal{gl::NoCreate},
      specular{gl::NoCreate};
  // Where the acquisition knows it (single pass): per source row, how many layers its deepest
  // pixel has (uints from rowLayers[row0]), so the interpolator skips the rows where this layer,
  // number `index`, is empty. Null: every row is interpolated.
  const gl::Buffer* rowLayers = nullptr;
  int row0 = 0, index = 0;
  // Where the acquisition keeps its layers as slices of 2-D arrays (single pass): those arrays,
  // and the slice of this layer's layer 0 (this layer is slice0 + index), so that the compute
  // interpolator can draw several layers in one dispatch. Null: one texture per layer.
  struct Arrays {
    const gl::Texture *color = nullptr, *depth = nullptr, *normal = nullptr, *specular = nullptr;
  } arrays;
  int slice0 = 0;
};

// A source's depth and normal layers kept while another source is interpolated (single-pass
// acquisition with two sources, SinglePassAcquisition::keepSources): layers base .. base +
// layers - 1 of two 2-D arrays. `depth` is null when that source's layers are not kept.
struct DepthLayers {
  const gl::Texture* depth = nullptr;
  const gl::Texture* normal = nullptr;
  int base = 0, layers = 0;
};

// Whether a layer has its fourth texture ("specular" below): the specular colour with
// --specular, the texel footprint of the texture coordinates with resolve shading.
inline bool layerExtra(const RenderOptions& o) { return o.specular || o.shading == Shading::Resolve; }

// Where a layer keeps a sample's coverage-extent code (source_sample.glsl): the colour's alpha,
// or under resolve shading, whose colour holds texture coordinates, the normal's w. Peeling
// binds that texture of the previous layer; the list resolve reads that half of a node.
inline bool coverageCodeInNormal(const RenderOptions& o) { return o.shading == Shading::Resolve; }

// The defines of the shaders that write source layers (source_sample.glsl and its users).
inline std::vector<std::string> sourceDefines(const RenderOptions& o) {
  std::vector<std::string> d;
  if (o.specular) d.push_back("SPECULAR");
  if (o.shading == Shading::Resolve) d.push_back("RESOLVE");
  if (layerExtra(o)) d.push_back("LAYER_EXTRA");
  if (o.coverage == Coverage::Extent) d.push_back("COVERAGE_EXTENT");
  return d;
}

// The stages of a pass that writes source layers with fragment shader `fragment`: the scene's
// vertex shader and, for the draws coverage extent sweeps, the sweep (coverage.geom.glsl);
// `alpha` for the draws of materials with an alpha cut-off under coverage extent (their alpha
// extent, source_sample.glsl).
inline gl::ProgramDesc sourceProgram(const char* fragment, std::vector<std::string> defines, bool swept,
                                     bool alpha) {
  gl::ProgramDesc desc{{{GL_VERTEX_SHADER, "scene.vert.glsl"}, {GL_FRAGMENT_SHADER, fragment}},
                       std::move(defines)};
  if (swept) {
    desc.stages.push_back({GL_GEOMETRY_SHADER, "coverage.geom.glsl"});
    desc.defines.push_back("COVERAGE_SWEPT");
  }
  if (alpha) desc.defines.push_back("ALPHA_EXTENT");
  return desc;
}
// The uniforms of coverage extent's source programs (scene.vert.glsl, coverage.geom.glsl,
// source_sample.glsl): triangles' and bands' clip z and the window depth of alpha bands and of
// swept bands taken at their extent (bandWindowDepth), and for the
// sweep the layer's size and how window depth follows from NDC z. The bands lie behind every triangle: with reversed-Z (NDC z in [0, 1],
// nearer larger, far 0) triangles as drawn and bands scaled by 2^-64 (exact in float, relative
// precision kept); otherwise NDC z in [-1, 1] halved, triangles in the near half
// (z' = z / 2 - 1/2) and bands in the far one (z / 2 + 1/2), window depth w' = w + 1/2 from a
// triangle's.
inline void setCoverageUniforms(const gl::Program& prog, const FrameInputs& in, bool swept) {
  if (swept) {
    prog.set("uCoverageSize", glm::vec2(in.options.width, in.options.height));
    prog.set("uWindowZ", in.depth.reversed ? glm::vec2(1.0f, 0.0f) : glm::vec2(0.5f, 0.5f));
  }
  prog.set("uCoverageDepth", in.depth.reversed ? glm::vec4(1.0f, 0.0f, 0x1p-64f, 0.0f)
                                               : glm::vec4(0.5f, -0.5f, 0.5f, 0.5f));
  prog.set("uBandDepth", in.depth.reversed ? glm::vec2(0x1p-64f, 0.0f) : glm::vec2(1.0f, 0.5f));
}

// uSrcShift of shaders/epipolar.glsl: how far the focus plane shifts NDC x for source camera `cam`.
inline float srcShift(const CameraRail& rail, const SourceCamera& cam) {
  return static_cast<float>(rail.params().focus ? rail.p00() * cam.offset / *rail.params().focus : 0.0);
}

// Draws the scene for a pass of source camera `cam` that writes source layers with fragment
// shader `fragment`, with `setup(program)` setting the pass's own uniforms on each program used.
// With coverage extent the triangles it sweeps from that camera (ResidentScene::selectSwept,
// DrawSet::Swept) go through the sweep and the rest do not (its geometry shader costs as much
// as the rest of the pass on llvmpipe), and only the materials with an alpha cut-off get the
// alpha extent (llvmpipe runs its samples for every
// fragment of a program that has them, taken or not: a third more on the atrium's sources);
// both acquisitions draw the same passes in the same order (within the selection's lists the
// order is the atomics'; the layers come out the same, tested on coincident cards too).
template <class Setup>
void drawSourceScene(ProgramCache& programs, FrameInputs& in, const SourceCamera& cam, const char* fragment,
                     const std::vector<std::string>& defines, Setup&& setup) {
  using Set = ResidentScene::DrawSet;
  using Materials = ResidentScene::MaterialSet;
  const bool extent = in.options.coverage == Coverage::Extent;
  const auto pass = [&](bool swept, Set set, Materials materials) {
    const auto& prog = programs.get(sourceProgram(fragment, defines, swept, materials == Materials::CutOff));
    prog.use();
    setup(prog);
    if (extent) setCoverageUniforms(prog, in, swept);
    in.scene.draw(prog, in.rail.viewRelative(), in.rail.params().center, 1, set, materials);
  };
  if (!extent) {
    // Only the triangles that may cover a pixel centre of this camera's view (sample culling):
    // for every source camera of the frame at once where it is one of them and they are few
    // enough (the dual pair: one cull for both), else for this one.
    const auto& offsets = in.sourceOffsets;
    const bool all = std::find(offsets.begin(), offsets.end(), cam.offset) != offsets.end() &&
                     offsets.size() <= ResidentScene::SampleView::kMaxCameras;
    std::vector<glm::vec2> cameras;
    for (double offset : all ? offsets : std::vector<double>{cam.offset})
      cameras.emplace_back(static_cast<float>(offset), srcShift(in.rail, SourceCamera{offset, 0.0}));
    return pass(false, cullScene(programs, in, cameras, "acquisition") ? Set::Culled : Set::All, Materials::All);
  }
  const bool cutOff = in.scene.hasCutOff();
  const auto passes = [&](bool swept, Set set) {
    pass(swept, set, cutOff ? Materials::Opaque : Materials::All);
    if (cutOff) pass(swept, set, Materials::CutOff);
  };
  if (!in.scene.hasSwept()) return passes(false, Set::All);
  // The selection leaves out the triangles it does not sweep that cover no pixel centre of this
  // camera's view (sample culling, for this camera alone).
  std::optional<ResidentScene::SampleView> cull;
  if (!envOff("EPIVOL_SAMPLE_CULL")) {
    cull = sampleView(in, {glm::vec2(static_cast<float>(cam.offset), srcShift(in.rail, cam))});
    in.counters["sample_cull"] = 1;
  }
  in.scene.selectSwept(programs.get({{{GL_COMPUTE_SHADER, "sweep_select.comp.glsl"}},
                                     cull ? std::vector<std::string>{"SAMPLE_CULL"} : std::vector<std::string>{}}),
                       in.rail.viewRelative(), in.rail.params().center, cam.offset, cull);
  in.memory["coverage_selection"] = in.scene.selectionBytes();
  passes(false, Set::Unswept);
  passes(true, Set::Swept);
}

// Binds a source layer to the texture units of the contract; with `arrays`, the 2-D arrays that
// hold it (LayerTextures::arrays) instead, as GL_TEXTURE_2D_ARRAY. A texture the layer lacks
// (specular) is stood in for by its colour.
inline void bindLayer(const LayerTextures& layer, bool arrays = false) {
  const LayerTextures::Arrays& a = layer.arrays;
  const std::pair<int, const gl::Texture*> units[] = {{contract::kLayerColor, arrays ? a.color : &layer.color},
                                                       {contract::kLayerDepth, arrays ? a.depth : &layer.depth},
                                                       {contract::kLayerNormal, arrays ? a.normal : &layer.normal},
                                                       {contract::kLayerSpecular, arrays ? a.specular : &layer.specular}};
  const gl::Texture& standIn = arrays ? *a.color : layer.color;
  for (const auto& [unit, tex] : units) {
    glActiveTexture(GL_TEXTURE0 + unit);
    glBindTexture(arrays ? GL_TEXTURE_2D_ARRAY : GL_TEXTURE_2D, tex && *tex ? tex->id() : standIn.id());
  }
}

class SourceAcquisition {
 public:
  virtual ~SourceAcquisition() = default;

  // Starts source camera `cam`, index `source` of this frame's sources, asking for at most
  // `layers` layers. Returns how many layers the caller may ask for: peeling returns `layers`
  // (it learns that a layer is empty only by rendering it, see nonEmpty); single pass renders
  // and resolves all of them here and returns the exact number of non-empty layers.
  virtual int acquire(FrameInputs& in, const SourceCamera& cam, int source, int layers) = 0;

  // Layer k of the source acquired last, asked for in order k = 0, 1, ... (peeling renders it
  // now). Valid until the next layer() or acquire().
  virtual const LayerTextures& layer(FrameInputs& in, int k) = 0;

  // Bounds layer k's non-empty pixels (the interpolator's active-pixel capacity); 0 means the
  // layer is empty. Single pass: exact. Peeling: its occlusion query's samples (>= pixels, as
  // overdraw counts), waited for here.
  virtual std::uint64_t nonEmpty(int k) = 0;

  // True when nonEmpty() of the source acquired last is exact and costs no wait, so the
  // pipeline needs no one-frame-late layer plan.
  virtual bool countsExact() const = 0;

  // This frame's GPU bytes (in.memory) and counters (in.counters).
  virtual void report(FrameInputs& in) const = 0;

  // Conservative visibility estimation for the sources acquired from now on (nullptr: off):
  // layer k + 1 keeps nothing where it says layer k hides everything behind from the rail.
  virtual void useVisibility(VisibilityEstimation* visibility) { visibility_ = visibility; }

 protected:
  VisibilityEstimation* visibility_ = nullptr;
};

// The uniforms of shaders/depth_offset.glsl (the extended depth offset, shared by peeling and
// the single-pass resolve) for this frame (source width, rail length, --depth-offset).
void setDepthOffsetUniforms(const gl::Program& prog, const FrameInputs& in);
// uView of shaders/scene.vert.glsl for a source camera: (offset b, NDC shift of the focus plane).
void setSourceView(const gl::Program& prog, const FrameInputs& in, const SourceCamera& cam);

// The rail as shaders/epipolar.glsl declares it for a source camera's rows (uSize, uP00, uP11,
// uSrcShift, uViewStep, uViews): one place for every pass that includes it.
inline void setEpipolarRail(const gl::Program& prog, const FrameInputs& in, const SourceCamera& cam) {
  const CameraRail& rail = in.rail;
  const int n = rail.views();
  prog.set("uSize", glm::vec2(in.options.width, in.options.height));
  prog.set("uP00", static_cast<float>(rail.p00()));
  prog.set("uP11", static_cast<float>(rail.p11()));
  prog.set("uSrcShift", srcShift(rail, cam));
  prog.set("uViewStep", static_cast<float>(n > 1 ? rail.offset(1) - rail.offset(0) : 0.0));
  prog.set("uViews", n);
}

}  // namespace epivol
