#pragma once
// Conservative visibility estimation (thesis 3.4.2, `--visibility on|off`): from depth layer k
// of a source camera, the source pixels behind which no camera of the rail can see anything
// (shaders/visibility.comp.glsl: a discontinuity map per row from the interpolator's own join
// test, its prefix sums, and the erosion by the rail's extent of ErodeView, 3.3.1). Layer k + 1
// and every layer behind it keep nothing there, so the deeper layers carry fewer active pixels.
// Both acquisitions apply the same mask, so they still form the same layers:
//   DepthPeeler            peels layer k + 1 against occluders(): layer k's depth where a camera
//                          may see behind it, 0 (peel.frag.glsl discards) where none can;
//   SinglePassAcquisition  resolves every layer, then maskLayer() empties layer k + 1 where
//                          layer k is empty or hides it, for k = 0, 1, ... in order.
// It is conservative by construction (a ray from every camera behind a hidden pixel provably
// crosses the interpolated surface of layer k first, see the shader); the images with it on
// and off are compared in tests/gl/visibility_GLTest.cpp and docs/BENCHMARKS.md.
#include <cstdint>
#include <vector>

#include "epipolar/SourceLayers.h"

namespace epivol {

class VisibilityEstimation {
 public:
  explicit VisibilityEstimation(ProgramCache& programs);

  // Clears this frame's counters.
  void beginFrame(FrameInputs& in);

  // Depth peeling: what layer k + 1 of source `source` (camera `cam`) is peeled against, from
  // `front`, its layer k. Valid until the next call.
  const gl::Texture& occluders(FrameInputs& in, const SourceCamera& cam, int source, int k,
                               const LayerTextures& front);

  // Single pass: empties `next` (layer k + 1, written as images) where `front` (layer k, already
  // masked) is empty or hides it from every camera of the rail.
  void maskLayer(FrameInputs& in, const SourceCamera& cam, int source, int k,
                 const LayerTextures& front, const LayerTextures& next);

  // After maskLayer() for k = 0 .. layers - 2 of `source`: the pixels each of layers
  // 1 .. layers - 1 has left (waits for the GPU).
  std::vector<std::uint64_t> pixelsLeft(int source, int layers) const;

  // Counters and memory of this frame, given the layers each source had: per source s and layer
  // k >= 1 it had, where the layers were formed first and masked after (single pass)
  // visibility_source<s>_layer<k>_removed, the pixels layer k lost (only those are eroded);
  // where the mask is made before the layer (peeling) _masked, the pixels of layer k - 1 that
  // hide everything behind them from the rail (what layer k loses is not known without peeling
  // it twice). Their sums: visibility_removed or visibility_masked. Peeling also masks the layer
  // past the last, found empty; that one is not counted.
  void report(FrameInputs& in, const std::vector<int>& layers) const;

  static constexpr int kMaxSources = 16;
  static constexpr int kMaxLayers = 64;  // RenderOptions allows 64
  // Pixels every point of a source pixel's quads lies within (they reach the neighbouring
  // pixel centres; a lone side half a pixel and uWiden): the margin the erosion keeps.
  static constexpr float kMarginPixels = 1.5f;

 private:
  const gl::Program& program(bool mask, bool specular);
  void dispatch(FrameInputs& in, const gl::Program& prog, const SourceCamera& cam, int source, int k,
                const LayerTextures& front);
  void ensure(int w, int h, bool occluders);
  std::vector<GLuint> readCounts() const;

  ProgramCache& programs_;
  int w_ = 0, h_ = 0;
  gl::Texture runs_{gl::NoCreate}, occluders_{gl::NoCreate};
  gl::Buffer counters_;
  int sources_ = 0;  // sources used this frame
  bool removedCounted_ = false;  // maskLayer() ran this frame
};

}  // namespace epivol
