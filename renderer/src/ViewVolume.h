#pragma once
// The output of every pipeline: N views of W x H as a 2-D array texture (RGBA16F linear), plus a
// linear-depth array (R32F, +inf where empty) only when the request asks for depth.
// Reference pipelines store it by view (layer = view). The geometry interpolator stores it by
// epipolar plane (layer = image row; each plane is W x (N + 2): a virtual view at each end,
// thesis 3.3.2, so the rasterizer's edge rules never drop an end view). The compute
// interpolator writes lines: storage buffers indexed (row * N + view) * W + x, colour as half4
// (two uints), depth as float, with no virtual views (it resolves spans, not triangles).
#include <cstdint>

#include "epipolar/VolumeContract.h"
#include "gl/Objects.h"

namespace epivol {

class ViewVolume {
 public:
  enum class Layout { ByView, ByPlane, Lines };
  static constexpr int kVirtualViews = contract::kVirtualViews;  // per end, ByPlane only

  // (Re)allocates only when the shape changes; returns true when it did.
  bool ensure(Layout layout, int width, int height, int views, bool depth);

  Layout layout() const { return layout_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int views() const { return views_; }
  bool hasDepth() const { return hasDepth_; }
  // Extents: ByView W x H x N; ByPlane W x (N + 2) x H; Lines W x N x H.
  int texWidth() const { return width_; }
  int texHeight() const {
    return layout_ == Layout::ByView ? height_ : layout_ == Layout::Lines ? views_ : views_ + 2 * kVirtualViews;
  }
  int texLayers() const { return layout_ == Layout::ByView ? views_ : height_; }
  // Plane row of view 0: after the virtual view in ByPlane.
  int viewRow0() const { return layout_ == Layout::ByPlane ? kVirtualViews : 0; }
  std::uint64_t texels() const {
    return static_cast<std::uint64_t>(texWidth()) * texHeight() * texLayers();
  }
  std::uint64_t bytes() const;

  // ByView, ByPlane: textures. Lines: storage buffers.
  const gl::Texture& color() const { return color_; }
  const gl::Texture& depth() const { return depth_; }
  const gl::Buffer& colorLines() const { return colorLines_; }
  const gl::Buffer& depthLines() const { return depthLines_; }

 private:
  Layout layout_ = Layout::ByView;
  int width_ = 0, height_ = 0, views_ = 0;
  bool hasDepth_ = false;
  bool allocated_ = false;
  gl::Texture color_{gl::NoCreate}, depth_{gl::NoCreate};
  gl::Buffer colorLines_{gl::NoCreate}, depthLines_{gl::NoCreate};
};

}  // namespace epivol
