#pragma once
// The one contract between C++ and the epipolar shaders: how the volume is laid out, which
// binding points carry what, and the run limit of coalescing. C++ uses these constants; every
// program gets them as #defines (ProgramCache prepends contract::defines()), so no shader
// repeats a binding number, `+ 1.5` or `uViews + 2` as a literal that could drift.
#include <string>
#include <vector>

namespace epivol::contract {

// ByPlane volumes (the geometry interpolator): one virtual view beyond each end of the rail, so
// the rasterizer's edge rules never drop view 0 or view N-1 (thesis 3.3.2).
inline constexpr int kVirtualViews = 1;
// Pixels a coalesced run may span at most (thesis 3.4.3); capture's max_vertices bounds it.
inline constexpr int kRunLimit = 16;
// The compute interpolator's runs, and the blocks its capture scans, have no such bound: 32
// pixels make 21 % fewer quads on the main job and its stage 6 % faster at the same error
// (34.169 against 34.171 dB); 64 leave too few blocks to capture in parallel (slower again).
inline constexpr int kComputeRunLimit = 32;
// Both are powers of two: a run's limit is found without a division (epipolar.glsl's runLimit).
static_assert((kRunLimit & (kRunLimit - 1)) == 0 && (kComputeRunLimit & (kComputeRunLimit - 1)) == 0);

// Texture units of a source layer, read by capture and both interpolators.
inline constexpr int kLayerColor = 0, kLayerDepth = 1, kLayerNormal = 2, kLayerSpecular = 3;
// Texture unit of the coverage sweep's open edges (coverage.geom.glsl; ResidentScene::draw).
inline constexpr int kEdgeFlags = 4;
// Texture unit of the sweep's strip lines (two RGBA32F texels per sweepable triangle, in the
// static order the edge flags' index bits name; epipolar/ThinGeometry.h, thinStrips).
inline constexpr int kEdgeStrips = 7;
// Texture units of the neighbouring source's depth and normal layers (2-D arrays) in the
// compute interpolator's dispatches towards it (DepthLayers, OTHER_DEPTH).
inline constexpr int kOtherDepth = 5, kOtherNormal = 6;
// Texture unit of the interpolated source's own depth layers (a 2-D array; its first layer is
// the front a deeper layer's samples hide behind: FRONT_CULL).
inline constexpr int kFrontDepth = 8;
// Texture units of sample culling (shaders/sample_cull.comp.glsl; ResidentScene::cullToSamples):
// the scene's index buffer (RGB32UI, a texel a triangle) and vertices (RGBA32F, two a vertex),
// each workgroup's draw (R32UI), and the draws' table as ints and as floats (RGBA32I, RGBA32F).
inline constexpr int kCullTriangles = 9, kCullVertices = 10, kCullGroupDraws = 11, kCullDrawInts = 12,
                     kCullDrawRows = 13;
// Storage buffers of the compute interpolator: counters, the source rows' layer counts
// (LayerTextures::rowLayers), the Lines volume's depth, and on llvmpipe the Lines volume's and
// the row image's texels and the quads again as 64-bit words for their stores (LINE_WORDS), and
// on llvmpipe the rows a dispatch draws (ComputeInterpolator::listRows).
inline constexpr int kCounters = 1, kRowLayers = 2, kLineDepth = 3, kLineWords = 4, kRowWords = 5,
                     kQuadWords = 6, kRowList = 7;
// Image units of the compute interpolator: the Lines volume (key + colour, RGBA16UI) and, on
// deep rails, float depth keys (R32F), and the current layer's texels of each source row (colour
// as RGBA32F, or resolve shading's attributes as RGBA32UI), all texture-buffer views of storage
// buffers.
inline constexpr int kImageLines = 0, kImageKeys = 1, kImageRowTexels = 2;
// Image unit of the first layer's joins, one bit per pixel boundary (R32UI, a word per block of
// kComputeRunLimit pixels): written with the first layer, read with the deeper ones (FRONT_CULL).
inline constexpr int kImageJoins = 3;
// Image unit of the compute interpolator's quads on llvmpipe (RGBA32UI, two texels a quad, a
// slot per workgroup: QUAD_TEXELS).
inline constexpr int kImageQuads = 4;
// Storage buffers the output pass reads a Lines volume from.
inline constexpr int kOutLineColor = 0, kOutLineDepth = 1;

inline std::vector<std::string> defines() {
  auto d = [](const char* name, int v) { return std::string(name) + " " + std::to_string(v); };
  return {d("EPI_VIRTUAL_VIEWS", kVirtualViews), d("EPI_RUN_LIMIT", kRunLimit),
          d("EPI_COMPUTE_RUN_LIMIT", kComputeRunLimit),
          d("BIND_LAYER_COLOR", kLayerColor),    d("BIND_LAYER_DEPTH", kLayerDepth),
          d("BIND_LAYER_NORMAL", kLayerNormal),  d("BIND_LAYER_SPECULAR", kLayerSpecular),
          d("BIND_EDGE_FLAGS", kEdgeFlags),      d("BIND_EDGE_STRIPS", kEdgeStrips),
          d("BIND_CULL_TRIANGLES", kCullTriangles), d("BIND_CULL_VERTICES", kCullVertices),
          d("BIND_CULL_GROUP_DRAWS", kCullGroupDraws), d("BIND_CULL_DRAW_INTS", kCullDrawInts),
          d("BIND_CULL_DRAW_ROWS", kCullDrawRows),
          d("BIND_OTHER_DEPTH", kOtherDepth),
          d("BIND_OTHER_NORMAL", kOtherNormal),  d("BIND_FRONT_DEPTH", kFrontDepth),
          d("BIND_COUNTERS", kCounters),         d("BIND_ROW_LAYERS", kRowLayers),         d("BIND_LINE_DEPTH", kLineDepth),
          d("BIND_LINE_WORDS", kLineWords),      d("BIND_ROW_WORDS", kRowWords),
          d("BIND_QUAD_WORDS", kQuadWords),      d("BIND_IMAGE_QUADS", kImageQuads),
          d("BIND_ROW_LIST", kRowList),
          d("BIND_IMAGE_LINES", kImageLines),    d("BIND_IMAGE_KEYS", kImageKeys),
          d("BIND_IMAGE_ROW_TEXELS", kImageRowTexels),    d("BIND_IMAGE_JOINS", kImageJoins),
          d("BIND_OUT_LINE_COLOR", kOutLineColor), d("BIND_OUT_LINE_DEPTH", kOutLineDepth)};
}

}  // namespace epivol::contract
