#pragma once
// Source acquisition by depth peeling (thesis 3.3.1, lines 976-1180): one geometry pass per
// layer into ping-pong layer textures, layer k keeping only fragments behind layer k - 1 by the
// extended depth offset (3.4.1), with an occlusion query per layer counting its samples. Memory
// holds two layers; the pipeline interpolates each before the next is peeled.
#include <array>
#include <vector>

#include "epipolar/SourceLayers.h"

namespace epivol {

class DepthPeeler final : public SourceAcquisition {
 public:
  explicit DepthPeeler(ProgramCache& programs) : programs_(programs) {}

  // SourceAcquisition: acquire() only remembers the camera; layer(k) peels; nonEmpty(k) waits
  // for layer k's query.
  int acquire(FrameInputs& in, const SourceCamera& cam, int source, int layers) override;
  const LayerTextures& layer(FrameInputs& in, int k) override;
  std::uint64_t nonEmpty(int k) override { return samples(query(k)); }
  bool countsExact() const override { return false; }
  void report(FrameInputs& in) const override;

  // Renders layer k from `cam` into the next ping-pong slot, counting its samples in occlusion
  // query `query` (read with samples()). The layer is then current(). Layer k > 0 is peeled
  // behind `occluders` (visibility estimation's masked depth of layer k - 1) where given, else
  // behind layer k - 1.
  void peel(FrameInputs& in, const SourceCamera& cam, int k, size_t query,
            const gl::Texture* occluders = nullptr);
  // Waits for query `query`: read at once, this is the stall the thesis notes.
  std::uint64_t samples(size_t query) const;
  const LayerTextures& current() const { return layers_[slot_]; }
  // Dual with one layer a source (the layer plan's): peels layer 0 of sources 0 and 1 (`first`
  // and `second`) into a slot each before either is interpolated, so that each source's compute
  // interpolator can ask the other's layer what it holds (depthLayers, OTHER_DEPTH), as with
  // single pass. The next layer(0) of each source, after its acquire(), returns its slot
  // without peeling again.
  void peelFirstLayers(FrameInputs& in, const SourceCamera& first, const SourceCamera& second);
  // Source `source`'s first layer as peelFirstLayers left it (depth and normal as arrays of one
  // layer); none where it did not peel it.
  DepthLayers depthLayers(int source) const;
  std::uint64_t bytes() const { return bytes_; }  // the two layers and the z-buffer

 private:
  size_t query(int k) const { return static_cast<size_t>(source_) * static_cast<size_t>(maxLayers_) + k; }
  void ensure(int w, int h, bool specular);

  ProgramCache& programs_;
  int w_ = 0, h_ = 0, slot_ = 0;
  std::array<LayerTextures, 2> layers_;
  std::array<gl::Texture, 2> depthArrays_{gl::Texture{gl::NoCreate}, gl::Texture{gl::NoCreate}};
  std::array<gl::Texture, 2> normalArrays_{gl::Texture{gl::NoCreate}, gl::Texture{gl::NoCreate}};
  int firstSlot_ = 0;                    // the slot layer 0 is peeled into
  std::array<bool, 2> peeled_{};         // peelFirstLayers' layer 0 of source 0, 1 not yet taken
  std::array<bool, 2> kept_{};           // ... and still in its slot this frame
  gl::Texture zbuffer_{gl::NoCreate};
  gl::Framebuffer fbo_;
  std::vector<gl::Query> queries_;
  std::uint64_t bytes_ = 0;
  SourceCamera cam_{0.0, 0.0};
  int source_ = 0, maxLayers_ = 1;
};

}  // namespace epivol
