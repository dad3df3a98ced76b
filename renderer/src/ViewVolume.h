#pragma once
// The output of every pipeline: N views of W x H as a 2-D array texture (RGBA16F linear), plus a
// linear-depth array (R32F, +inf where empty) only when the request asks for depth.
// Reference pipelines store it by view (layer = view). Epipolar pipelines store it by epipolar
// plane (layer = image row; each plane is W x (N + 2): a virtual view at each end, thesis 3.3.2).
#include <cstdint>

#include "gl/Objects.h"

namespace epivol {

class ViewVolume {
 public:
  enum class Layout { ByView, ByPlane };
  static constexpr int kVirtualViews = 1;  // per end, ByPlane only

  // (Re)allocates only when the shape changes; returns true when it did.
  bool ensure(Layout layout, int width, int height, int views, bool depth);

  Layout layout() const { return layout_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int views() const { return views_; }
  bool hasDepth() const { return hasDepth_; }
  // Texture extents: ByView W x H x N; ByPlane W x (N + 2) x H.
  int texWidth() const { return width_; }
  int texHeight() const { return layout_ == Layout::ByView ? height_ : views_ + 2 * kVirtualViews; }
  int texLayers() const { return layout_ == Layout::ByView ? views_ : height_; }
  std::uint64_t bytes() const;

  const gl::Texture& color() const { return color_; }
  const gl::Texture& depth() const { return depth_; }

 private:
  Layout layout_ = Layout::ByView;
  int width_ = 0, height_ = 0, views_ = 0;
  bool hasDepth_ = false;
  gl::Texture color_{gl::NoCreate}, depth_{gl::NoCreate};
};

}  // namespace epivol
