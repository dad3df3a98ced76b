#include "ViewVolume.h"

#include "gl/Textures.h"

namespace epivol {
bool ViewVolume::ensure(Layout layout, int width, int height, int views, bool depth) {
  if (color_ && layout == layout_ && width == width_ && height == height_ && views == views_ &&
      depth == hasDepth_)
    return false;
  layout_ = layout;
  width_ = width;
  height_ = height;
  views_ = views;
  hasDepth_ = depth;
  color_ = gl::makeTextureArray(GL_RGBA16F, texWidth(), texHeight(), texLayers());
  depth_ = depth ? gl::makeTextureArray(GL_R32F, texWidth(), texHeight(), texLayers()) : gl::Texture{gl::NoCreate};
  return true;
}

std::uint64_t ViewVolume::bytes() const {
  const std::uint64_t texels =
      static_cast<std::uint64_t>(texWidth()) * texHeight() * texLayers();
  return texels * 8 + (hasDepth_ ? texels * 4 : 0);
}

}  // namespace epivol
