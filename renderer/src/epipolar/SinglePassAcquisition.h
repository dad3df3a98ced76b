#pragma once
// Single-pass source acquisition (beyond the thesis; its 7.4 names per-pixel lists as the way
// past depth peeling): ONE geometry pass per source camera appends every fragment, shaded as
// peeling shades it, to a per-pixel linked list (r32ui head-pointer image + node buffer taken
// from an atomic counter; shaders/fraglist.frag.glsl), then a compute resolve
// (shaders/fraglist_resolve.comp.glsl) forms the layers exactly as DepthPeeler would (nearest by
// window depth, then each next layer behind the last by the extended depth offset), truncated to
// options.maxLayers, into 2-D array textures read through one texture view per layer, and counts
// each layer's non-empty pixels (exact capacities for the interpolator, no occlusion queries).
//
// Memory: the node buffer is bounded by options.fragmentBudget and sized from the scene: the
// first frame guesses kInitialNodesPerPixel, later frames what the largest source needed last
// frame plus a quarter (shrinking when the buffer is over 1.5 times that). Overflow (the node counter passes the capacity) is always detected: the
// source is re-rendered with a buffer that fits when the budget allows, else this source falls
// back to depth peeling for this frame; both are counted (acquisition_regrows,
// acquisition_fallbacks), so a result is never silently truncated.
//
// keepSources(2) keeps the layers of two sources at once (sources 0 and 1 in the two halves of
// the arrays), so that dual's interpolator can ask one source's depth layers what the other
// holds (ComputeInterpolator, OTHER_DEPTH); select() picks whose layers layer() and nonEmpty()
// give.
//
// With visibility estimation the layers are masked after the resolve, front to back, with the
// mask depth peeling applies while it peels (epipolar/VisibilityEstimation.h), so both
// strategies still give the same layers.
#include <algorithm>
#include <array>
#include <vector>

#include "epipolar/DepthPeeler.h"
#include "epipolar/SourceLayers.h"

namespace epivol {

class SinglePassAcquisition final : public SourceAcquisition {
 public:
  SinglePassAcquisition(ProgramCache& programs, DepthPeeler& fallback);

  int acquire(FrameInputs& in, const SourceCamera& cam, int source, int layers) override;
  const LayerTextures& layer(FrameInputs& in, int k) override;
  std::uint64_t nonEmpty(int k) override;
  bool countsExact() const override { return !current().peeling; }
  void report(FrameInputs& in) const override;
  // The fallback peels with the same visibility estimation.
  void useVisibility(VisibilityEstimation* visibility) override {
    visibility_ = visibility;
    fallback_.useVisibility(visibility);
  }

  // How many sources' layers stay resolved at once (1 or 2; source s in slot s % n), from the
  // next acquire() on.
  void keepSources(int n) { keep_ = std::clamp(n, 1, 2); }
  // Whose layers layer() and nonEmpty() give: source `source`'s, acquired earlier this frame.
  void select(int source) { slot_ = source % slots_; }
  // The depth and normal layers of source `source`, kept; null `depth` when that source fell
  // back to peeling or is not kept.
  DepthLayers depthLayers(int source) const;

  // Bytes per fragment node: two uvec4 (shaders/fraglist.glsl), with or without specular.
  static constexpr std::uint64_t kNodeBytes = 32;
  static constexpr std::uint64_t kInitialNodesPerPixel = 4;
  static constexpr int kMaxLayers = 64;  // MAX_LAYERS of the resolve; RenderOptions allows 64

 private:
  struct Readback {
    std::uint64_t nodes = 0;
    int layers = 0;
  };
  void ensureTargets(int w, int h);
  void ensureNodes(std::uint64_t nodes);
  void ensureLayers(int w, int h, bool specular, int layers);
  void renderLists(FrameInputs& in, const SourceCamera& cam);
  void resolve(FrameInputs& in);
  // Visibility estimation: empties layer k + 1 where layer k hides it, k = 0, 1, ..., and
  // returns how many layers are left non-empty (pixels_ updated).
  int maskLayers(FrameInputs& in, const SourceCamera& cam, int source, int layers);
  Readback readCounters(int maxLayers);
  // Once per context: how the framebuffer converts float to half (see shaders/fraglist.glsl).
  void probeHalfRounding(FrameInputs& in);

  ProgramCache& programs_;
  DepthPeeler& fallback_;
  enum class HalfRounding { Unprobed, Nearest, TowardZero, Unknown } halfRounding_ = HalfRounding::Unprobed;

  int w_ = 0, h_ = 0;
  gl::Texture heads_{gl::NoCreate};
  gl::Framebuffer fbo_;  // no attachments: the list pass writes only images and buffers
  gl::Buffer nodes_, counters_;
  gl::Texture nodesView_{gl::NoCreate};  // nodes_ as RGBA32UI texels, two a node (the resolve reads them)
  std::uint64_t capacity_ = 0;  // nodes
  std::uint64_t lastFrameNodes_ = 0;  // most nodes a source needed last frame (0: none known)

  // Layers as array textures, one view per layer for the interpolator's sampler2D.
  int lw_ = 0, lh_ = 0, stored_ = 0;  // stored_ layers per slot
  int keep_ = 1, slots_ = 1, slot_ = 0;  // slots asked for, allocated, the current one
  bool lspec_ = false;
  gl::Texture colorArray_{gl::NoCreate}, depthArray_{gl::NoCreate}, normalArray_{gl::NoCreate},
      specularArray_{gl::NoCreate};
  gl::Buffer rowLayers_;  // per slot and source row: layers of its deepest pixel (the resolve's)
  std::vector<LayerTextures> views_;  // slot * stored_ + k

  // Per slot: the source acquired into it.
  struct Slot {
    bool peeling = false, acquired = false;
    std::vector<std::uint64_t> pixels;  // non-empty pixels per layer
  };
  std::array<Slot, 2> state_{};
  const Slot& current() const { return state_[static_cast<size_t>(slot_)]; }
  Slot& current() { return state_[static_cast<size_t>(slot_)]; }
  const LayerTextures& view(int k) const { return views_.at(static_cast<size_t>(slot_ * stored_ + k)); }

  // This frame.
  struct FrameCounts {
    std::vector<double> fragments;  // per source, 0 where it fell back
    int overflows = 0, regrows = 0, fallbacks = 0, layerRegrows = 0;
  } frame_;
};

}  // namespace epivol
